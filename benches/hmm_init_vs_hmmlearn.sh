#!/usr/bin/env bash
# How often jphmm's and hmmlearn 0.3.3's Gaussian HMM fits reach the best optimum,
# over the initialisation seeds, on a small well-separated problem.
#
# Data: a random sticky ground-truth HMM (benches/hmm_bench.py gen; K states, D
# dims), N training rows in one sequence and a held-out sequence of N/10 rows.
# Each tool fits K states for up to ITERS EM iterations (tol 1e-2, both tools'
# default) once per seed 0..SEEDS-1: jphmm with `--seed s` (its default
# `--n-init`, or N_INIT if set), hmmlearn with `random_state=s` (scikit-learn
# KMeans, n_init=10). The best optimum is the highest held-out log-likelihood per
# observation over all fits of both tools; a fit reaches it when it is within
# REL (relative, default 1e-3) of it.
#
# Usage: benches/hmm_init_vs_hmmlearn.sh
# Env:   K=6 D=8 N=6000 ITERS=50 SEEDS=20 DATA_SEEDS="1" REL=1e-3 N_INIT=<jphmm default>
#        VENV=/tmp/hmmvenv WORK=/tmp/hmm_init_bench JP=<prebuilt jphmm binary, skips the build>
#        REUSE_HL=1 (keep earlier hmmlearn fits in $WORK)
set -euo pipefail
cd "$(dirname "$0")/.."
. benches/common.sh
K=${K:-6}
D=${D:-8}
N=${N:-6000}
ITERS=${ITERS:-50}
SEEDS=${SEEDS:-20}
DATA_SEEDS=${DATA_SEEDS:-1}
REL=${REL:-1e-3}
VENV=${VENV:-/tmp/hmmvenv}
WORK=${WORK:-/tmp/hmm_init_bench}
mkdir -p "$WORK"

venv "$VENV" hmmlearn hmmlearn==0.3.3
PY="$VENV/bin/python"
jphmm_binary
export JPHMM_NO_PROGRESS=1
NI=()
if [ -n "${N_INIT:-}" ]; then NI=(--n-init "$N_INIT"); fi

for ds in $DATA_SEEDS; do
  dir="$WORK/k${K}_d${D}_n${N}_s${ds}"
  if [ ! -f "$dir/test.csv" ]; then
    "$PY" benches/hmm_bench.py gen --k "$K" --d "$D" --n "$N" --seqs 1 --seed "$ds" --out "$dir"
  fi
  echo "[data seed $ds] jphmm: $SEEDS fits" >&2
  : > "$dir/jp.txt"
  for s in $(seq 0 $((SEEDS - 1))); do
    "$JP" hmm fit --data "$dir/train.csv" --lengths "$dir/lengths.txt" --states "$K" --iters "$ITERS" \
      --seed "$s" "${NI[@]}" --out "$dir/jp_$s.json" > /dev/null
    "$JP" hmm score --model "$dir/jp_$s.json" --data "$dir/test.csv" --json >> "$dir/jp.txt"
  done
  if [ "${REUSE_HL:-0}" = 1 ] && [ -f "$dir/hl.json" ]; then
    echo "[data seed $ds] reusing hmmlearn fits $dir/hl.json" >&2
  else
    echo "[data seed $ds] hmmlearn: $SEEDS fits" >&2
    "$PY" benches/hmm_bench.py fits --k "$K" --train "$dir/train.csv" --lengths "$dir/lengths.txt" \
      --test "$dir/test.csv" --iters "$ITERS" --seeds "$SEEDS" --out "$dir/hl.json"
  fi
  "$JP" hmm score --model "$dir/truth.json" --data "$dir/test.csv" --json > "$dir/truth_score.json"
done

"$PY" - "$WORK" "$K" "$D" "$N" "$REL" $DATA_SEEDS <<'PYEOF'
import json, sys
work, k, d, n, rel = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4], float(sys.argv[5])
print(f"K={k} D={d} N={n}: fits reaching the best held-out optimum (within {rel:g} relative)")
print(f"{'data seed':>9} | {'best LL/obs':>11} {'truth':>9} | {'jphmm':>7} {'hmmlearn':>9} | {'jphmm worst':>11} {'hmmlearn worst':>14}")
tot = [0, 0, 0]
for ds in sys.argv[6:]:
    dir = f"{work}/k{k}_d{d}_n{n}_s{ds}"
    jp = [json.loads(l)["per_observation"] for l in open(f"{dir}/jp.txt")]
    hl = [r["heldout_ll_per_obs"] for r in json.load(open(f"{dir}/hl.json"))["fits"]]
    truth = json.load(open(f"{dir}/truth_score.json"))["per_observation"]
    best = max(jp + hl)
    ok = lambda v: v >= best - rel * abs(best)
    a, b = sum(map(ok, jp)), sum(map(ok, hl))
    tot[0] += a; tot[1] += b; tot[2] += len(jp)
    print(f"{ds:>9} | {best:>11.4f} {truth:>9.4f} | {a:>3}/{len(jp):<3} {b:>5}/{len(hl):<3} | {min(jp):>11.4f} {min(hl):>14.4f}")
if len(sys.argv) > 7:
    print(f"{'all':>9} | {'':>11} {'':>9} | {tot[0]:>3}/{tot[2]:<3} {tot[1]:>5}/{tot[2]:<3} |")
PYEOF
