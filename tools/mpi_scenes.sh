#!/usr/bin/env bash
# The issue's per-stage figures of `mpirun -np N pofvol render` against one process, in one
# command: CThead (`--spacing 1 1 2`, the peers' TF, POFs 36x36, `--cull pof`) and the
# 512x512x1728 phantom (`synth`, tf/phantom.json, view (75°, 250°), no POFs: `--cull none`)
# at 512², N = 1, 2, 4 (oversubscribed past the cores), cold and warm (tools/mpi_ranks.py);
# then rank 0's compositing against the image size (CThead at 256², 512², 1024², N = 2, 4).
#
#   tools/mpi_scenes.sh BIN [WORKDIR]      (BIN built with --features mpi)
#
# The stores are made in WORKDIR (default /tmp/pofvol-mpi-scenes) the first time. Every
# run's stats go to WORKDIR/*.json; the tables go to stdout.
set -euo pipefail
bin=$(realpath "$1")
dir=${2:-/tmp/pofvol-mpi-scenes}
here=$(cd "$(dirname "$0")/.." && pwd)
data=${POFVOL_DATA:-$here/../shared/data}
[ -d "$data" ] || data=/work/shared/data
tf_ct="$data/../peers/tf/cthead.json"
tf_ph="$here/tf/phantom.json"
mkdir -p "$dir"
ct="$dir/ct.store"
ph="$dir/phantom.store"
[ -e "$ct" ] || "$bin" convert "$data/cthead_256x256x113_uint16.raw" -o "$ct" --spacing 1 1 2 >/dev/null
compgen -G "$ct.pof*" >/dev/null || "$bin" pof "$ct" --tf "$tf_ct" --views 36x36 >/dev/null
[ -e "$ph" ] || "$bin" synth -o "$ph" --dims 512 512 1728 >/dev/null
ranks() { python3 "$here/tools/mpi_ranks.py" --bin "$bin" "$@"; }
echo "## per stage, 512², N = 1, 2, 4 ($(nproc) cores; load $(cut -d' ' -f1 /proc/loadavg))"
ranks "$ct" --tf "$tf_ct" --extra "--cull pof" --frames 3 --rounds 1 --json "$dir/ct512.json"
ranks "$ph" --tf "$tf_ph" --extra "--cull none --theta 75 --phi 250" --frames 3 --rounds 1 \
    --json "$dir/ph512.json"
echo "## compositing against the image size (CThead, --cull pof)"
for size in 256x256 1024x1024; do
    ranks "$ct" --tf "$tf_ct" --ranks 2,4 --size "$size" --extra "--cull pof" --frames 3 \
        --rounds 1 --json "$dir/ct$size.json"
done
