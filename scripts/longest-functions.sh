#!/usr/bin/env bash
# The longest functions in prism's libraries and CLI, longest first, as "lines file:line name".
# Lambdas count toward the function that holds them. Uses universal-ctags (Debian's
# universal-ctags package).
#   scripts/longest-functions.sh [COUNT]   (default 10)
set -euo pipefail
cd "$(dirname "$0")/.."
count="${1:-10}"
command -v ctags >/dev/null || { echo "longest-functions: needs universal-ctags (apt-get install universal-ctags)" >&2; exit 2; }
ctags -x --languages=C++ --kinds-C++=f --fields=+ne --_xformat="%{end} %{line} %F %N" -R core renderer nodes cli |
  awk '$4 !~ /^__anon/ && $1 != "" {print $1 - $2 + 1, $3 ":" $2, $4}' | sort -rn | head -n "$count"
