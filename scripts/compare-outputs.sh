#!/usr/bin/env bash
# Shows that a refactor changed no output: builds an earlier revision beside this tree, runs the
# demo (scripts/demo-outputs.sh) with both builds, and compares every output file byte for byte.
#   scripts/compare-outputs.sh BASE_REV
# BASE_REV is any git revision (a hash, main, HEAD~3). This tree is compared as it stands, with
# uncommitted changes, built in build/. Exit 0 when every file is identical and both runs made the
# same files; 1 otherwise, listing what differs. The base build is kept under
# $PRISM_COMPARE_DIR (default /tmp/prism-compare) and reused by later runs.
set -euo pipefail
cd "$(dirname "$0")/.."
root="$(pwd)"
[ $# -eq 1 ] || { echo "usage: scripts/compare-outputs.sh BASE_REV" >&2; exit 2; }
base="$(git rev-parse --verify "$1^{commit}")"
work="${PRISM_COMPARE_DIR:-/tmp/prism-compare}"
jobs="${PRISM_JOBS:-$(nproc)}"
mkdir -p "$work"

build_prism() {  # source build [cmake options]
  cmake -S "$1" -B "$2" -DCMAKE_BUILD_TYPE=Release "${@:3}" >/dev/null
  cmake --build "$2" -j"$jobs" --target prism >/dev/null
}

src="$work/src-$base"
if [ ! -d "$src" ]; then
  git worktree add --detach "$src" "$base" >/dev/null
fi
echo "compare-outputs: building $base" >&2
build_prism "$src" "$src/build" -DPRISM_BUILD_TESTS=OFF -DPRISM_BUILD_BENCH=OFF
echo "compare-outputs: building this tree" >&2
build_prism "$root" "$root/build"  # build/ as scripts/build.sh configures it

rm -rf "$work/out-base" "$work/out-this"
echo "compare-outputs: running the demo with both builds" >&2
(cd "$src" && bash "$root/scripts/demo-outputs.sh" "$src/build/cli/prism" "$work/out-base") >"$work/base.log" 2>&1
(cd "$root" && bash scripts/demo-outputs.sh "$root/build/cli/prism" "$work/out-this") >"$work/this.log" 2>&1

status=0
files=0
while IFS= read -r f; do
  files=$((files + 1))
  if [ ! -e "$work/out-this/$f" ]; then
    echo "only in $base: $f"; status=1
  elif ! cmp -s "$work/out-base/$f" "$work/out-this/$f"; then
    echo "differs: $f"; status=1
  fi
done < <(cd "$work/out-base" && find . -type f | sed 's|^\./||' | sort)
while IFS= read -r f; do
  [ -e "$work/out-base/$f" ] || { echo "only in this tree: $f"; status=1; }
done < <(cd "$work/out-this" && find . -type f | sed 's|^\./||' | sort)
if [ $status -eq 0 ]; then
  echo "compare-outputs: all $files output files identical to $base"
fi
exit $status
