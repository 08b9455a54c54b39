#!/usr/bin/env bash
# The browser tests' npm packages (puppeteer-core), exactly as tests/browser/package-lock.json pins
# them. npm ci starts from an empty node_modules, so it runs only when the lock file changed.
set -euo pipefail
cd "$(dirname "$0")/../tests/browser"
if ! cmp -s package-lock.json node_modules/.prism-installed-lock; then
  npm ci --no-audit --no-fund --loglevel=error
  cp package-lock.json node_modules/.prism-installed-lock
fi
