#!/bin/sh
# What limits a classified coarse level (tools/coarse_limit.rs: in-memory statistics of
# level 1 and 2 drawn by a small f64 caster, dB against the supersampled level 0).
#   tools/coarse_limit.sh [--scene cthead|headsq] [--size 64] [--levels 1,2] [--views 4]
#       [--supersample 4] [--k 1,1] [--gamma 16] [--opacity 2,4,8,16]
#       [--twopoint 4,8] [--blur] [--stride1] [--rays2]
# (path lengths in level voxels; --stride1/--rays2 also draw each at stride 1 / 2x2 rays;
# --blur adds the plain means kept at level-0 resolution)
set -e
here=$(cd "$(dirname "$0")" && pwd)
data=$here/../../shared/data
bin=${TMPDIR:-/tmp}/pofvol_coarse_limit
rustc -O -C target-cpu=native --edition 2021 -o "$bin" "$here/coarse_limit.rs"
scene=cthead
for a in "$@"; do [ "$prev" = "--scene" ] && scene=$a; prev=$a; done
case $scene in
  cthead) file=$data/cthead_256x256x113_uint16.raw ;;
  headsq) file=$data/headsq_64x64x93_uint16.raw ;;
esac
exec "$bin" --data "$file" "$@"
