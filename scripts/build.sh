#!/usr/bin/env bash
# Configures and builds prism into build/ (Release, with tests and benchmarks).
set -euo pipefail
cd "$(dirname "$0")/.."
jobs="${PRISM_JOBS:-$(nproc)}"
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$jobs"

bash scripts/npm-deps.sh
