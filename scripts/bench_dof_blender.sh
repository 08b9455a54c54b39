#!/usr/bin/env bash
# zdefocus (gather, layered) beside Blender's compositor Defocus node, on the same passes and the
# same lens, all scored against prism's ray-traced thin lens (bench/bench_dof.cpp).
#
#   bash scripts/bench_dof_blender.sh [BUILD_DIR [OUT_DIR]] [bench_dof options, e.g. --width 320 --ref-spp 1024]
#   bash scripts/bench_dof_blender.sh build out/dof_blender_cycles --cycles --runs 21 --threads 1
#
# With --cycles the passes are the Cycles set's (tests/data/cycles-set/passes.exr, Combined and
# Depth, the lens of graphs/cycles_dof.json) and everything is scored against Cycles' own thin
# lens (dof.exr), as in docs/dof.md's Cycles table.
#
# BUILD_DIR (default build) must hold bench/bench_dof: this script builds nothing. OUT_DIR (default
# out/dof_blender) gets the passes, Blender's results and timings, the CoC check and dof_blender.csv.
# The table's "blender defocus" row is the node on Z with the same camera; "blender defocus coc-map"
# is a diagnostic, the node given the thin lens's radius per pixel instead.
# Without a `blender` on PATH it says so and exits 0. Running it again redoes every step.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="build"
out="out/dof_blender"
if [[ $# -gt 0 && "$1" != --* ]]; then build="$1"; shift; fi
if [[ $# -gt 0 && "$1" != --* ]]; then out="$1"; shift; fi
cd "$root"
bench="$build/bench/bench_dof"

if ! command -v blender > /dev/null 2>&1; then
  echo "bench_dof_blender: skipped: Blender is not installed (apt-get install blender), nothing to compare with"
  exit 0
fi
if [[ ! -x "$bench" ]]; then
  echo "bench_dof_blender: $bench not found: build first (cmake --build $build --target bench_dof)" >&2
  exit 1
fi

mkdir -p "$out"
rm -f "$out"/{sharp,reference,band,blender,blender_radius,blender_passthrough}.exr "$out"/camera.json \
  "$out"/{blender_time.txt,blender_radius_time.txt,blender_timing.json,coc_check.txt,blender.log,dof_blender.csv}

echo "== 1. the passes, the reference and the lens ($bench --dump)"
"$bench" "$@" --dump "$out" --dump-only

echo "== 2. Blender's Defocus node ($(blender -b --version 2> /dev/null | head -n 1))"
if ! blender -b --factory-startup -noaudio --python-exit-code 1 -P scripts/dof_blender.py -- "$out" > "$out/blender.log" 2>&1 ||
  [[ ! -s "$out/blender.exr" || ! -s "$out/blender_time.txt" || ! -s "$out/blender_radius.exr" ]]; then
  tail -n 30 "$out/blender.log" >&2
  echo "bench_dof_blender: Blender failed (log: $out/blender.log)" >&2
  exit 1
fi
cat "$out/coc_check.txt"
grep '^dof_blender:' "$out/blender.log"

echo "== 3. every method against the thin lens ($bench --score)"
# The second Blender row is a diagnostic: the node given the thin lens's radius map (dof_blender.py, 2b).
"$bench" "$@" --csv "$out/dof_blender.csv" \
  --score "$out/blender.exr" --score-time "$(cat "$out/blender_time.txt")" \
  --score "$out/blender_radius.exr" --score-time "$(cat "$out/blender_radius_time.txt")" --score-label "defocus coc-map"
