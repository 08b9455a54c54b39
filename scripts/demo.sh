#!/usr/bin/env bash
# Installs dependencies, builds prism and runs the main demo: renders the lecture scene's passes
# with a preview, then runs every example graph (composite, ...). Outputs land in out/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
prism=build/cli/prism
mkdir -p out
"$prism" render graphs/scenes/lecture.json -o out/lecture.exr --spp 16 --preview out/lecture.png
"$prism" info out/lecture.exr
# Indirect diffuse (colour bleeding), a mirror ball and a soft shadow.
"$prism" render graphs/scenes/cornell.json -o out/cornell.exr --preview out/cornell.png
for graph in graphs/*.json; do
  [ -e "$graph" ] || continue
  echo "== prism run $graph" >&2
  "$prism" run "$graph" --out-dir out
done
echo "demo: outputs in $(pwd)/out" >&2
ls -1 out >&2
