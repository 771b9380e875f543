#!/usr/bin/env bash
# Warm and cold frames of two pofvol binaries under each streamed culling mode, alternated
# A/B in the same minutes: warm frames (tools/warm_ab.py, --frames after a first frame) on
# CThead and on the 192x192x256 phantom of tools/bitcheck.sh, each under --cull feedback,
# pof and none; then cold first frames (tools/cold_frame_ab.py, page cache dropped before
# each round, needs root; skipped with a note otherwise) on the phantom.
#
#   tools/culling_ab.sh BEFORE_BINARY AFTER_BINARY [WORKDIR]     (ROUNDS=6 by default)
set -euo pipefail
before=$(realpath "$1")
after=$(realpath "$2")
work=${3:-$(mktemp -d)}
mkdir -p "$work"
here=$(cd "$(dirname "$0")/.." && pwd)
data=${POFVOL_DATA:-$here/../shared/data}
tf=$here/tf/cthead.json
rounds=${ROUNDS:-6}

if [ ! -d "$work/ct.store" ]; then
    "$after" convert "$data/cthead_256x256x113_uint16.raw" -o "$work/ct.store" --spacing 1 1 2 >/dev/null
    "$after" pof "$work/ct.store" --tf "$tf" >/dev/null
fi
if [ ! -d "$work/ph.store" ]; then
    "$after" synth -o "$work/ph.store" --dims 192 192 256 --levels auto >/dev/null
    "$after" pof "$work/ph.store" --tf "$tf" >/dev/null
fi

variants() { # the two binaries under each mode, interleaved
    for cull in feedback pof none; do
        echo "$cull-before=$before,--cull,$cull" "$cull-after=$after,--cull,$cull"
    done
}
for store in ct ph; do
    echo "== warm, $store, 512x512, (60, 30), lod 0"
    # shellcheck disable=SC2046
    python3 "$here/tools/warm_ab.py" --store "$work/$store.store" --tf "$tf" --rounds "$rounds" \
        --extra "--theta 60 --phi 30 --lod 0" $(variants)
done
if [ "$(id -u)" = 0 ]; then
    echo "== cold, ph, 512x512, (60, 30), lod 0"
    # shellcheck disable=SC2046
    python3 "$here/tools/cold_frame_ab.py" --store "$work/ph.store" --tf "$tf" --rounds "$rounds" \
        --extra "--theta 60 --phi 30 --lod 0" $(variants)
else
    echo "cold frames skipped: dropping the page cache needs root"
fi
