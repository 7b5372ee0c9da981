#!/usr/bin/env bash
# How much footage the models need: the default actor cut to several lengths, each trained with the
# [models] of a shipped experiment file, then judged as in benches/webcam_walk.sh (a pool of 6 per
# type, the last 25 % of the track held out as the observers' reference, model seed 7, both observers,
# jphmm realism). 67 s is the length of the development clip cap12.mp4.
#
# Usage: benches/footage_length.sh
# Env:   JP=<jphmm binary> (default: a release build)
#        LENGTHS="67 240 900" (seconds of actor)   RECIPES="webcam bmvc2003" (experiments/<recipe>.toml's [models])
#        OUT=work/footage-length (experiment files, work, stimuli, results)
# Prints one line per length and recipe.
set -euo pipefail
cd "$(dirname "$0")/.."
. benches/common.sh
jphmm_binary
LENGTHS=${LENGTHS:-67 240 900}
RECIPES=${RECIPES:-webcam bmvc2003}
OUT=${OUT:-work/footage-length}
export JPHMM_NO_PROGRESS=1
mkdir -p "$OUT/experiments"

for RECIPE in $RECIPES; do
  for L in $LENGTHS; do
    NAME="${RECIPE}_actor$L"
    E="$OUT/experiments/$NAME.toml"
    # The recipe's file with its name, [source], pool and hold-out replaced.
    python3 - "experiments/$RECIPE.toml" "$E" "$NAME" "$L" <<'PYEOF'
import re, sys
src, out, name, seconds = sys.argv[1:]
s = open(src).read()
s = re.sub(r'(?m)^name = ".*"$', f'name = "{name}"', s)
i, j = s.index("[source]"), s.index("[aam]")
s = s[:i] + f"[source]\nactor_seed = 1\nactor_seconds = {float(seconds)}\n\n" + s[j:]
s = re.sub(r"(?ms)^\[pool\]\n.*?(?=^\[)", "[pool]\nsize = 6\nseed = 2003\nallow_repeats = true\n\n", s)
s = re.sub(r"(?m)^holdout = .*$", "holdout = 0.25", s)
open(out + ".tmp", "w").write(s)
PYEOF
    mv "$E.tmp" "$E"
    DIRS=(--work "$OUT/work" --stimuli "$OUT/stimuli" --results "$OUT/results")
    "$JP" demo --experiment "$E" "${DIRS[@]}" --json >"$OUT/$NAME.demo.json"
    rm -rf "$OUT/results/$NAME-discriminator"
    "$JP" pilot --experiment "$E" --stimuli "$OUT/stimuli" --observer discriminator \
      --out "$OUT/results/$NAME-discriminator" >/dev/null
    "$JP" analyse "$OUT/results/$NAME-discriminator" --format json >"$OUT/$NAME.discriminator.json"
    "$JP" analyse "$OUT/results/$NAME-pilot" --format json >"$OUT/$NAME.dynamics.json"
    "$JP" realism --experiment "$E" --stimuli "$OUT/stimuli" --json >"$OUT/$NAME.realism.json"
    python3 - "$OUT" "$NAME" "$RECIPE" "$L" <<'PYEOF'
import json, sys
out, name, recipe, seconds = sys.argv[1:]
def pct(kind):
    rows = json.load(open(f"{out}/{name}.{kind}.json"))
    return {r["comparison"]: (r["percent_jphmm"], r["significance"]) for r in rows if not r["subject"]}
dyn, disc = pct("dynamics"), pct("discriminator")
r = json.load(open(f"{out}/{name}.realism.json"))
v = {m["model"]: dict(zip(r["measures"], m["values"])) for m in r["rows"]}["jphmm"]
summary = json.load(open(f"{out}/work/{name}/models/summary.json"))
cal = summary.get("calibration") or {}
states = ", ".join(f"{s['key']} {s['chosen']}" for s in cal.get("states", [])) or "fixed states"
st = cal.get("settings")
setting = f"{st['candidates'][st['chosen']]['residual']}/{st['candidates'][st['chosen']]['innovations']}" if st else "not calibrated"
f = lambda d: " ".join(f"{k} {p:.0f} ({s:.2f})" for k, (p, s) in d.items())
print(f"{recipe} {seconds} s: dynamics {f(dyn)}; discriminator vs original {disc['original'][0]:.0f} ({disc['original'][1]:.2f}); "
      f"jump ratio {v['jump_ratio']:.2f}; velocity KS {v['velocity_ks']:.3f}; {states}; {setting}")
PYEOF
  done
done
