#!/usr/bin/env bash
# Issue 33: `prism run`, which streams a read -> add -> write graph in bands of rows, against the
# plain oiiotool command doing the same, side by side in one run, alternating so that load from
# other work hits both alike, on three inputs:
#   lecture  the project's bench: the lecture scene at 1920x1080, 1 spp, six passes (six.exr of
#            bench/exr_vs_oiiotool.sh), the sum of the six;
#   noise    six RGB layers of seeded uniform noise at 1920x1080 (oiiotool --pattern noise): the
#            incompressible mantissas of a converged render's passes, the sum of the six;
#   4k       the lecture scene at 3840x2160, 16 spp, 20 float passes, the beauty rebuilt from 7 of
#            them (ambient and each light's diffuse and specular).
# Every file is float zip, as is every output. Reports per input the medians of wall time, CPU
# (user + system) and peak RSS (/usr/bin/time), the ratios, and that the outputs agree: prism's
# with a baseline build's byte for byte ($PRISM_BASELINE, an older prism, run in the same
# rotation), prism's with oiiotool's pixel for pixel (oiiotool --diff). Then peak RSS against the
# frame's size (the noise sum at 1080p, at 1920x4320 (the same width, four times the height), at
# 4K and 8K, in bands of 64 and 256 rows, and whole), and the speed-up from 1 to 2 threads.
# docs/performance.md, "Bands", quotes a run. $SECTIONS picks parts: "compare rss threads" (all).
# Usage: bench/bands_vs_oiiotool.sh [runs=5] [work folder=bench_bands_work] [--no-8k]
set -euo pipefail

runs=${1:-5}
work=${2:-bench_bands_work}
eightk=1
[ "${3:-}" = "--no-8k" ] && eightk=0
here=$(cd "$(dirname "$0")/.." && pwd)
prism=${PRISM:-$here/build/cli/prism}
baseline=${PRISM_BASELINE:-}
mkdir -p "$work"
work=$(cd "$work" && pwd)
scene=$here/graphs/scenes/lecture.json

six=(ambient diffuse specular reflection indirect emission)
twenty=(beauty N P albedo ambient depth diffuse diffuse_key diffuse_spot diffuse_sun diffuse_unshadowed emission
        indirect reflection specular specular_key specular_spot specular_sun specular_unshadowed zdepth)
seven=(ambient diffuse_key diffuse_spot diffuse_sun specular_key specular_spot specular_sun)
join() { local IFS=,; echo "$*"; }

# Six layers of seeded noise, `size` WxH, into `file`.
make_noise() {
  local size=$1 file=$2 args=() seed=1
  for l in "${six[@]}"; do
    args+=(--pattern "noise:type=uniform:min=0:max=1:seed=$seed" "$size" 3 --chnames "$l.R,$l.G,$l.B")
    [ $seed -gt 1 ] && args+=(--chappend)
    seed=$((seed + 1))
  done
  oiiotool "${args[@]}" -d float --compression zip -o "$file"
}

echo "making inputs in $work (once)"
[ -f "$work/lecture.exr" ] ||
  "$prism" render "$scene" -o "$work/lecture.exr" --size 1920x1080 --spp 1 -q --passes "$(join "${six[@]}")"
[ -f "$work/noise.exr" ] || make_noise 1920x1080 "$work/noise.exr"
[ -f "$work/4k.exr" ] ||
  "$prism" render "$scene" -o "$work/4k.exr" --size 3840x2160 --spp 16 -q --passes "$(join "${twenty[@]}")"

# The graph summing `layers` of `file` into `out`, and the oiiotool command doing the same.
graph_for() {
  local file=$1 out=$2; shift 2
  local inputs
  inputs=$(printf '"in.%s",' "$@")
  cat <<EOF
{"prism_graph": 1, "nodes": {
  "in": {"op": "read", "file": "$file"},
  "sum": {"op": "add", "inputs": [${inputs%,}]},
  "out": {"op": "write", "input": "sum", "file": "$out", "compression": "zip"}}}
EOF
}
oiio_for() {
  local file=$1 out=$2; shift 2
  local first=$1; shift
  oiio_cmd=(oiiotool -i "$file" --ch "R=$first.R,G=$first.G,B=$first.B")
  for l in "$@"; do oiio_cmd+=(-i "$file" --ch "R=$l.R,G=$l.G,B=$l.B" --add); done
  oiio_cmd+=(--compression zip -d float -o "$out")
}

source "$here/bench/timing.sh"  # measure, median, alternate, col, ratio

echo "prism:    $prism${baseline:+   baseline: $baseline}"
echo "machine:  $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $(nproc) cores; load before: $(cut -d' ' -f1-3 /proc/loadavg)"

sections=" ${SECTIONS:-compare rss threads} "
summary=()
[[ $sections == *" compare "* ]] && for input in lecture noise 4k; do
  case $input in
    4k) layers=("${seven[@]}") ;;
    *) layers=("${six[@]}") ;;
  esac
  graph_for "$work/$input.exr" "${input}_sum.exr" "${layers[@]}" > "$work/$input.json"
  oiio_for "$work/$input.exr" "$work/${input}_oiio.exr" "${layers[@]}"
  prism_cmd=("$prism" run "$work/$input.json" -q --out-dir "$work/prism")
  base_cmd=("$baseline" run "$work/$input.json" -q --out-dir "$work/baseline")
  echo
  echo "== $input: $("$prism" info "$work/$input.exr" | head -1 | cut -d: -f2-), $(du -m "$work/$input.exr" | cut -f1) MB"
  echo "prism:    ${prism_cmd[*]}"
  echo "oiiotool: ${oiio_cmd[*]}"
  runsFile=$work/$input.runs
  alternate "$runs" "$runsFile"
  pw=$(col "$runsFile" 1); pm=$(col "$runsFile" 3); ow=$(col "$runsFile" 4); om=$(col "$runsFile" 6)
  line=$(printf '%-8s prism %.3f s %4.0f MiB   oiiotool %.3f s %4.0f MiB   wall %.2fx (per-run %.2fx), CPU %.2fx, peak RSS %.3f of oiiotool'"'"'s' \
    "$input" "$pw" "$(echo "$pm / 1024" | bc -l)" "$ow" "$(echo "$om / 1024" | bc -l)" "$(echo "$ow / $pw" | bc -l)" \
    "$(ratio "$runsFile" 4 1)" "$(echo "$(col "$runsFile" 5) / $(col "$runsFile" 2)" | bc -l)" "$(echo "$pm / $om" | bc -l)")
  if [ -n "$baseline" ]; then
    same=differ
    cmp -s "$work/prism/${input}_sum.exr" "$work/baseline/${input}_sum.exr" && same="equal byte for byte"
    line+=$(printf '   baseline %.3f s %4.0f MiB, output %s' "$(col "$runsFile" 7)" "$(echo "$(col "$runsFile" 9) / 1024" | bc -l)" "$same")
  fi
  echo "$line"
  echo "pixels against oiiotool's: $(oiiotool --diff --fail 0 --warn 0 "$work/prism/${input}_sum.exr" "$work/${input}_oiio.exr" 2>&1 |
    grep -E 'PASS|FAIL|Mean|Max' | tr '\n' ' ')"
  summary+=("$line")
done

rss() {
echo
echo "== peak RSS against the frame's size: the noise sum, prism only (median of 3)"
heights=("1920x1080 noise.exr" "1920x4320 noise_tall.exr" "3840x2160 noise4k.exr")
[ $eightk = 1 ] && heights+=("7680x4320 noise8k.exr")
[ -f "$work/noise_tall.exr" ] || make_noise 1920x4320 "$work/noise_tall.exr"
[ -f "$work/noise4k.exr" ] || make_noise 3840x2160 "$work/noise4k.exr"
[ $eightk = 1 ] && { [ -f "$work/noise8k.exr" ] || make_noise 7680x4320 "$work/noise8k.exr"; }
printf '%-10s %14s %14s %14s\n' frame "64-row bands" "256-row bands" "whole frame"
for entry in "${heights[@]}"; do
  read -r size file <<< "$entry"
  graph_for "$work/$file" "rss_sum.exr" "${six[@]}" > "$work/rss.json"
  row=$(printf '%-10s' "$size")
  for rows in 64 256 100000; do
    : > "$work/rss.runs"
    for i in 1 2 3; do measure "$prism" run "$work/rss.json" -q --out-dir "$work/prism" --band-rows $rows >> "$work/rss.runs"; done
    row+=$(printf ' %8.0f MiB %3.1fs' "$(echo "$(col "$work/rss.runs" 3) / 1024" | bc -l)" "$(col "$work/rss.runs" 1)")
  done
  echo "$row"
done
}
[[ $sections == *" rss "* ]] && rss

[[ $sections == *" threads "* ]] && echo && echo "== threads: prism --threads 1 against 2 (median of $runs, alternating)" &&
for input in lecture noise 4k; do
  : > "$work/threads.runs"
  for ((i = 0; i < runs; i++)); do
    read -r w1 c1 m1 < <(measure "$prism" run "$work/$input.json" -q --out-dir "$work/prism" --threads 1)
    read -r w2 c2 m2 < <(measure "$prism" run "$work/$input.json" -q --out-dir "$work/prism" --threads 2)
    echo "$w1 $w2" >> "$work/threads.runs"
  done
  printf '%-8s 1 thread %.3f s, 2 threads %.3f s: speed-up %.2fx\n' "$input" "$(col "$work/threads.runs" 1)" \
    "$(col "$work/threads.runs" 2)" "$(ratio "$work/threads.runs" 1 2)"
done

echo
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "summary (medians of $runs alternating runs):"
printf '  %s\n' "${summary[@]}"
