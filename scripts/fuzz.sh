#!/usr/bin/env bash
# Builds the libFuzzer harnesses of tests/fuzz/ with clang in build-fuzz/ and runs each for
# SECONDS (default 60) from its seed corpus and dictionary. Inputs that crash (or run out of time
# or memory) land in build-fuzz/crashes/<harness>/; the script exits 1 if any harness found one.
# An input worth keeping goes into tests/data/regressions/<harness>/, which the normal suite replays.
#   scripts/fuzz.sh [SECONDS] [HARNESS...]      harnesses: scene graph exr obj dot request farm (default: all)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-60}"
[ $# -gt 0 ] && shift
harnesses=("$@")
[ ${#harnesses[@]} -eq 0 ] && harnesses=(scene graph exr obj dot request farm)
jobs="${PRISM_JOBS:-$(nproc)}"

bash scripts/install-deps.sh
# clang only for fuzzing: the project itself builds with GCC, so it is not in install-deps.sh.
if ! command -v clang++-14 >/dev/null; then
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends clang-14
fi

cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++-14 -DPRISM_FUZZ=ON \
  -DPRISM_BUILD_TESTS=OFF -DPRISM_BUILD_BENCH=OFF >/dev/null
cmake --build build-fuzz -j"$jobs" --target $(printf 'fuzz_%s ' "${harnesses[@]}")

failed=()
for h in "${harnesses[@]}"; do
  corpus="build-fuzz/corpus/$h" crashes="build-fuzz/crashes/$h" log="build-fuzz/logs/$h.log"
  # Only this run's findings: copy the ones to keep into tests/data/regressions/ first.
  rm -rf "$crashes"
  mkdir -p "$corpus" "$crashes" "$(dirname "$log")"
  # JSON seeds are up to a few KB (the lecture scene); an EXR needs its header and a few scanlines.
  maxlen=8192
  [ "$h" = exr ] && maxlen=32768
  echo "fuzz: $h for ${seconds}s" >&2
  # New inputs go to the first folder (build-fuzz/), so the seeds in the repository stay as they are.
  # Fork mode with crashes ignored: one known crash does not end the run, every one lands in
  # $crashes. -timeout: a parse that takes 10 s is a hang; -rss_limit_mb: the default, spelt out.
  status=0
  ASAN_OPTIONS="detect_leaks=1" UBSAN_OPTIONS="print_stacktrace=1" \
    "build-fuzz/tests/fuzz/fuzz_$h" -fork=1 -ignore_crashes=1 -ignore_timeouts=1 -ignore_ooms=1 \
    -max_total_time="$seconds" -max_len="$maxlen" -timeout=10 -rss_limit_mb=2048 \
    -dict="tests/fuzz/$h.dict" -artifact_prefix="$crashes/" \
    "$corpus" "tests/fuzz/corpus/$h" >"$log" 2>&1 || status=$?
  # The fork's last progress line, "#RUNS: cov: ...".
  runs=$(grep -o '^#[0-9]*: cov' "$log" | tail -1 | tr -dc '0-9')
  runs="${runs:-?}"
  found=$(find "$crashes" -type f | wc -l)
  echo "fuzz: $h: $runs runs, exit $status, $found file(s) in $crashes (log: $log)" >&2
  if [ "$status" -ne 0 ] || [ "$found" -gt 0 ]; then
    failed+=("$h")
    grep -m1 -A12 'ERROR:\|runtime error\|==ERROR\|deadly signal' "$log" >&2 || tail -20 "$log" >&2
  fi
done
if [ ${#failed[@]} -gt 0 ]; then
  echo "fuzz: crashes in: ${failed[*]}" >&2
  exit 1
fi
echo "fuzz: no crashes" >&2
