#!/usr/bin/env bash
# What-if probes of pathlet space's representation (docs/models.md,
# "Representation probes"): the jump ratio of the held-out footage through
# variants of the resampling, the PCA and the residual that `jphmm chain`
# does not offer, in a NumPy re-implementation of its representation rows.
#
# Usage: benches/representation_probe.sh [TRACK] [--holdout F] [--cap N] [--seed S]
#        (default TRACK: work/bmvc2003/track.track, from `jphmm demo`)
# Env:   VENV=/tmp/probevenv
set -euo pipefail
cd "$(dirname "$0")/.."
. benches/common.sh
VENV=${VENV:-/tmp/probevenv}
TRACK=work/bmvc2003/track.track
if [ $# -gt 0 ] && [ "${1#--}" = "$1" ]; then
  TRACK=$1
  shift
fi
[ -f "$TRACK" ] || { echo "no track at $TRACK: run \`jphmm demo\` first or pass a .track file" >&2; exit 2; }
venv "$VENV" "numpy, scipy" numpy==2.2.6 scipy==1.15.3
exec "$VENV/bin/python" benches/representation_probe.py "$TRACK" "$@"
