#!/usr/bin/env bash
# jphmm's Gaussian HMM vs hmmlearn 0.3.3 on the paper's workloads.
#
#   A: 80 states, 60 dims, 88,000 observations in 10 sequences   (JPHMM)
#   B: 300 states, 54 dims, 88,000 observations in 1 sequence    (appearance HMM)
#   C: 200 states, 30 dims, 88,000 observations in 10 sequences  (pathlet HMM)
#
# Data are sampled from a random sticky ground-truth HMM (benches/hmm_bench.py gen),
# with a held-out sequence of N/10 rows. Both tools run on the same CSV files:
# jphmm for $JP_ITERS EM iterations (and again for $HL_ITERS, for a like-for-like
# held-out log-likelihood), hmmlearn for $HL_ITERS iterations only (it is slow).
# hmmlearn may run on fewer rows (HL_ROWS_A/B/C); its time per iteration is then
# extrapolated linearly to N rows (its cost is linear in N) and marked "*".
#
# Usage: benches/hmm_vs_hmmlearn.sh [workloads...]   (default: a c b)
# Env:   N=88000 JP_ITERS=5 HL_ITERS=1 HL_ROWS_A/B/C (B defaults to N/10) VENV=/tmp/hmmvenv
#        WORK=/tmp/hmm_bench JP=<prebuilt jphmm binary, skips the release build>
#        REUSE_HL=1 (keep earlier hmmlearn timings in $WORK)
set -euo pipefail
cd "$(dirname "$0")/.."
. benches/common.sh
N=${N:-88000}
JP_ITERS=${JP_ITERS:-5}
HL_ITERS=${HL_ITERS:-1}
VENV=${VENV:-/tmp/hmmvenv}
WORK=${WORK:-/tmp/hmm_bench}
WORKLOADS=${*:-a c b}
mkdir -p "$WORK"

venv "$VENV" hmmlearn hmmlearn==0.3.3
PY="$VENV/bin/python"
jphmm_binary
export JPHMM_NO_PROGRESS=1

spec() { case $1 in a) echo "80 60 10";; b) echo "300 54 1";; c) echo "200 30 10";; *) echo "unknown workload $1" >&2; exit 2;; esac; }
jget() { "$PY" -c "import json,sys; print(json.load(open(sys.argv[1]))[sys.argv[2]])" "$1" "$2"; }

ROWS=()
for w in $WORKLOADS; do
  read -r K D S < <(spec "$w")
  dir="$WORK/$w"
  if [ ! -f "$dir/test.csv" ]; then
    echo "[$w] generating K=$K D=$D N=$N in $S sequences" >&2
    "$PY" benches/hmm_bench.py gen --k "$K" --d "$D" --n "$N" --seqs "$S" --seed 1 --out "$dir"
  fi
  echo "[$w] jphmm fit, $JP_ITERS iterations" >&2
  "$JP" hmm fit --data "$dir/train.csv" --lengths "$dir/lengths.txt" --states "$K" --iters "$JP_ITERS" \
    --tol 0 --seed 0 --out "$dir/jp.json" --json > "$dir/jp_fit.json"
  "$JP" hmm score --model "$dir/jp.json" --data "$dir/test.csv" --json > "$dir/jp_score.json"
  "$JP" hmm fit --data "$dir/train.csv" --lengths "$dir/lengths.txt" --states "$K" --iters "$HL_ITERS" \
    --tol 0 --seed 0 --out "$dir/jp_short.json" --json > "$dir/jp_fit_short.json"
  "$JP" hmm score --model "$dir/jp_short.json" --data "$dir/test.csv" --json > "$dir/jp_score_short.json"
  "$JP" hmm score --model "$dir/truth.json" --data "$dir/test.csv" --json > "$dir/truth_score.json"
  var="HL_ROWS_${w^^}"
  rows=${!var:-0}
  if [ "$w" = b ] && [ -z "${!var:-}" ]; then rows=$((N / 10)); fi
  if [ "${REUSE_HL:-0}" = 1 ] && [ -f "$dir/hl.json" ]; then
    echo "[$w] reusing hmmlearn timing $dir/hl.json" >&2
  else
    echo "[$w] hmmlearn fit, $HL_ITERS iteration(s) on ${rows/#0/all} rows" >&2
    "$PY" benches/hmm_bench.py hmmlearn --k "$K" --train "$dir/train.csv" --lengths "$dir/lengths.txt" \
      --test "$dir/test.csv" --iters "$HL_ITERS" --rows "$rows" --out "$dir/hl.json" > /dev/null
  fi
  ROWS+=("$w $K $D $dir")
done

"$PY" - "$N" "${ROWS[@]}" <<'PYEOF'
import json, sys
n = int(sys.argv[1])
def load(p): return json.load(open(p))
print(f"{'wl':<3}{'K':>4}{'D':>4}{'N':>7} | {'jphmm s/it':>10} {'hmmlearn s/it':>14} {'ratio':>7} | "
      f"{'jphmm cpu-s/it':>14} {'hmmlearn cpu-s/it':>17} {'ratio':>6} | {'GFLOP/s':>8} | "
      f"{'LL/obs jphmm':>12} {'@same it':>9} {'hmmlearn':>9} {'truth':>9}")
for row in sys.argv[2:]:
    w, k, d, dir = row.split(maxsplit=3)
    k, d = int(k), int(d)
    jp, hl = load(f"{dir}/jp_fit.json"), load(f"{dir}/hl.json")
    jspi = jp["seconds_per_iteration"]
    hspi = hl["seconds_per_iteration"] * n / hl["rows"]
    star = "*" if hl["rows"] < n else " "
    flops = 2 * k * n * d * d + 6 * n * k * k + 4 * n * k * d
    jcpu = jp.get("cpu_seconds_per_iteration") or float("nan")
    hcpu = hl["cpu_seconds_per_iteration"] * n / hl["rows"]
    print(f"{w:<3}{k:>4}{d:>4}{n:>7} | {jspi:>10.3f} {hspi:>13.1f}{star} {hspi / jspi:>7.0f} | "
          f"{jcpu:>14.2f} {hcpu:>16.1f}{star} {hcpu / jcpu:>6.0f} | {flops / jspi / 1e9:>8.1f} | "
          f"{load(f'{dir}/jp_score.json')['per_observation']:>12.4f} {load(f'{dir}/jp_score_short.json')['per_observation']:>9.4f} "
          f"{hl['heldout_ll_per_obs']:>9.4f} {load(f'{dir}/truth_score.json')['per_observation']:>9.4f}")
print("* hmmlearn timed on fewer rows and extrapolated linearly to N (its held-out LL is then from that smaller fit).")
print(f"GFLOP/s = lower-bound flops (2KND^2 + 6NK^2 + 4NKD) / jphmm seconds per iteration.")
PYEOF
