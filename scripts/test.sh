#!/usr/bin/env bash
# Installs dependencies, builds, and runs the whole test suite under ctest.
#   scripts/test.sh              the Release build in build/ (what CI runs)
#   scripts/test.sh --sanitize   the same suite built with ASan and UBSan in build-sanitize/
#                                (much slower; extra ctest arguments follow, e.g. -R relight)
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${1:-}" = "--sanitize" ]; then
  shift
  bash scripts/install-deps.sh
  jobs="${PRISM_JOBS:-$(nproc)}"
  # RelWithDebInfo: reports with file and line, at a speed the suite can still be run at.
  cmake -S . -B build-sanitize -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPRISM_SANITIZE=ON -DPRISM_BUILD_BENCH=OFF >/dev/null
  cmake --build build-sanitize -j"$jobs"
  bash scripts/npm-deps.sh
  cd build-sanitize
  # ASAN_OPTIONS is per test program (tests/CMakeLists.txt); UBSan's stack traces are for all.
  export UBSAN_OPTIONS="print_stacktrace=1"
  ctest --output-on-failure -j"$jobs" "$@"
  exit
fi
bash scripts/install-deps.sh
bash scripts/build.sh
cd build
ctest --output-on-failure -j"${PRISM_JOBS:-$(nproc)}"
