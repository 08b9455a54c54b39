#!/usr/bin/env bash
# Renders the family of Cycles scenes (../shared/data/blender/family/make_family.py) that the
# family benches score prism's recipes on, one folder per seed and variant, outside the repository:
#   bench/family/render.sh [SEEDS] [-- make_family options]
#     SEEDS    a list or range, "1-12" (default) or "1,4,7"
#     options  passed on: --truth-spp 1024, --no-groups --no-crypto, --size WxH, --spp N
# PRISM_FAMILY_NO_CLAMP=1 renders with Cycles' sample clamps off (its default clamps each indirect
# sample at 10, which makes a light group non-linear in its light's power: docs/relight.md,
# "Cycles light groups"); the variant then ends in "-noclamp".
# into $PRISM_FAMILY_DIR (default ~/.cache/prism/family)/<variant>/seed-N, where the variant is
# "groups" or "nogroups" (and "-crypto"/"-nocrypto"), plus "-truth" with --truth-spp. A seed whose
# camera.json is there already is not rendered again. Needs Blender 3.4 (apt-get install blender):
# where it is missing the script says so and exits 0, rendering nothing.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
make_family="${PRISM_MAKE_FAMILY:-$root/../shared/data/blender/family/make_family.py}"
seeds="${1:-1-12}"
[ $# -gt 0 ] && shift
[ "${1:-}" = "--" ] && shift
if ! command -v blender >/dev/null; then
  echo "family: Blender is not installed (apt-get install blender): no family renders, nothing scored" >&2
  exit 0
fi
if [ ! -f "$make_family" ]; then
  echo "family: $make_family not found (set PRISM_MAKE_FAMILY)" >&2
  exit 0
fi
if [ "${PRISM_FAMILY_NO_CLAMP:-0}" = 1 ]; then
  patched="$(mktemp -d)/make_family.py"
  sed 's/sc.cycles.use_adaptive_sampling = False/&; sc.cycles.sample_clamp_indirect = 0.0; sc.cycles.sample_clamp_direct = 0.0/' \
    "$make_family" >"$patched"
  if ! grep -q "sample_clamp_indirect = 0.0" "$patched"; then
    echo "family: could not turn Cycles' clamps off in $make_family (its render settings line changed)" >&2
    exit 1
  fi
  make_family="$patched"
fi
variant="groups"
[[ " $* " == *" --no-groups "* ]] && variant="nogroups"
[[ " $* " == *" --no-crypto "* ]] && variant="$variant-nocrypto"
[[ " $* " == *" --truth-spp "* ]] && variant="$variant-truth"
[ "${PRISM_FAMILY_NO_CLAMP:-0}" = 1 ] && variant="$variant-noclamp"
dir="${PRISM_FAMILY_DIR:-$HOME/.cache/prism/family}/$variant"
expand() {
  local part a b
  for part in ${1//,/ }; do
    if [[ "$part" == *-* ]]; then a="${part%-*}" b="${part#*-}"; seq "$a" "$b"; else echo "$part"; fi
  done
}
mkdir -p "$dir"
for seed in $(expand "$seeds"); do
  out="$dir/seed-$seed"
  if [ -f "$out/camera.json" ]; then
    echo "family: seed $seed: there already ($out)" >&2
    continue
  fi
  start=$(date +%s)
  # camera.json is written last: a seed cut short is rendered again next time.
  if ! blender -b --factory-startup --python "$make_family" -- "$out" "$seed" "$@" >"$out.log" 2>&1; then
    echo "family: seed $seed: Blender failed (see $out.log)" >&2
    exit 1
  fi
  echo "family: seed $seed rendered in $(( $(date +%s) - start )) s into $out" >&2
done
echo "$dir"
