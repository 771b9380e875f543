#!/usr/bin/env bash
# Bricks read against the oracle, cold first frames and warm frames, in one run from a clean clone:
#   1. bricks read per frame against the oracle (pof, feedback, exact; median of 8 views) on
#      CThead, LIDC chest, tooth, headsq, engine and the 512x512x1728 phantom;
#   2. the cold first phantom frame under a 512 MiB memory cgroup (--cache-mb 256) against
#      the pre-stream binary, alternated, with ms_total beside ms_io + ms_raycast;
#   3. warm frames, alternated A/B, on CThead and the phantom (before, this build's
#      feedback default, and its --cull pof).
# The tests (determinism, conservativeness) are `cargo test --release --test feedback
# --test pof`.
#
#   tools/bricks_read_vs_oracle.sh BEFORE_BINARY [WORKDIR]
#
# BEFORE_BINARY is the pre-stream pofvol (main at 9d24b23, built in another checkout).
# Needs root for the cold runs (drop_caches, cgroup). ../shared/data holds the scans.
# Set PHANTOM_POF=0 to skip the phantom's POFs (44,952 non-empty bricks of 110,592: 6.7 min at
# load 6-9 on two cores); its pof row is then n/a and its feedback row uses the real image alone.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
before=${1:?usage: tools/bricks_read_vs_oracle.sh BEFORE_BINARY [WORKDIR]}
work=${2:-/tmp/issue16}
data=${DATA:-$here/../shared/data}
peers_tf=${PEERS_TF:-$here/../shared/peers/tf}
mkdir -p "$work"
(cd "$here" && cargo build --release --quiet)
bin=$here/target/release/pofvol

store() { # NAME INPUT TF [convert flags...]
    local name=$1 input=$2 tf=$3
    shift 3
    if [ ! -e "$work/$name.store" ]; then
        "$bin" convert "$input" -o "$work/$name.store" "$@" >/dev/null
    fi
    if [ ! -e "$work/$name.store.pof" ]; then
        "$bin" pof "$work/$name.store" --tf "$tf" >/dev/null
    fi
    pairs+=("$work/$name.store:$tf")
}

# The phantom first: its POFs (110,592 bricks) take longest, so they are computed in the
# background while the small scans are converted, precomputed and measured.
phantom=$work/phantom.store
ptf=$here/tf/phantom.json
# Written by the pre-stream binary: it reads only version-1 stores, which this build reads too.
if [ ! -e "$phantom" ]; then
    "$before" synth -o "$phantom" --dims 512 512 1728 --brick 16 >/dev/null
fi
phantom_pof=
if [ "${PHANTOM_POF:-1}" != 0 ] && [ ! -e "$phantom.pof" ]; then
    "$bin" pof "$phantom" --tf "$ptf" >"$work/phantom_pof.log" 2>&1 &
    phantom_pof=$!
fi

pairs=()
store cthead "$data/cthead_256x256x113_uint16.raw" "$peers_tf/cthead.json" --spacing 1 1 2
store chest "$data/lidc_chest_256x256x133_uint8.raw.gz" "$here/tf/chest.json" \
    --spacing 1.41 1.41 2.5
store tooth "$data/tooth_103x94x161_uint16.raw" "$here/tf/tooth.json"
store headsq "$data/headsq_64x64x93_uint16.raw" "$here/tf/headsq.json" --spacing 3.2 3.2 1.5
store engine "$data/engine_256x256x128_uint8.raw.gz" "$here/tf/engine.json"

ct1=$work/cthead_v1.store
if [ ! -e "$ct1.pof" ]; then
    "$before" convert "$data/cthead_256x256x113_uint16.raw" -o "$ct1" --spacing 1 1 2 >/dev/null
    "$before" pof "$ct1" --tf "$peers_tf/cthead.json" >/dev/null
fi

echo "## Bricks read against the oracle (median of 8 views, 512x512, T = 0.95)"
# Per-view counts (and the culled bricks by cause) go to cull_views.md, to see which views
# miss a goal.
python3 "$here/tools/cull_vs_oracle.py" --pofvol "$bin" --views 8 \
    --detail "$work/cull_views.md" "${pairs[@]}"
if [ -n "$phantom_pof" ]; then
    wait "$phantom_pof" || { cat "$work/phantom_pof.log" >&2; exit 1; }
fi
python3 "$here/tools/cull_vs_oracle.py" --pofvol "$bin" --views 8 --no-header \
    --detail "$work/cull_views_phantom.md" "$phantom:$ptf"

echo
echo "## Cold first phantom frame, 512 MiB cgroup, --cache-mb 256, (90, -90)"
python3 "$here/tools/cold_frame_ab.py" --store "$phantom" --tf "$ptf" --rounds 3 \
    before="$before" after="$bin" none="$bin,--cull,none" --extra "--cache-mb 256"

echo
echo "## Warm frames, CThead (60, 30), 30 frames"
python3 "$here/tools/warm_ab.py" --store "$ct1" --tf "$peers_tf/cthead.json" \
    --rounds 6 --frames 30 before="$before" after="$bin" pof="$bin,--cull,pof" \
    --extra "--theta 60 --phi 30"
echo
echo "## Warm frames, phantom (90, -90), 8 frames"
python3 "$here/tools/warm_ab.py" --store "$phantom" --tf "$ptf" --rounds 4 --frames 8 \
    before="$before" after="$bin" none="$bin,--cull,none"
