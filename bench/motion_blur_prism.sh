#!/bin/sh
# vectorblur from the renderer's own motion pass against its ray-traced motion blur, on
# graphs/scenes/motion.json and motion_pan.json (docs/motion-blur.md, "On prism's own shots"):
#
#   bench/motion_blur_prism.sh [BUILD_DIR] [CSV]
#
# Prints per shot the error of vectorblur at 1 to 64 samples and of the ray-traced blur at 1 to
# 256 spp against a 1024-spp ray-traced truth, over the frame and in the moving-edge band, with
# times; writes them as CSV (default build/motion_blur_prism.csv) and charts them with gnuplot
# into docs/images/motion_blur_prism.png.
set -eu
here=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$here/build}
csv=${2:-$build/motion_blur_prism.csv}
"$build/bench/bench_motion_blur" --prism "$here/graphs/scenes/motion.json" "$here/graphs/scenes/motion_pan.json" \
  --truth-spp 1024 --repeat 5 --csv "$csv"
gnuplot -e "csv='$csv'; out='$here/docs/images/motion_blur_prism.png'" "$here/bench/motion_blur_prism.gp"
echo "chart: $here/docs/images/motion_blur_prism.png"
