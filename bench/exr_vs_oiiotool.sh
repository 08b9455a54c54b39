#!/usr/bin/env bash
# Issue 12's EXR case, side by side in one run: six float RGB zip layers at 1920x1080 (six.exr)
# read, added and written as float zip, by `prism run` and by the plain oiiotool command, on the
# same input, alternating so that load from other work hits both alike. Reports medians of wall
# time, CPU time (user + system) and peak RSS (/usr/bin/time), the ratios, the load average
# before and after, and whether the two outputs agree (docs/performance.md, "EXR speed").
# Usage: bench/exr_vs_oiiotool.sh [runs=7] [work folder=bench_exr_work]
# $PRISM is the prism binary (default build/cli/prism); $PRISM_BASELINE, if set, is another prism
# binary (an older build) run in the same rotation, so that a change is measured against its
# predecessor under the same load. six.exr is rendered from the lecture scene (1 spp, the six
# passes) into the work folder unless it is there already.
set -euo pipefail

runs=${1:-7}
work=${2:-bench_exr_work}
here=$(cd "$(dirname "$0")/.." && pwd)
prism=${PRISM:-$here/build/cli/prism}
mkdir -p "$work"
work=$(cd "$work" && pwd)
layers=(ambient diffuse specular reflection indirect emission)

if [ ! -f "$work/six.exr" ]; then
  "$prism" render "$here/graphs/scenes/lecture.json" -o "$work/six.exr" --size 1920x1080 --spp 1 -q \
    --passes "$(IFS=,; echo "${layers[*]}")"
fi

inputs=$(printf '"in.%s",' "${layers[@]}")
cat > "$work/sum.json" <<EOF
{"prism_graph": 1, "nodes": {
  "in": {"op": "read", "file": "six.exr"},
  "sum": {"op": "add", "inputs": [${inputs%,}]},
  "out": {"op": "write", "input": "sum", "file": "sum_prism.exr", "compression": "zip"}}}
EOF
prism_cmd=("$prism" run "$work/sum.json" -q --out-dir "$work")
baseline=${PRISM_BASELINE:-}
base_cmd=("$baseline" run "$work/sum.json" -q --out-dir "$work/baseline")
[ -n "$baseline" ] && mkdir -p "$work/baseline"
oiio_cmd=(oiiotool -i "$work/six.exr" --ch "R=${layers[0]}.R,G=${layers[0]}.G,B=${layers[0]}.B")
for l in "${layers[@]:1}"; do oiio_cmd+=(-i "$work/six.exr" --ch "R=$l.R,G=$l.G,B=$l.B" --add); done
oiio_cmd+=(--compression zip -d float -o "$work/sum_oiio.exr")

source "$here/bench/timing.sh"  # measure, alternate, col, ratio

echo "prism:    ${prism_cmd[*]}"
echo "oiiotool: ${oiio_cmd[*]}"
echo "machine:  $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $(nproc) cores; load before: $(cut -d' ' -f1-3 /proc/loadavg)"
alternate "$runs" "$work/runs.txt"
r=$work/runs.txt
pw=$(col "$r" 1); pc=$(col "$r" 2); pm=$(col "$r" 3); ow=$(col "$r" 4); oc=$(col "$r" 5); om=$(col "$r" 6)
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"
printf 'medians of %d runs: prism %.3f s wall, %.3f s CPU, %.0f MiB peak   oiiotool %.3f s wall, %.3f s CPU, %.0f MiB peak\n' \
  "$runs" "$pw" "$pc" "$(echo "$pm / 1024" | bc -l)" "$ow" "$oc" "$(echo "$om / 1024" | bc -l)"
printf 'oiiotool / prism: wall %.2fx (median of per-run ratios %.2fx), CPU %.2fx (%.2fx), peak RSS %.2fx\n' \
  "$(echo "$ow / $pw" | bc -l)" "$(ratio "$r" 4 1)" "$(echo "$oc / $pc" | bc -l)" "$(ratio "$r" 5 2)" "$(echo "$om / $pm" | bc -l)"
if [ -n "$baseline" ]; then
  printf 'baseline %s: %.3f s wall, %.3f s CPU, %.0f MiB peak; oiiotool / baseline: wall %.2fx (per-run %.2fx), CPU %.2fx\n' \
    "$baseline" "$(col "$r" 7)" "$(col "$r" 8)" "$(echo "$(col "$r" 9) / 1024" | bc -l)" "$(echo "$ow / $(col "$r" 7)" | bc -l)" \
    "$(ratio "$r" 4 7)" "$(echo "$oc / $(col "$r" 8)" | bc -l)"
fi
echo "outputs: prism $(stat -c %s "$work/sum_prism.exr") bytes, oiiotool $(stat -c %s "$work/sum_oiio.exr") bytes;" \
  "$(oiiotool --diff --fail 0 --warn 0 "$work/sum_prism.exr" "$work/sum_oiio.exr" 2>&1 | grep -E 'PASS|FAIL|Mean|Max' | tr '\n' ' ')"
