#!/usr/bin/env bash
# The walk from a raw webcam clip to Table 1 (docs/real-video.md), with dlib's
# 68-point predictor as the annotator: it marks up the first frames and, in the
# bootstrap, the worst frames of every round (the `oracle`), where a person
# would use `jphmm annotate`.
#
# 1. ffmpeg writes the clip's frames as PNG; dlib (PyPI `dlib-bin`, with
#    shape_predictor_68_face_landmarks.dat from the `face-recognition-models`
#    sdist) predicts 68 points on every frame: WORK/CLIP.dlib.csv.
# 2. ANNOTATED frames spread evenly become the first mark-up, 1-based iBUG .pts
#    in WORK/CLIP.annotations/, as `jphmm annotate` saves them.
# 3. `jphmm demo --experiment experiments/webcam.toml` bootstraps the AAM from
#    them (oracle: the dlib CSV), trains the four models, builds the pools and
#    runs the pilot; then `jphmm realism` and `jphmm analyse`.
#
# Usage: benches/webcam_walk.sh
# Env:   CLIPS="cap12" ANNOTATED="20" (frames marked up per clip, in CLIPS order)
#        EXPERIMENT=experiments/webcam.toml (its [source] names WORK's mark-up and oracles)
#        DATA=../shared/data/webcam VENV=/tmp/dlibvenv
#        WORK=work/webcam  JP=<prebuilt jphmm binary, skips the release build>
# Several clips: CLIPS="cap12 cap13" ANNOTATED="20 12" EXPERIMENT=experiments/webcam2.toml
set -euo pipefail
cd "$(dirname "$0")/.."
. benches/common.sh
CLIPS=${CLIPS:-cap12}
DATA=${DATA:-../shared/data/webcam}
read -r -a ANNOTATED_LIST <<<"${ANNOTATED:-20}"
VENV=${VENV:-/tmp/dlibvenv}
WORK=${WORK:-work/webcam}
mkdir -p "$WORK"
command -v ffmpeg >/dev/null || { echo "ffmpeg is needed: run ./scripts/test, which installs it" >&2; exit 1; }
for CLIP in $CLIPS; do
  [ -f "$DATA/$CLIP.mp4" ] || { echo "$DATA/$CLIP.mp4: no such clip (see ../shared/data/webcam/README.md)" >&2; exit 1; }
done

dlib_setup "$VENV" "$WORK"
jphmm_binary
export JPHMM_NO_PROGRESS=1

I=0
for CLIP in $CLIPS; do
ANNOTATED=${ANNOTATED_LIST[$I]:-${ANNOTATED_LIST[0]}}
I=$((I + 1))
ORACLE="$WORK/$CLIP.dlib.csv"
if [ ! -f "$ORACLE" ]; then
  mkdir -p "$WORK/$CLIP.frames"
  ffmpeg -v error -y -i "$DATA/$CLIP.mp4" -start_number 0 "$WORK/$CLIP.frames/frame_%06d.png"
  echo "dlib: 68 points on every frame of $CLIP" >&2
  "$PY" benches/dlib_vs_jphmm.py dlib --frames "$WORK/$CLIP.frames" --model "$MODEL" --out "$ORACLE" >&2
  rm -rf "$WORK/$CLIP.frames"
fi

# The first mark-up: ANNOTATED frames (2i+1)·N/(2k), as .pts (1-based).
ANN="$WORK/$CLIP.annotations"
if [ ! -d "$ANN" ]; then
  "$PY" - "$ORACLE" "$ANN" "$ANNOTATED" <<'PYEOF'
import os, sys
src, out, k = sys.argv[1], sys.argv[2], int(sys.argv[3])
rows = open(src).read().splitlines()[1:]
n = len(rows)
want = sorted({((2 * i + 1) * n) // (2 * k) for i in range(k)})
os.makedirs(out + ".tmp", exist_ok=True)
for r in rows:
    v = r.split(",")
    f = int(v[0])
    if f in want:
        xy = [float(x) for x in v[1:]]
        with open(os.path.join(out + ".tmp", f"{f:06d}.pts"), "w") as p:
            p.write("version: 1\nn_points: 68\n{\n")
            for i in range(68):
                p.write(f"{xy[2 * i] + 1:.3f} {xy[2 * i + 1] + 1:.3f}\n")
            p.write("}\n")
os.rename(out + ".tmp", out)
PYEOF
fi
done

EXP=${EXPERIMENT:-experiments/webcam.toml}
TRACK="work/$(basename "$EXP" .toml)/track.track"
"$JP" demo --experiment "$EXP"
"$JP" realism --experiment "$EXP"

# Model seeds 7, 8 and 9 (the experiment's is 7), each with its own pool, under
# both observers: the medians in docs/measurements.md.
for S in 7 8 9; do
  R="$WORK/$(basename "$EXP" .toml)-seed$S"
  if [ ! -f "$R/models/summary.json" ]; then
    "$JP" train --track "$TRACK" --out "$R/models" --seed "$S" \
      --jphmm-states auto --appearance-hmm-states auto --pathlet-hmm-states auto \
      --pathlet-max-dims 60 --holdout 0.25 --calibrate > /dev/null
  fi
  "$JP" pools --experiment "$EXP" --models "$R/models" --stimuli "$R/stimuli" --results "$R/results" --force > /dev/null
  for O in dynamics discriminator; do
    rm -rf "$R/pilot-$O"
    "$JP" pilot --experiment "$EXP" --stimuli "$R/stimuli" --observer "$O" --out "$R/pilot-$O" > /dev/null
    "$JP" analyse "$R/pilot-$O" --format csv 2>/dev/null | "$PY" -c "
import csv, sys
rows = {r['comparison']: r for r in csv.DictReader(sys.stdin) if not r['subject']}
print('seed $S, $O observer:', ', '.join(f\"{k} {float(r['percent_jphmm']):.0f} % (sig {float(r['significance']):.2f})\" for k, r in rows.items()))
"
  done
  "$JP" realism --experiment "$EXP" --stimuli "$R/stimuli" --json > "$R/realism.json"
  "$PY" -c "
import json
r = json.load(open('$R/realism.json'))
m = [x for x in r['rows'] if x['model'] == 'jphmm'][0]
v = dict(zip(r['measures'], m['values']))
print('seed $S realism, jphmm: jump ratio %.2f, velocity KS %.3f' % (v['jump_ratio'], v['velocity_ks']))
c = json.load(open('$R/models/summary.json'))['calibration']['settings']
k = c['candidates'][c['chosen']]
print('seed $S states: ' + ', '.join('%s %d' % (x['key'], x['chosen']) for x in json.load(open('$R/models/summary.json'))['calibration']['states']))
print('seed $S calibration: residual %s, innovations %s (score %.3f, defaults %.3f, margin %.3f)' % (k['residual'], k['innovations'], k['score'], c['candidates'][0]['score'], c['margin']))
"
done
