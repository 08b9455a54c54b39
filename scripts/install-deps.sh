#!/usr/bin/env bash
# Installs prism's build and test dependencies from Debian 12 packages. Idempotent: packages
# already present are not fetched again, and apt-get update runs only when something is missing.
set -euo pipefail

packages=(
  build-essential cmake pkg-config
  libopenimageio-dev openimageio-tools libopenexr-dev libopencolorio-dev
  libglm-dev libembree-dev nlohmann-json3-dev libtbb-dev libcli11-dev libtinyobjloader-dev
  libmuparser-dev libdeflate-dev libnanoflann-dev
  libgtest-dev libbenchmark-dev
  gnuplot-nox
  slurm-wlm munge
  libcpp-httplib-dev libboost-dev graphviz chromium nodejs
  python3-dev pybind11-dev pybind11-json-dev python3-numpy python3-pytest
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -gt 0 ]; then
  echo "install-deps: installing ${missing[*]}" >&2
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
else
  echo "install-deps: all packages present" >&2
fi

# npm for prism view's browser tests (tests/browser). Debian packages it apart from nodejs; a
# nodejs from elsewhere (NodeSource) brings its own npm and conflicts with Debian's package.
if ! command -v npm >/dev/null 2>&1; then
  echo "install-deps: installing npm" >&2
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends npm
fi
