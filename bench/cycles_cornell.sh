#!/usr/bin/env bash
# Cycles 3.4 on the Lambert Cornell box (../shared/data/blender/cornell, cornell_cycles.py, the
# translation of graphs/scenes/cornell.json), measured on this machine for bench/indirect.gp:
# beauty RMSE against Cycles' own 4096-spp reference, against its render time.
#   bench/cycles_cornell.sh [OUT_CSV] [SCRIPT_DIR]
# Time: RENDER_CALL_S, the render call alone as the script prints it (scene building excluded),
# 2 threads. Skips with a message where Blender is not installed.
set -euo pipefail
cd "$(dirname "$0")/.."
csv="${1:-docs/images/cycles_cornell.csv}"
dir="${2:-../shared/data/blender/cornell}"
if ! command -v blender >/dev/null; then
  echo "cycles_cornell: blender is not installed (apt-get install blender); no Cycles curve" >&2
  exit 0
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
render() {  # SPP SEED OUT
  blender -b --factory-startup -t 2 --python "$dir/cornell_cycles.py" -- "$3" "$1" 2 "$2" 128 0.1 nopasses 2>&1 |
    awk '/RENDER_CALL_S/ {print $2}'
}
ref_seconds=$(render 4096 1 "$work/ref.exr")
echo "# Cycles $(blender --version | head -1 | cut -d' ' -f2), Lambert Cornell box 128x128, diffuse bounces 2, 2 threads;" >"$csv"
echo "# RMSE of the beauty (R G B) against its own 4096-spp render (${ref_seconds} s); $(nproc) cores, load $(cut -d' ' -f1 /proc/loadavg)" >>"$csv"
echo "spp,seconds,rmse" >>"$csv"
for spp in 8 16 32 64 128 256 512 1024; do
  seconds=$(render "$spp" 7 "$work/s$spp.exr")
  rmse=$(build/cli/prism diff "$work/ref.exr" "$work/s$spp.exr" --layer ViewLayer.Combined --channels R,G,B | awk 'NR == 2 {print $3}')
  echo "$spp,$seconds,$rmse" | tee -a "$csv"
done
