#!/usr/bin/env bash
# A small mutation check: each row of tests/mutants.tsv is a one-line bug; applied alone to a copy
# of the tree, the suite must fail. A suite that passes with a bug in it has a test that does not
# check what it names.
#
# usage: scripts/mutate.sh [--list] [N | N-M ...]
#   (no N)   every mutant; N or N-M: those rows, numbered as --list numbers them
#   --list   print the numbered mutants and exit
# environment:
#   MUTATE_DIR         the copy and its build (default: build-mutate/ in the checkout)
#   MUTATE_JOBS        parallel jobs for the build and ctest (default 2)
#   MUTATE_TSV         another list (default tests/mutants.tsv)
#   MUTATE_CTEST_ARGS  extra ctest arguments, e.g. "-R Header" to try a mutant against a few tests
#   MUTATE_NO_BASELINE set to 1 to skip the unmutated run (only when it is known to pass)
# Exit: 0 all killed, 1 some survived, 2 a refused row or a failing baseline, 3 only invalid ones
# (a mutant that does not compile is no bug the tests could catch: fix the row).
#
# Row format: file<TAB>text<TAB>replacement, the text exact and occurring exactly once in the file
# (a row matching 0 or 2+ times is refused, since which occurrence is meant would be a guess).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
TSV="${MUTATE_TSV:-$ROOT/tests/mutants.tsv}"
WORK="${MUTATE_DIR:-$ROOT/build-mutate}"
JOBS="${MUTATE_JOBS:-2}"
SRC="$WORK/src"
# Inside the copy, as build/ is inside the checkout: with CCACHE_BASEDIR the compile lines then
# read the same as the checkout's own build's, and the first build of the copy is mostly hits.
BUILD="$SRC/build"
LOGS="$WORK/logs"

FILES=() TEXTS=() REPLS=()
while IFS= read -r line || [[ -n "$line" ]]; do
  [[ -z "$line" || "$line" == \#* ]] && continue
  IFS=$'\t' read -r f t r extra <<<"$line"
  if [[ -z "${f:-}" || -z "${t:-}" || -z "${r+x}" || -n "${extra:-}" ]]; then
    echo "mutate.sh: $TSV: expected file<TAB>text<TAB>replacement, got: $line" >&2
    exit 2
  fi
  FILES+=("$f") TEXTS+=("$t") REPLS+=("$r")
done <"$TSV"
COUNT=${#FILES[@]}

describe() { printf '%s: %s -> %s' "${FILES[$1]}" "${TEXTS[$1]}" "${REPLS[$1]}"; }

# How often the text of row $1 occurs in file $2.
occurrences() {
  python3 - "$2" "${TEXTS[$1]}" <<'EOF'
import sys
print(open(sys.argv[1], encoding="utf-8").read().count(sys.argv[2]))
EOF
}

apply_mutant() {
  python3 - "$SRC/${FILES[$1]}" "${TEXTS[$1]}" "${REPLS[$1]}" <<'EOF'
import sys
path, text, repl = sys.argv[1:]
s = open(path, encoding="utf-8").read()
assert s.count(text) == 1
open(path, "w", encoding="utf-8").write(s.replace(text, repl, 1))
EOF
}

if [[ "${1:-}" == "--list" ]]; then
  for ((i = 0; i < COUNT; ++i)); do printf '%3d  %s\n' $((i + 1)) "$(describe $i)"; done
  exit 0
fi

SELECTED=()
if [[ $# -eq 0 ]]; then
  for ((i = 0; i < COUNT; ++i)); do SELECTED+=("$i"); done
fi
for arg in "$@"; do
  if [[ "$arg" =~ ^([0-9]+)(-([0-9]+))?$ ]]; then
    lo=${BASH_REMATCH[1]} hi=${BASH_REMATCH[3]:-${BASH_REMATCH[1]}}
    if ((lo < 1 || hi > COUNT || lo > hi)); then
      echo "mutate.sh: $arg: mutants are numbered 1 to $COUNT (see --list)" >&2
      exit 2
    fi
    for ((i = lo; i <= hi; ++i)); do SELECTED+=($((i - 1))); done
  else
    echo "usage: scripts/mutate.sh [--list] [N | N-M ...]" >&2
    exit 2
  fi
done

# Every row is checked, not only the selected ones: a list that has drifted from the code should
# be noticed on any run.
bad=0
for ((i = 0; i < COUNT; ++i)); do
  if [[ ! -f "$ROOT/${FILES[$i]}" ]]; then
    echo "mutate.sh: row $((i + 1)): no file ${FILES[$i]}" >&2
    bad=1
    continue
  fi
  n=$(occurrences $i "$ROOT/${FILES[$i]}")
  if [[ "$n" != 1 ]]; then
    echo "mutate.sh: row $((i + 1)) refused: the text occurs $n times in ${FILES[$i]} (exactly once required): $(describe $i)" >&2
    bad=1
  fi
done
((bad == 0)) || exit 2

# The copy: the checkout's tracked and unignored files. Unchanged files are left alone, so the
# build in $BUILD stays incremental from one run (and one mutant) to the next. Copies take a new
# time (no cp -p): a file put back with its old time would look older than the mutant's object
# file, and the next mutant's build would keep the previous bug.
mkdir -p "$SRC" "$BUILD" "$LOGS"
sync_file() {
  if ! cmp -s "$ROOT/$1" "$SRC/$1"; then
    mkdir -p "$(dirname "$SRC/$1")"
    cp "$ROOT/$1" "$SRC/$1"
  fi
}
while IFS= read -r -d '' f; do
  [[ -f "$ROOT/$f" ]] && sync_file "$f"
done < <(cd "$ROOT" && git ls-files -z -co --exclude-standard)

# Whatever happens (a failure, ^C), the copy is left unmutated.
CURRENT=""
restore() {
  if [[ -n "$CURRENT" ]]; then cp "$ROOT/$CURRENT" "$SRC/$CURRENT"; fi
  CURRENT=""
}
trap restore EXIT
trap 'restore; exit 130' INT TERM

launcher=()
export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$ROOT}"
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
# A mutant relinks every test program; LLVM's lld links them several times faster than ld.bfd.
# Programs only: the Python module is built with GCC's link-time optimisation (pybind11 in
# Release), whose objects lld cannot read, and linked by lld it lost PyInit_prism, so python_api
# failed under every mutant (masking any it should have let through).
if command -v ld.lld >/dev/null; then
  launcher+=(-DCMAKE_EXE_LINKER_FLAGS=-fuse-ld=lld)
fi
cmake -S "$SRC" -B "$BUILD" -DCMAKE_BUILD_TYPE=Release -DPRISM_BUILD_BENCH=OFF "${launcher[@]}" >"$LOGS/configure.log" 2>&1 || {
  echo "mutate.sh: cmake configure failed, see $LOGS/configure.log" >&2
  exit 2
}

build() { cmake --build "$BUILD" -j"$JOBS" >"$1" 2>&1; }
# The suite's tests fastest first, so that a mutant a unit test catches costs that test's seconds.
# ctest starts the costliest tests first (its Testing/Temporary/CTestCostData.txt), and in one
# pass each mutant waited 2-4 minutes on the farm's and the browser's tests before the unit test
# that catches it could start. So the costs of the last complete run are kept apart and handed to
# ctest inverted before each run (with --stop-on-failure, no later test is waited for).
COSTS="$BUILD/Testing/Temporary/CTestCostData.txt"
KEPT_COSTS="$LOGS/costs.txt"
invert_costs() {
  [[ -f "$KEPT_COSTS" ]] || return 0
  awk '$1 == "---" {exit} NF == 3 {printf "%s %s %.6f\n", $1, $2, 1000.0 / ($3 + 0.001)}' "$KEPT_COSTS" >"$COSTS"
}
# shellcheck disable=SC2086  # MUTATE_CTEST_ARGS is a list of arguments
suite() {
  [[ "${2:-}" == baseline ]] || invert_costs
  (cd "$BUILD" && ctest -j"$JOBS" --timeout 600 --stop-on-failure ${MUTATE_CTEST_ARGS:-} >"$1" 2>&1)
}

if [[ "${MUTATE_NO_BASELINE:-0}" != 1 ]]; then
  echo "baseline: building and running the unmutated suite"
  build "$LOGS/baseline.build.log" || { echo "mutate.sh: the unmutated tree does not build, see $LOGS/baseline.build.log" >&2; exit 2; }
  rm -f "$COSTS"  # the baseline records true costs, not the inverted ones of an earlier run
  suite "$LOGS/baseline.ctest.log" baseline || { echo "mutate.sh: the unmutated suite fails, see $LOGS/baseline.ctest.log" >&2; exit 2; }
  # Every test ran: these are the costs the mutants' runs are ordered by.
  [[ -z "${MUTATE_CTEST_ARGS:-}" && -f "$COSTS" ]] && cp "$COSTS" "$KEPT_COSTS"
fi

killed=0 survived=0 invalid=0
SURVIVORS=() INVALID=()
for i in "${SELECTED[@]}"; do
  n=$((i + 1))
  CURRENT="${FILES[$i]}"
  apply_mutant "$i"
  start=$SECONDS
  if ! build "$LOGS/$n.build.log"; then
    result=invalid
    invalid=$((invalid + 1))
    INVALID+=("$n")
  elif suite "$LOGS/$n.ctest.log"; then
    result=survived
    survived=$((survived + 1))
    SURVIVORS+=("$n")
  else
    # The first failing test, to say what caught it.
    by=$(grep -m1 -E '\*\*\*(Failed|Exception|Timeout)|\(Failed\)|Not Run' "$LOGS/$n.ctest.log" |
         sed -E 's/^ *[0-9]+\/[0-9]+ Test +#[0-9]+: //; s/ \.{3,}.*//' || true)
    result="killed (by ${by:-see $LOGS/$n.ctest.log})"
    killed=$((killed + 1))
  fi
  restore
  printf '[%2d] %-8s %3ds  %s\n' "$n" "${result%% *}" $((SECONDS - start)) "$(describe $i)"
  [[ "$result" == killed* ]] && printf '             %s\n' "${result#killed }"
done

echo "mutants: ${#SELECTED[@]} run, $killed killed, $survived survived, $invalid invalid (did not compile)"
((survived == 0)) || { echo "survived: ${SURVIVORS[*]} (logs in $LOGS)"; exit 1; }
((invalid == 0)) || { echo "invalid: ${INVALID[*]} (see $LOGS/N.build.log)"; exit 3; }
exit 0
