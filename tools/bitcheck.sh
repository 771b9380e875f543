#!/usr/bin/env bash
# The bit-identity guard: renders the same scenes with two pofvol binaries and checks that
# the images (PFM, byte for byte) and the decision stats (bricks_*, samples, level_bricks,
# bytes_read, level) are the same. Exit 0 when every scene matches, 1 otherwise.
#
#   tools/bitcheck.sh BEFORE_BINARY AFTER_BINARY [WORKDIR]
#
# Scenes: CThead (../shared/data) and a 192x192x256 synth phantom with levels, each under
# --cull none|pof|feedback|exact, two views (orthographic and perspective), plus --shade,
# --lod auto, threshold 0.9, --caster scalar and simd8, and 1 and 2 threads. Stores and
# POFs are made once with AFTER (the store format is shared by both binaries).
set -euo pipefail
before=$(realpath "$1")
after=$(realpath "$2")
work=${3:-$(mktemp -d)}
mkdir -p "$work"
here=$(cd "$(dirname "$0")/.." && pwd)
data=${POFVOL_DATA:-$here/../shared/data}
tf_ct=$here/tf/cthead.json
[ -f "$tf_ct" ] || tf_ct=$data/../peers/tf/cthead.json

if [ ! -d "$work/ct.store" ]; then
    "$after" convert "$data/cthead_256x256x113_uint16.raw" -o "$work/ct.store" --spacing 1 1 2 >/dev/null
    "$after" pof "$work/ct.store" --tf "$tf_ct" >/dev/null
fi
if [ ! -d "$work/ph.store" ]; then
    "$after" synth -o "$work/ph.store" --dims 192 192 256 --levels auto >/dev/null
    "$after" pof "$work/ph.store" --tf "$tf_ct" >/dev/null
fi

fields='bricks_total bricks_empty bricks_visible bricks_culled bricks_cast bricks_culled_pof bricks_culled_feedback bricks_terminated samples bytes_read level level_bricks worker_samples'
fail=0
n=0
run() { # name store extra-flags...
    local name=$1 store=$2
    shift 2
    for bin in before after; do
        local b=$before
        [ $bin = after ] && b=$after
        "$b" render "$work/$store" --tf "$tf_ct" --size "${SIZE:-160x128}" -q \
            -o "$work/$name.$bin.png" --float "$work/$name.$bin.pfm" \
            --stats "$work/$name.$bin.json" "$@" >/dev/null
    done
    n=$((n + 1))
    if ! cmp -s "$work/$name.before.pfm" "$work/$name.after.pfm"; then
        echo "DIFF image: $name ($*)"
        fail=1
    fi
    # One comparison of every decision stat of the two runs.
    if ! python3 - "$work/$name.before.json" "$work/$name.after.json" "$name ($*)" $fields <<'PY'; then
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
diff = [f"DIFF {f}: {sys.argv[3]}: {a.get(f)} -> {b.get(f)}" for f in sys.argv[4:] if a.get(f) != b.get(f)]
if diff:
    print("\n".join(diff))
    sys.exit(1)
PY
        fail=1
    fi
}

for store in ct ph; do
    for cull in none pof feedback exact; do
        run "$store-$cull-ortho" "$store.store" --theta 60 --phi 30 --cull "$cull" --lod 0
        run "$store-$cull-persp" "$store.store" --theta 100 --phi -70 --fov 40 --cull "$cull" --lod 0
    done
    run "$store-shade" "$store.store" --theta 60 --phi 30 --shade --lod 0
    run "$store-t09" "$store.store" --theta 60 --phi 30 --threshold 0.9 --lod 0
    run "$store-scalar" "$store.store" --theta 60 --phi 30 --caster scalar --lod 0
    run "$store-simd8" "$store.store" --theta 60 --phi 30 --caster simd8 --lod 0
    run "$store-1thread" "$store.store" --theta 60 --phi 30 --threads 1 --lod 0
    run "$store-2threads" "$store.store" --theta 60 --phi 30 --threads 2 --lod 0
done
SIZE=64x64 run "ph-lod-auto" ph.store --theta 60 --phi 30 --lod auto
run "ph-lod-1" ph.store --theta 90 --phi -90 --lod 1

if [ $fail = 0 ]; then
    echo "bitcheck: $n scenes, images and stats the same"
else
    echo "bitcheck: differences above"
fi
exit $fail
