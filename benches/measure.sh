#!/usr/bin/env bash
# The project's measurements, by section. Each section runs its commands and writes one
# record, docs/measurements/<section>.json: every command line as run, its wall-clock
# seconds, exit status and output (parsed when it is JSON), the machine and the date.
# docs/measurements.md is then regenerated from those records and
# docs/measurements/template.md by benches/measurements.py render (run at the end).
#
# Usage: benches/measure.sh --list
#        benches/measure.sh [--only SECTION[,SECTION…]] [--cheap | --slow]
#   --list   the sections, with their kind (cheap / timing / slow) and what they need
#   --only   run these sections (default: every section)
#   --cheap  run only the cheap sections (no timing, no paper-scale jobs)
#   --slow   run only the others: the timing and slow sections, on an idle machine (hours)
#   Without --only, --cheap or --slow every section runs.
# Env:   JP=<jphmm binary> (default: a release build, `cargo build --release`)
#        M=<scratch root for the work, stimuli and results the sections make> (default work/measure)
#        VENV_HMM=/tmp/hmmvenv VENV_DLIB=/tmp/dlibvenv (throwaway virtualenvs, from PyPI)
# Sections that need the paper-scale demo's outputs (table1, realism, chain, structure,
# online-load, paper-demo's benchmarks) run `jphmm demo` into $M first when they are missing.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
. benches/common.sh
M=${M:-work/measure}
OUT=docs/measurements
VENV_HMM=${VENV_HMM:-/tmp/hmmvenv}
VENV_DLIB=${VENV_DLIB:-/tmp/dlibvenv}
export JPHMM_NO_PROGRESS=1

# name|kind|what it needs
SECTIONS=(
  "build|slow,timing|a fresh clone, cargo, the paper-scale demo and ./scripts/test (about 20 min idle)"
  "bench|timing|jphmm bench actor, aam, hmm; jphmm demo --quick three times"
  "paper-demo|slow,timing|jphmm demo at paper scale from nothing (about 6 min idle), then jphmm bench models, pools, aam --full 3600"
  "hmm-init|cheap|hmmlearn 0.3.3 from PyPI; a few minutes"
  "aam-fit|timing|jphmm bench fit --seconds 20, three runs"
  "aam-bootstrap|slow|a 600 s actor bootstrapped over 4 rounds, a 3600 s actor tracked (about 20 min idle)"
  "dlib|cheap|dlib-bin and the face-recognition-models predictor from PyPI, ffmpeg; a few minutes"
  "online-load|slow,timing|jphmm bench serve on the quick and the bmvc2003 pools; chromium for the browser test"
  "hmm-vs-hmmlearn|slow,timing|hmmlearn 0.3.3; its EM takes hours on workloads B and C"
  "glmm-vs-lme4|cheap|Rscript with lme4 and jsonlite; about a minute"
  "mixed-recovery|cheap|cargo test --release --test analyse_mixed -- --ignored (a test build; about a minute)"
  "power|slow|jphmm power at the paper's design (about 8 min)"
  "table1|slow|the paper-scale demo's pool and pilot"
  "realism|slow|the paper-scale demo's pool"
  "chain|slow|the paper-scale demo's models and track"
  "structure|slow|the paper-scale demo's models and track; cargo test --release --test models"
  "real-video|slow|benches/webcam_walk.sh: ../shared/data/webcam/cap12.mp4, dlib"
  "real-video-clips|slow|benches/webcam_walk.sh on cap12.mp4 and cap13.mp4 (experiments/webcam2.toml), dlib"
  "tracker-noise|cheap|cargo test --release --test actor_noise (a test build)"
  "gcv-quick|cheap|two quick demos (about a minute each)"
  "generic-tracker|slow|jphmm demo --experiment experiments/generic_tracker.toml (about 25 min idle)"
  "footage-length|slow|benches/footage_length.sh: the default actor at 67, 240 and 900 s under webcam.toml's and bmvc2003.toml's [models] (about 15 min idle)"
)

list() {
  printf '%-16s %-12s %s\n' section kind needs
  for s in "${SECTIONS[@]}"; do IFS='|' read -r n k w <<<"$s"; printf '%-16s %-12s %s\n' "$n" "$k" "$w"; done
}

ONLY=""
CHEAP=0
while [ $# -gt 0 ]; do
  case $1 in
    --list) list; exit 0 ;;
    --only) ONLY="${ONLY:+$ONLY,}$2"; shift 2 ;;
    --only=*) ONLY="${ONLY:+$ONLY,}${1#--only=}"; shift ;;
    --cheap) CHEAP=1; shift ;;
    --slow) CHEAP=2; shift ;;
    -h|--help) awk 'NR > 1 && !/^#/ { exit } NR > 1 { sub(/^# ?/, ""); print }' "$0"; exit 0 ;;
    *) echo "benches/measure.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
known() { for s in "${SECTIONS[@]}"; do [ "${s%%|*}" = "$1" ] && return 0; done; return 1; }
kind() { for s in "${SECTIONS[@]}"; do [ "${s%%|*}" = "$1" ] && { IFS='|' read -r _ k _ <<<"$s"; echo "$k"; }; done; }
WANT=()
if [ -n "$ONLY" ]; then
  IFS=',' read -r -a WANT <<<"$ONLY"
  for w in "${WANT[@]}"; do known "$w" || { echo "benches/measure.sh: no section $w (see --list)" >&2; exit 2; }; done
else
  for s in "${SECTIONS[@]}"; do
    n=${s%%|*}
    k=$(kind "$n")
    if [ $CHEAP = 0 ] || { [ $CHEAP = 1 ] && [ "$k" = cheap ]; } || { [ $CHEAP = 2 ] && [ "$k" != cheap ]; }; then
      WANT+=("$n")
    fi
  done
fi

jphmm_binary
JP=$(readlink -f "$JP")
mkdir -p "$OUT" "$M"

# --- recording -------------------------------------------------------------------
# RAW is the current section's scratch directory; every `run` adds one command to it.
RAW=""
begin() { RAW=$(mktemp -d); echo "== $1" >&2; date -u +%FT%TZ >"$RAW/started"; cut -d' ' -f1-3 /proc/loadavg >"$RAW/load_start"; }
# run ID CMD...: runs CMD (from the repository root), recording it as command ID.
run() {
  local id=$1; shift
  printf '%q ' "$@" | sed 's/ $//' >"$RAW/$id.cmd"
  echo "   $id: $(cat "$RAW/$id.cmd")" >&2
  local t0 t1 rc=0
  t0=$(date +%s.%N)
  "$@" >"$RAW/$id.out" 2>"$RAW/$id.err" || rc=$?
  t1=$(date +%s.%N)
  echo "$rc" >"$RAW/$id.rc"
  python3 -c "print($t1 - $t0)" >"$RAW/$id.seconds"
  if [ "$rc" != 0 ]; then echo "   $id exited $rc; last lines of its error output:" >&2; tail -5 "$RAW/$id.err" >&2; fi
  return 0
}
# runsh ID 'SHELL COMMAND': the same for a pipeline, recorded as written.
runsh() { local id=$1; shift; run "$id" bash -c "$1"; printf '%s' "$1" >"$RAW/$id.cmd"; }
# file ID PATH: records a file the commands wrote (JSON parsed), as output ID.
file() { printf 'cat %q' "$2" >"$RAW/$1.cmd"; cp "$2" "$RAW/$1.out" 2>/dev/null || : >"$RAW/$1.out"; echo 0 >"$RAW/$1.rc"; }
end() {
  cut -d' ' -f1-3 /proc/loadavg >"$RAW/load_end"
  python3 benches/measurements.py record "$1" "$RAW" "$OUT/$1.json" "$JP"
  rm -rf "$RAW"
}

# paper_demo: the paper-scale demo's outputs in $M (run when missing).
paper_demo() {
  if [ ! -f "$M/work/bmvc2003/models/summary.json" ] || [ ! -f "$M/stimuli/bmvc2003/manifest.json" ]; then
    echo "   (running the paper-scale demo into $M first)" >&2
    "$JP" demo --work "$M/work" --stimuli "$M/stimuli" --results "$M/results" >/dev/null
  fi
}
quick_demo() {
  [ -f "$M/stimuli/quick/manifest.json" ] ||
    "$JP" demo --quick --work "$M/work" --stimuli "$M/stimuli" --results "$M/results" >/dev/null
}

# --- sections --------------------------------------------------------------------
sec_build() {
  local c; c=$(mktemp -d)
  git clone -q "$ROOT" "$c/jphmm"
  run clone_head git -C "$c/jphmm" rev-parse HEAD
  run cargo_build bash -c "cd $c/jphmm && CARGO_TARGET_DIR=$c/target cargo build --release --quiet"
  run demo bash -c "cd $c/jphmm && CARGO_TARGET_DIR=$c/target cargo run --release --quiet -- demo --json"
  run test bash -c "cd $c/jphmm && CARGO_TARGET_DIR=$c/target ./scripts/test 2>&1"
  rm -rf "$c"
}
sec_bench() {
  run actor "$JP" bench actor --frames 2000 --runs 3 --json
  run aam "$JP" bench aam --frames 1000 --runs 3 --json
  run hmm_a "$JP" bench hmm --workload a --json
  local q; q=$(mktemp -d)
  for i in 1 2 3; do
    rm -rf "$q"/*
    run "quick_demo_$i" "$JP" demo --quick --work "$q/work" --stimuli "$q/stimuli" --results "$q/results" --json
  done
  rm -rf "$q"
}
sec_paper_demo() {
  rm -rf "$M/work/bmvc2003" "$M/stimuli/bmvc2003" "$M/results/bmvc2003-pilot"
  run demo "$JP" demo --work "$M/work" --stimuli "$M/stimuli" --results "$M/results" --json
  file aam_build "$M/work/bmvc2003/aam/build.json"
  file models_summary "$M/work/bmvc2003/models/summary.json"
  run bench_models "$JP" bench models --models "$M/work/bmvc2003/models" --runs 21 --json
  run bench_pools "$JP" bench pools --experiment experiments/bmvc2003.toml --work "$M/work" \
    --stimuli "$M/bench-pools/stimuli" --results "$M/bench-pools/results"
  run aam_full "$JP" bench aam --full 3600 --json
}
sec_hmm_init() {
  venv "$VENV_HMM" hmmlearn hmmlearn==0.3.3
  local w="$M/hmm-init"
  run n_init_1 env JP="$JP" VENV="$VENV_HMM" WORK="$w" DATA_SEEDS="1 2 3" N_INIT=1 benches/hmm_init_vs_hmmlearn.sh
  run n_init_3 env JP="$JP" VENV="$VENV_HMM" WORK="$w" DATA_SEEDS="1 2 3" N_INIT=3 REUSE_HL=1 benches/hmm_init_vs_hmmlearn.sh
  run n_init_5 env JP="$JP" VENV="$VENV_HMM" WORK="$w" DATA_SEEDS="1 2 3" N_INIT=5 REUSE_HL=1 benches/hmm_init_vs_hmmlearn.sh
}
sec_aam_fit() {
  for i in 1 2 3; do run "fit_$i" "$JP" bench fit --seconds 20 --json; done
}
sec_aam_bootstrap() {
  local a="$M/A600" b="$M/boot600"
  rm -rf "$a" "$b"
  run actor "$JP" actor --seconds 600 --out "$a" --annotations "$a/ann" --annotated-frames 20
  run bootstrap "$JP" aam bootstrap --video "$a" --annotations "$a/ann" --out "$b" --oracle "$a/landmarks.csv" \
    --max-rounds 4 --json
  file rounds "$b/rounds.csv"
  local l="$M/A3600" lb="$M/boot3600"
  rm -rf "$l" "$lb"
  run actor_3600 "$JP" actor --seconds 3600 --out "$l" --annotations "$l/ann" --annotated-frames 20
  run bootstrap_3600 "$JP" aam bootstrap --video "$l" --annotations "$l/ann" --out "$lb" --oracle "$l/landmarks.csv" \
    --max-rounds 1 --json
  rm -rf "$a" "$b" "$l" "$lb"
}
sec_dlib() {
  run compare env JP="$JP" VENV="$VENV_DLIB" WORK="$M/dlib" benches/dlib_vs_jphmm.sh
}
sec_online_load() {
  quick_demo
  for i in 1 2 3; do
    run "quick_$i" "$JP" bench serve --experiment experiments/quick.toml --stimuli "$M/stimuli" --participants 200 --think-ms 100 --json
  done
  run slowthink_quick "$JP" bench serve --experiment experiments/quick.toml --stimuli "$M/stimuli" --participants 200 --think-ms 1000 --json
  paper_demo
  for i in 1 2; do
    run "bmvc2003_$i" "$JP" bench serve --experiment experiments/bmvc2003.toml --stimuli "$M/stimuli" --participants 200 --think-ms 100 --json
  done
  runsh browser "cargo test --release --test serve_browser -- --nocapture 2>&1"
}
sec_hmm_vs_hmmlearn() {
  run speed env JP="$JP" VENV="$VENV_HMM" benches/hmm_vs_hmmlearn.sh
  run heldout_ac env JP="$JP" VENV="$VENV_HMM" JP_ITERS=5 HL_ITERS=2 benches/hmm_vs_hmmlearn.sh a c
  run heldout_b env JP="$JP" VENV="$VENV_HMM" HL_ITERS=1 HL_ROWS_B=88000 benches/hmm_vs_hmmlearn.sh b
}
sec_glmm_vs_lme4() {
  run compare env JP="$JP" WORK="$M/glmm" benches/glmm_vs_lme4.sh
}
sec_mixed_recovery() {
  runsh recovery "cargo test --release --test analyse_mixed -- --ignored --nocapture 2>&1"
}
sec_power() {
  run power "$JP" power --experiment experiments/bmvc2003.toml --effect 0.54 --subjects 20,40,80 \
    --stimuli 23,46,92 --simulations 50 --seed 1 --json
}
sec_table1() {
  paper_demo
  run dynamics "$JP" analyse "$M/results/bmvc2003-pilot" --format json
  rm -rf "$M/results/bmvc2003-pilot-discriminator"
  run discriminator "$JP" pilot --experiment experiments/bmvc2003.toml --stimuli "$M/stimuli" --observer discriminator \
    --seed 7 --out "$M/results/bmvc2003-pilot-discriminator" --json
}
sec_realism() {
  paper_demo
  run realism "$JP" realism --experiment experiments/bmvc2003.toml --stimuli "$M/stimuli" --json
}
sec_chain() {
  paper_demo
  run chain "$JP" chain --models "$M/work/bmvc2003/models" --track "$M/work/bmvc2003/track.track" \
    --caps 80,100,150,200 --json
}
sec_structure() {
  paper_demo
  run structure "$JP" structure --models "$M/work/bmvc2003/models" --track "$M/work/bmvc2003/track.track" --json
  runsh structure_test "cargo test --release --test models jphmm_reproduces_temporal_structure -- --nocapture 2>&1"
}
# The walk's WORK is work/webcam: the experiment files' [source] names the mark-up there.
sec_real_video() {
  run walk env JP="$JP" VENV="$VENV_DLIB" benches/webcam_walk.sh
}
sec_real_video_clips() {
  run walk env JP="$JP" VENV="$VENV_DLIB" CLIPS="cap12 cap13" ANNOTATED="20 12" \
    EXPERIMENT=experiments/webcam2.toml benches/webcam_walk.sh
  run rounds cat work/webcam2/bootstrap/rounds.csv
  run segments "$JP" track export work/webcam2/track.track --csv /dev/null
}
sec_tracker_noise() {
  runsh noise_test "cargo test --release --test actor_noise -- --nocapture 2>&1"
  local d; d=$(mktemp -d)
  run default_actor "$JP" actor --seconds 20 --seed 3 --out "$d/actor"
  runsh default_noise_sha256 "sha256sum $d/actor/landmarks.csv | cut -d' ' -f1"
  rm -rf "$d"
}
sec_gcv_quick() {
  local g="$M/gcv" fixed
  rm -rf "$g"
  mkdir -p "$g"
  fixed="$g/quick_fixed.toml"
  # quick.toml with a fixed smoothing period: name and [models] smoothing_period changed.
  sed -e 's/^name = "quick"/name = "quick_fixed"/' -e 's/^\[models\]$/[models]\nsmoothing_period = 10.0/' \
    experiments/quick.toml >"$fixed"
  for e in experiments/quick.toml "$fixed"; do
    local n; n=$(basename "$e" .toml)
    run "demo_$n" "$JP" demo --experiment "$e" --work "$g/work" --stimuli "$g/stimuli" --results "$g/results" --pilot-subjects 2 --json
    run "realism_$n" "$JP" realism --experiment "$e" --stimuli "$g/stimuli" --json
    run "smoothing_$n" python3 -c 'import json, sys; m = json.load(open(sys.argv[1]))
print(json.dumps({k: m.get(k) for k in ("smoothing", "smoothing_rho", "smoothing_period", "gcv")}))' \
      "$g/work/$n/models/smoothed_pathlet_hmm.json"
  done
}
sec_generic_tracker() {
  local e=experiments/generic_tracker.toml
  run demo "$JP" demo --experiment "$e" --work "$M/work" --stimuli "$M/stimuli" --results "$M/results" --json
  run dynamics "$JP" analyse "$M/results/generic_tracker-pilot" --format json
  rm -rf "$M/results/generic_tracker-pilot-discriminator"
  run discriminator "$JP" pilot --experiment "$e" --stimuli "$M/stimuli" --observer discriminator --seed 7 \
    --out "$M/results/generic_tracker-pilot-discriminator" --json
  run realism "$JP" realism --experiment "$e" --stimuli "$M/stimuli" --json
}

sec_footage_length() {
  run lengths env JP="$JP" OUT="$M/footage-length" benches/footage_length.sh
}

for s in "${WANT[@]}"; do
  begin "$s"
  "sec_${s//-/_}"
  end "$s"
done
python3 benches/measurements.py render
