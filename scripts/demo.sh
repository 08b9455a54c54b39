#!/usr/bin/env bash
# Installs dependencies, builds prism and runs the main demo: renders the lecture scene's passes
# with a preview, then runs every example graph (composite, relight, light mix, Fresnel, depth of
# field), and the Python API's relight sweep. Outputs land in out/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh
bash scripts/demo-outputs.sh build/cli/prism out
# The Python API: the Cycles set relit for 24 positions of its key, as a contact sheet.
PYTHONPATH=build/python /usr/bin/python3 examples/relight_sweep.py -o out/relight_sweep.png
echo "demo: outputs in $(pwd)/out" >&2
ls -1 out >&2
