#!/usr/bin/env bash
# jphmm's mixed model (`jphmm analyse --mixed`) against lme4::glmer (Laplace,
# nAGQ = 1) on the same session files, per comparison: the intercept (log-odds
# of choosing the JPHMM), its standard error, the random-effect SDs, the
# log-likelihood and the likelihood-ratio χ² of "no preference".
#
# Data sets: the quick experiment's pilot (16 simulated observers) and four simulated studies with known effects written by
# benches/glmm_vs_lme4.R (the last with every SD 0, so glmer's fits are
# singular), plus the first simulated study again with the side as a fixed effect.
# Tolerances: intercept 1e-3, SDs 1e-2, log-likelihood 1e-3 (exit 1 if exceeded).
#
# Usage: benches/glmm_vs_lme4.sh
# Env:   WORK=/tmp/glmm_bench  JP=<prebuilt jphmm binary, skips the release build>
# Needs: Rscript with lme4 and jsonlite (Debian: r-cran-lme4 r-cran-jsonlite).
set -euo pipefail
cd "$(dirname "$0")/.."
. benches/common.sh
WORK=${WORK:-/tmp/glmm_bench}
R="Rscript benches/glmm_vs_lme4.R"
if ! Rscript -e 'library(lme4); library(jsonlite)' >/dev/null 2>&1; then
  echo "needs R with lme4 and jsonlite (apt-get install r-cran-lme4 r-cran-jsonlite)" >&2
  exit 2
fi
jphmm_binary
export JPHMM_NO_PROGRESS=1
rm -rf "$WORK"
mkdir -p "$WORK"

# The quick pilot: pools and models (`jphmm demo --quick`), then 16 simulated
# observers with internal noise σ = 4 nats (at the default σ = 1 they tell
# every model but the original apart in every trial: no finite estimate).
"$JP" demo --quick --stimuli "$WORK/stimuli" --results "$WORK/results" --work "$WORK/work" >/dev/null
PILOT="$WORK/pilot"
"$JP" pilot --experiment experiments/quick.toml --subjects 16 --noise 4 --seed 1 \
  --stimuli "$WORK/stimuli" --out "$PILOT" >/dev/null

# name seed subjects pool trials betas sd_subject sd_jphmm sd_comparison
SIMS=(
  "sim-paper 11 20 46 40 0.16,2.3,1.7,1.0 0.5 0.3 0.3"
  "sim-small 12 10 23 40 0.0,0.5,-0.5,1.0 1.0 0.5 0.5"
  "sim-large 14 40 92 40 0.16,0.4,0.8,-0.3 0.3 0.6 0.1"
  "sim-zero-sd 13 20 46 40 0.2,0.4,0.6,0.8 0 0 0"
)
run() { # label dir side(0/1)
  local label=$1 dir=$2 side=$3 flags=(--mixed --format json)
  [ "$side" = 1 ] && flags+=(--side)
  "$JP" analyse "$dir" "${flags[@]}" >"$WORK/$label.json" 2>/dev/null
  $R fit "$dir" "$side" "$WORK/$label.lme4.csv"
  $R compare "$WORK/$label.lme4.csv" "$WORK/$label.json" "$label" || status=1
}
status=0
run quick-pilot "$PILOT" 0
for s in "${SIMS[@]}"; do
  read -r name seed subj pool trials betas ss sj sc <<<"$s"
  $R simulate "$WORK/$name" "$seed" "$subj" "$pool" "$trials" "$betas" "$ss" "$sj" "$sc"
  run "$name" "$WORK/$name" 0
done
run sim-paper+side "$WORK/sim-paper" 1
echo
[ $status = 0 ] && echo "all within tolerance (intercept 1e-3, SDs 1e-2, logLik 1e-3)" || echo "SOME OUT OF TOLERANCE"
exit $status
