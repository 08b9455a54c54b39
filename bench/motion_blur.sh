#!/bin/sh
# vectorblur against Cycles' motion blur and Blender's Vector Blur node on make_motion.py's shots
# (docs/motion-blur.md's tables):
#
#   bench/motion_blur.sh [BUILD_DIR] [OUT_DIR]
#
# BUILD_DIR (default build) holds bench/bench_motion_blur; OUT_DIR (default ~/.cache/prism/motion,
# outside the repository) gets the shots: still/ and pan/ (--camera-move), 320x240, the passes at
# 32 spp, Cycles' blur at 32 and at 128 (the truth). A shot already rendered is kept. Without
# Blender nothing is rendered, and shots already there are still scored.
set -eu
here=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$here/build}
out=${2:-$HOME/.cache/prism/motion}
make_motion=${MAKE_MOTION:-$here/../shared/data/blender/motion/make_motion.py}
[ -f "$make_motion" ] || make_motion=/work/shared/data/blender/motion/make_motion.py
mkdir -p "$out"
shots=""
for shot in still pan; do
  dir=$out/$shot
  if [ ! -f "$dir/motion_blur_clean.exr" ]; then
    if ! command -v blender >/dev/null 2>&1; then
      echo "motion_blur.sh: Blender is not installed: $dir not rendered (apt-get install blender)" >&2
      continue
    fi
    extra=""
    [ "$shot" = pan ] && extra=--camera-move
    blender -b --factory-startup --python "$make_motion" -- "$dir" --size 320x240 --spp 32 --truth-spp 128 \
      $extra > "$out/$shot.log" 2>&1
  fi
  if command -v blender >/dev/null 2>&1 && [ ! -f "$dir/blender_vectorblur_times.json" ]; then
    blender -b --factory-startup --python "$here/bench/motion_blur.py" -- "$dir" > "$out/$shot.vectorblur.log" 2>&1
  elif ! command -v blender >/dev/null 2>&1; then
    echo "motion_blur.sh: Blender is not installed: its Vector Blur node is not run on $dir" >&2
  fi
  shots="$shots $dir"
done
if [ -z "$shots" ]; then
  echo "motion_blur.sh: no shot to score" >&2
  exit 0
fi
"$build/bench/bench_motion_blur" $shots --repeat 5
