#!/usr/bin/env bash
# The post-classified cast's cost, one binary against another, in one command:
#
#   tools/cast_cost_ab.sh BASE NEW [ROUNDS]
#
# 1. Warm frame time (`tools/warm_ab.py`, 2 threads, alternated) and one-thread CPU time
#    (`tools/warm_cpu_ab.py`) on CThead (512², θ 60 φ 30) and the 32 GiB phantom (512²,
#    `--cache-mb 1024`), each at step 0.5 and 1.
# 2. Instructions per warm CThead frame (valgrind's cachegrind, one thread: frames 4 less
#    frames 0, over 4): exact and load-independent, where the times above are not on a
#    busy host (gathers count one instruction each, so it is a guide, not a time).
#
# Stores: /work/data/q/cthead.store and /work/data/phantom2048x2048x4096.store (override
# with CTHEAD_STORE / PHANTOM_STORE).
set -euo pipefail
base=$(realpath "$1")
new=$(realpath "$2")
rounds=${3:-6}
here=$(cd "$(dirname "$0")/.." && pwd)
ct=${CTHEAD_STORE:-/work/data/q/cthead.store}
ph=${PHANTOM_STORE:-/work/data/phantom2048x2048x4096.store}
echo "load at start: $(cut -d' ' -f1-3 /proc/loadavg)"
for step in 1 0.5; do
    echo "## CThead 512², θ 60 φ 30, step $step"
    python3 "$here/tools/warm_ab.py" --store "$ct" --tf "$here/tf/cthead.json" \
        --rounds "$rounds" --frames 10 base="$base" new="$new" \
        --extra "--theta 60 --phi 30 --step $step" | sed -n '/^|/p'
    python3 "$here/tools/warm_cpu_ab.py" --store "$ct" --tf "$here/tf/cthead.json" \
        --rounds "$rounds" --frames 20 base="$base" new="$new" \
        --extra "--theta 60 --phi 30 --step $step"
    if [ -e "$ph" ]; then
        echo "## phantom 2048×2048×4096 512², --cache-mb 1024, step $step"
        python3 "$here/tools/warm_ab.py" --store "$ph" --tf "$here/tf/phantom.json" \
            --rounds "$rounds" --frames 10 base="$base" new="$new" \
            --extra "--cache-mb 1024 --step $step" | sed -n '/^|/p'
    fi
done
if command -v valgrind >/dev/null; then
    echo "## instructions per warm CThead frame (1 thread, θ 60 φ 30)"
    tmp=$(mktemp -d)
    trap 'rm -rf "$tmp"' EXIT
    for b in "$base" "$new"; do
        for step in 1 0.5; do
            count() {
                valgrind --tool=cachegrind --cache-sim=no --cachegrind-out-file=/dev/null \
                    "$b" render "$ct" --tf "$here/tf/cthead.json" -o "$tmp/x.png" \
                    --frames "$1" --threads 1 --theta 60 --phi 30 --step "$step" 2>&1 |
                    sed -n 's/.*I *refs: *//p' | tr -d ,
            }
            n0=$(count 0)
            n4=$(count 4)
            echo "$(basename "$b") step $step: $(((n4 - n0) / 4)) instructions per warm frame"
        done
    done
fi
echo "load at end: $(cut -d' ' -f1-3 /proc/loadavg)"
