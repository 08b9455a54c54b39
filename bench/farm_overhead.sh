#!/usr/bin/env bash
# What the farm path costs against running the same frames locally, on a one-node Slurm of this
# machine (scripts/slurm-local.sh, a cluster of its own that this script starts and stops).
#
#   bash bench/farm_overhead.sh [PRISM] [RUNS]      (as root; PRISM default build/cli/prism, RUNS 5)
#
# The scene is graphs/scenes/lecture_orbit.json at 320x240 (4 spp). Each figure is the median of
# RUNS runs, each in a fresh output folder (so --skip-existing skips nothing):
#   local F        prism run render.json --frames 1-F (one process, frames one after another)
#   farm F xJ      prism farm submit --frames 1-F --chunk 1 --max-running J, timed from the submit
#                  to the last task's status file (polled every 0.05 s: sbatch --wait polls far
#                  more coarsely and would add its own delay)
#   tiles N        one frame in N bands on the farm, then the dependent merge job
#   slurm 8 x1     sbatch --array=0-7%1 of tasks that only write their status file: Slurm's own
#                  cost per task, without prism
#   empty 8 x1     the farm path on a graph that writes a 4x4 constant: Slurm plus prism's process,
#                  graph load and write, without the render
# Prints one line per figure, then the derived per-task overhead and frames per minute.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
prism="$(realpath "${1:-$here/build/cli/prism}")"
runs="${2:-5}"
[[ $(id -u) == 0 ]] || { echo "farm_overhead.sh: run as root (slurmd starts jobs as their user)" >&2; exit 2; }
work="$(mktemp -d /tmp/prism-farm-bench.XXXXXX)"
cleanup() { bash "$here/scripts/slurm-local.sh" stop "$work/slurm" >/dev/null 2>&1 || true; rm -rf "$work"; }
trap cleanup EXIT
bash "$here/scripts/slurm-local.sh" start "$work/slurm" --owner $$ >/dev/null
export SLURM_CONF="$work/slurm/slurm.conf" PRISM_FARM_DIR="$work/registry"

python3 - "$here/graphs/scenes/lecture_orbit.json" "$work/scene.json" "$work/graph.json" <<'EOF'
import json, sys
scene = json.load(open(sys.argv[1]))
scene["camera"]["resolution"] = [320, 240]
json.dump(scene, open(sys.argv[2], "w"))
json.dump({"prism_graph": 1, "nodes": {
    "c": {"op": "constant", "width": 4, "height": 4, "value": 0.5},
    "write": {"op": "write", "input": "c", "file": "c.####.exr"}}}, open(sys.argv[3].replace("graph", "empty"), "w"))
json.dump({"prism_graph": 1, "nodes": {
    "render": {"op": "render", "scene": sys.argv[2]},
    "write": {"op": "write", "input": "render", "file": "beauty.####.exr"}}}, open(sys.argv[3], "w"))
EOF

now() { date +%s.%N; }
source "$here/bench/timing.sh"  # median

# Seconds to render frames 1-F locally.
local_run() {
  local out t0
  out="$(mktemp -d "$work/local.XXXXXX")"
  t0=$(now)
  "$prism" run "$work/graph.json" --frames "1-$1" --out-dir "$out" -q >/dev/null
  echo "$(now) - $t0" | bc
}

# Waits until DIR/farm/*/status holds COUNT files; fails after 600 s.
wait_status() {
  local dir="$1" count="$2" deadline=$((SECONDS + 600))
  while (($(find "$dir/farm" -path '*/status/*.rc' 2>/dev/null | wc -l) < count)); do
    ((SECONDS < deadline)) || { echo "farm_overhead.sh: tasks did not end in $dir" >&2; exit 1; }
    sleep 0.05
  done
  if grep -qv '^0$' "$dir"/farm/*/status/*.rc; then echo "farm_overhead.sh: a task failed in $dir" >&2; exit 1; fi
}

# Seconds from submit to the last of F one-frame tasks, J at once.
farm_run() {
  local out t0
  out="$(mktemp -d "$work/farm.XXXXXX")"
  t0=$(now)
  "$prism" farm submit "$work/graph.json" --frames "1-$1" --chunk 1 --max-running "$2" --out-dir "$out" >/dev/null
  wait_status "$out" "$1"
  echo "$(now) - $t0" | bc
}

# Seconds for F status-only tasks, one at a time, through sbatch alone.
slurm_run() {
  local out t0
  out="$(mktemp -d "$work/slurm.XXXXXX")"
  mkdir -p "$out/farm/x/status" "$out/farm/x/logs"
  t0=$(now)
  sbatch --parsable --array="0-$(($1 - 1))%1" --output="$out/farm/x/logs/%A_%a.log" \
    --wrap "echo 0 > $out/farm/x/status/.\$SLURM_ARRAY_TASK_ID && mv $out/farm/x/status/.\$SLURM_ARRAY_TASK_ID $out/farm/x/status/\$SLURM_ARRAY_TASK_ID.rc" >/dev/null
  wait_status "$out" "$1"
  echo "$(now) - $t0" | bc
}

# As farm_run, on the graph that renders nothing.
empty_run() {
  local out t0
  out="$(mktemp -d "$work/empty.XXXXXX")"
  t0=$(now)
  "$prism" farm submit "$work/empty.json" --frames "1-$1" --chunk 1 --max-running 1 --out-dir "$out" >/dev/null
  wait_status "$out" "$1"
  echo "$(now) - $t0" | bc
}

# Seconds to run the empty graph locally over F frames.
local_empty() {
  local out t0
  out="$(mktemp -d "$work/local.XXXXXX")"
  t0=$(now)
  "$prism" run "$work/empty.json" --frames "1-$1" --out-dir "$out" -q >/dev/null
  echo "$(now) - $t0" | bc
}

# Seconds from submit to the merged frame: N tile tasks (two at once) and one merge task.
tiles_run() {
  local out t0
  out="$(mktemp -d "$work/tiles.XXXXXX")"
  t0=$(now)
  "$prism" farm submit "$work/scene.json" -o "$out/beauty.####.exr" --frames 1 --tiles "$1" --max-running 2 \
    --out-dir "$out" >/dev/null
  wait_status "$out" "$(($1 + 1))"
  echo "$(now) - $t0" | bc
}

measure() {  # NAME COMMAND...: the median of RUNS runs
  local name="$1" t
  shift
  t=$(for _ in $(seq "$runs"); do "$@"; done | median)
  printf '%-16s %8.2f s  (median of %d)\n' "$name" "$t" "$runs" >&2
  echo "$t"
}

echo "prism farm bench: $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg), $runs runs each" >&2
l8=$(measure "local 8" local_run 8)
f8x1=$(measure "farm 8 x1" farm_run 8 1)
f8x2=$(measure "farm 8 x2" farm_run 8 2)
l16=$(measure "local 16" local_run 16)
f4x2=$(measure "farm 4 x2" farm_run 4 2)
f16x2=$(measure "farm 16 x2" farm_run 16 2)
t1=$(measure "tiles 1" tiles_run 1)
t4=$(measure "tiles 4" tiles_run 4)
s8=$(measure "slurm 8 x1" slurm_run 8)
e8=$(measure "empty 8 x1" empty_run 8)
le8=$(measure "local empty 8" local_empty 8)
one=$(measure "local 1" local_run 1)
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
awk -v l8="$l8" -v f1="$f8x1" -v f2="$f8x2" -v l16="$l16" -v f4="$f4x2" -v f16="$f16x2" -v s8="$s8" -v e8="$e8" \
    -v le8="$le8" -v t1="$t1" -v t4="$t4" -v one="$one" 'BEGIN {
  printf "overhead per task, one at a time: %.2f s ((farm 8 x1 - local 8) / 8)\n", (f1 - l8) / 8
  printf "frames per minute: local %.1f, farm x1 %.1f, farm x2 %.1f\n", 8 * 60 / l8, 8 * 60 / f1, 8 * 60 / f2
  printf "farm x2 cost per frame from 4 to 16 frames: %.2f s a frame, %.2f s fixed\n", (f16 - f4) / 12, f4 - 4 * (f16 - f4) / 12
  printf "local cost per frame from 8 to 16 frames: %.2f s a frame\n", (l16 - l8) / 8
  printf "per task, one at a time: Slurm alone %.2f s, + prism process/graph/write %.2f s, + render %.2f s\n", s8 / 8, (e8 - s8) / 8, (f1 - e8) / 8
  printf "local empty graph over 8 frames: %.2f s; one local frame (process start included): %.2f s\n", le8, one
  printf "one frame in 4 tiles against 1 tile on the farm: %.2f s against %.2f s\n", t4, t1
}'
