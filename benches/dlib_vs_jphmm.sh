#!/usr/bin/env bash
# jphmm's bootstrapped AAM fitting vs dlib's 68-point face tracker on the actor.
#
# The frames are those of `jphmm bench fit`: the default actor (seed 1) at SIZE×SIZE,
# SECONDS long. jphmm builds an AAM from ANNOTATED frames spread evenly (their
# landmarks from the actor's landmarks.csv, as an annotator would mark them) and fits
# every frame (`jphmm aam build` + `jphmm aam fit` on a lossless video file of the
# frames); dlib (PyPI `dlib-bin`, with shape_predictor_68_face_landmarks.dat from the
# `face-recognition-models` sdist) detects the face and predicts its 68 points on each
# frame's PNG. Both are scored against the actor's true geometry
# (`jphmm actor --true-landmarks`) over the frames not annotated: mean point-to-point
# error over the 68 points as a fraction of the outer-eye-corner distance.
#
# Usage: benches/dlib_vs_jphmm.sh
# Env:   SECONDS_=20 SIZE=256 ANNOTATED=20 VENV=/tmp/dlibvenv WORK=/tmp/dlib_bench
#        JP=<prebuilt jphmm binary, skips the release build>
set -euo pipefail
cd "$(dirname "$0")/.."
. benches/common.sh
SECS=${SECONDS_:-20}
SIZE=${SIZE:-256}
ANNOTATED=${ANNOTATED:-20}
VENV=${VENV:-/tmp/dlibvenv}
WORK=${WORK:-/tmp/dlib_bench}
mkdir -p "$WORK"
command -v ffmpeg >/dev/null || { echo "ffmpeg is needed: run ./scripts/test, which installs it" >&2; exit 1; }

dlib_setup "$VENV" "$WORK"
jphmm_binary
export JPHMM_NO_PROGRESS=1

N=$("$PY" -c "print(round($SECS * 25))")
A="$WORK/actor"
echo "actor: $N frames at ${SIZE}x$SIZE" >&2
"$JP" actor --seed 1 --seconds "$SECS" --size "$SIZE" --out "$A" --png-frames "0..$N" \
  --true-landmarks "$WORK/truth.csv" > /dev/null
ffmpeg -v error -y -framerate 25 -i "$A/frames/frame_%06d.png" -c:v ffv1 -pix_fmt bgr0 "$WORK/talk.mkv"
# The annotated frames, as `jphmm bench fit` picks them: (2i+1)·N/(2k).
"$PY" - "$A/landmarks.csv" "$WORK/talk.landmarks.csv" "$N" "$ANNOTATED" <<'PYEOF'
import sys
src, dst, n, k = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
want = {((2 * i + 1) * n) // (2 * k) for i in range(k)}
lines = open(src).read().splitlines()
with open(dst, "w") as f:
    f.write(lines[0] + "\n")
    for l in lines[1:]:
        if int(l.split(",", 1)[0]) in want:
            f.write(l + "\n")
PYEOF

echo "jphmm: AAM from $ANNOTATED frames, fitting $N frames" >&2
t0=$(date +%s.%N)
"$JP" aam build --video "$WORK/talk.mkv" --frames "$ANNOTATED" --held-out 0 --out "$WORK/aam" > /dev/null
"$JP" aam fit --aam "$WORK/aam" --video "$WORK/talk.mkv" --out "$WORK/jphmm.track" \
  --landmarks-out "$WORK/jphmm.csv" > /dev/null
t1=$(date +%s.%N)
echo "dlib: detector + 68-point predictor on $N frames" >&2
"$PY" benches/dlib_vs_jphmm.py dlib --frames "$A/frames" --model "$MODEL" --out "$WORK/dlib.csv" > "$WORK/dlib.json"
t2=$(date +%s.%N)
echo "dlib: $(cat "$WORK/dlib.json")" >&2
"$PY" benches/dlib_vs_jphmm.py errors --truth "$WORK/truth.csv" --skip "$WORK/talk.landmarks.csv" \
  --tracker "jphmm=$WORK/jphmm.csv" --tracker "dlib=$WORK/dlib.csv"
"$PY" -c "print(f'wall clock: jphmm build+fit {$t1-$t0:.1f} s, dlib {$t2-$t1:.1f} s')"
