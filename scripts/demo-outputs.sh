#!/usr/bin/env bash
# The demo's outputs, made by a given prism binary into a given folder: the lecture scene's passes
# with a preview, the Cornell box, and every graph in graphs/. Run from a source tree's root (its
# scenes and graphs are the ones used). demo.sh calls it; compare-outputs.sh calls it for two
# builds so their outputs can be compared file by file.
#   scripts/demo-outputs.sh PRISM_BINARY OUT_DIR
set -euo pipefail
prism="$1"
out="$2"
mkdir -p "$out"
"$prism" render graphs/scenes/lecture.json -o "$out/lecture.exr" --spp 16 --preview "$out/lecture.png"
"$prism" info "$out/lecture.exr"
# Indirect diffuse (colour bleeding), a mirror ball and a soft shadow.
"$prism" render graphs/scenes/cornell.json -o "$out/cornell.exr" --preview "$out/cornell.png"
# A shot: the key light orbits the lecture scene (a curve), every fourth of its 24 frames.
"$prism" render graphs/scenes/lecture_orbit.json -o "$out/orbit/orbit.####.exr" --frames 1-24x4 --size 320x240 \
  --spp 4 --preview "$out/orbit/orbit.####.png"
for graph in graphs/*.json; do
  [ -e "$graph" ] || continue
  echo "== prism run $graph" >&2
  "$prism" run "$graph" --out-dir "$out"
done
