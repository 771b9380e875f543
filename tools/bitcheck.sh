#!/usr/bin/env bash
# The bit-identity guard: renders 30 fixed scenes and checks that the images (PFM, byte for
# byte) and the decision stats (bricks_*, samples, level_bricks, bytes_read, level) are
# unchanged. Exit 0 when every scene matches, 1 otherwise.
#
#   tools/bitcheck.sh BEFORE_BINARY AFTER_BINARY [WORKDIR]   two binaries, scene by scene
#   tools/bitcheck.sh --check DIGEST BINARY [WORKDIR]        one binary against a digest
#   tools/bitcheck.sh --digest BINARY [WORKDIR] > DIGEST     write the digest
#
# CI runs `--check tools/bitcheck.digest target/release/pofvol`. After a change that is
# meant to change images or stats, rewrite the digest with `--digest` (and say why in the
# commit). The digest holds one sha256 per scene of its PFM and its decision stats; it leaves
# out `worker_samples`, which is per worker thread and so depends on the core count (the
# two-binary form compares it too, both binaries running on one machine). Every SIMD width
# gives the scalar caster's bits by design (tested), so the digest does not depend on the
# CPU; it does rest on the f64 `exp`/`ln`/`sin`/`cos` of the platform's libm (glibc on
# Linux), which build the camera and the tables.
#
# Scenes: CThead (../shared/data) and a 192x192x256 synth phantom with levels, each under
# --cull none|pof|feedback|exact, two views (orthographic and perspective), plus --shade,
# --lod auto, threshold 0.9, --caster scalar and simd8, and 1 and 2 threads. Stores and
# POFs are made once with the (AFTER) binary (the store format is shared by both binaries).
set -euo pipefail
mode=ab
digest=
case ${1:-} in
--check)
    mode=check
    digest=$(realpath "$2")
    shift 2
    ;;
--digest)
    mode=digest
    shift
    ;;
esac
if [ $mode = ab ]; then
    before=$(realpath "$1")
    shift
fi
after=$(realpath "$1")
work=${2:-$(mktemp -d)}
[ -n "${2:-}" ] || trap 'rm -rf "$work"' EXIT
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
digests=$work/digests.txt
: >"$digests"
render() { # binary name store extra-flags...
    local b=$1 name=$2 store=$3
    shift 3
    "$b" render "$work/$store" --tf "$tf_ct" --size "${SIZE:-160x128}" -q \
        -o "$work/$name.png" --float "$work/$name.pfm" --stats "$work/$name.json" "$@" \
        >/dev/null
}
run() { # name store extra-flags...
    local name=$1 store=$2
    shift 2
    n=$((n + 1))
    if [ $mode != ab ]; then
        render "$after" "$name" "$store" "$@"
        # One line per scene: its name and the sha256 of its image and decision stats.
        python3 - "$work/$name.pfm" "$work/$name.json" "$name" $fields >>"$digests" <<'PY'
import hashlib, json, sys
pfm, stats, name, fields = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4:]
s = json.load(open(stats))
kept = {f: s.get(f) for f in fields if f != "worker_samples"}
h = hashlib.sha256(open(pfm, "rb").read())
h.update(json.dumps(kept, sort_keys=True).encode())
print(name, h.hexdigest())
PY
        return
    fi
    render "$before" "$name.before" "$store" "$@"
    render "$after" "$name.after" "$store" "$@"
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

case $mode in
digest)
    cat "$digests"
    exit 0
    ;;
check)
    if ! diff <(sort "$digest") <(sort "$digests") >"$work/digest.diff"; then
        echo "bitcheck: scenes whose image or stats changed against $digest (< digest, > now):"
        grep '^[<>]' "$work/digest.diff" | cut -c3- | awk '{print $1}' | sort -u | sed 's/^/  /'
        echo "bitcheck: if the change is meant, rewrite it: tools/bitcheck.sh --digest BINARY > $digest"
        exit 1
    fi
    echo "bitcheck: $n scenes, images and stats as in $digest"
    exit 0
    ;;
esac
if [ $fail = 0 ]; then
    echo "bitcheck: $n scenes, images and stats the same"
else
    echo "bitcheck: differences above"
fi
exit $fail
