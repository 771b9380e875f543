#!/usr/bin/env bash
# pofvol against VTK's CPU ray caster on the same scene, in one run: time per frame (median
# of N warm frames, 2 threads each) and PSNR of each image against pofvol's f64 reference.
# Needs the peer harness: bash ../shared/peers/setup.sh (venv in ~/.cache/pofvol-peers).
#
#   tools/vs_vtk.sh [RAW] [SPACING] [TF] [SIZE] [STEP] [VIEWS...]
#   tools/vs_vtk.sh ../shared/data/cthead_256x256x113_uint16.raw "1 1 2" ../shared/peers/tf/cthead.json 512 0.5 "90 -90" "60 30" "120 200"
#   RANDOM_VIEWS=8 SEED=1 tools/vs_vtk.sh     # 8 views drawn uniformly on the sphere
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
raw=${1:-$top/../shared/data/cthead_256x256x113_uint16.raw}
spacing=${2:-"1 1 2"}
tf=${3:-$top/../shared/peers/tf/cthead.json}
size=${4:-512}
step=${5:-0.5}
shift $(( $# < 5 ? $# : 5 ))
views=("$@")
if [ -n "${RANDOM_VIEWS:-}" ]; then
  mapfile -t views < <(python3 -c "
import math, random
r = random.Random(${SEED:-1})
for _ in range(${RANDOM_VIEWS}):
    print(f'{math.degrees(math.acos(1 - 2 * r.random())):.1f} {360 * r.random():.1f}')")
fi
[ ${#views[@]} -gt 0 ] || views=("90 -90" "60 30" "120 200")
py=${PEERS_VENV:-$HOME/.cache/pofvol-peers}/bin/python
pofvol=$top/target/release/pofvol
frames=${FRAMES:-10}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
(cd "$top" && cargo build --release -q)
# shellcheck disable=SC2086
"$pofvol" convert "$raw" -o "$work/v.store" --spacing $spacing >/dev/null
printf '%-12s %10s %10s %8s %10s %10s %8s\n' view pofvol_ms vtk_ms ratio pofvol_dB vtk_dB ref_s
for v in "${views[@]}"; do
  set -- $v
  t0=$(date +%s.%N)
  "$pofvol" render "$work/v.store" --tf "$tf" --theta "$1" --phi "$2" --size "${size}x${size}" \
      --reference -o "$work/ref.png" --float "$work/ref.pfm"
  t1=$(date +%s.%N)
  "$pofvol" render "$work/v.store" --tf "$tf" --theta "$1" --phi "$2" --size "${size}x${size}" \
      --step "$step" --cull none --frames "$frames" -o "$work/p.png" --float "$work/p.pfm" --stats "$work/p.json"
  # shellcheck disable=SC2086
  "$py" "$top/../shared/peers/vtk_render.py" --raw "$raw" --spacing $spacing --tf "$tf" \
      --theta "$1" --phi "$2" --size "${size}x${size}" --step "$step" --frames "$frames" \
      -o "$work/vtk.png" --float "$work/vtk.pfm" > "$work/vtk.out" 2>/dev/null
  pm=$(python3 -c "import json;print(json.load(open('$work/p.json'))['ms_median'])")
  vm=$(python3 -c "import json;print(json.loads(open('$work/vtk.out').read().strip().splitlines()[-1])['median_ms'])")
  pd=$("$pofvol" compare "$work/p.pfm" "$work/ref.pfm" --json | python3 -c "import json,sys;print(json.load(sys.stdin)['psnr'])")
  vd=$("$pofvol" compare "$work/vtk.pfm" "$work/ref.pfm" --json | python3 -c "import json,sys;print(json.load(sys.stdin)['psnr'])")
  printf '%-12s %10.1f %10.1f %8.2f %10.2f %10.2f %8.1f\n' "$1,$2" "$pm" "$vm" \
      "$(python3 -c "print($vm/$pm)")" "$pd" "$vd" "$(python3 -c "print($t1-$t0)")"
  echo "$vm $pm" >> "$work/ratios"
done
python3 -c "
import statistics
r = [float(v) / float(p) for v, p in (l.split() for l in open('$work/ratios'))]
print(f'median ratio {statistics.median(r):.2f} (min {min(r):.2f}, max {max(r):.2f}) over {len(r)} views')"
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"
