#!/usr/bin/env bash
# Installs dependencies, builds prism and runs the main demo: renders the lecture scene's passes
# with a preview, then runs every example graph (composite, relight, light mix, Fresnel, depth of
# field). Outputs land in out/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
bash scripts/demo-outputs.sh build/cli/prism out
echo "demo: outputs in $(pwd)/out" >&2
ls -1 out >&2
