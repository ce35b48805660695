#!/usr/bin/env bash
# Installs the Debian packages rafare needs (when missing), then configures and
# builds in build/. Safe to run again: it only installs what is missing and the
# build is incremental (ccache makes a clean rebuild cheap).
#   tools/setup.sh [--no-build] [--bench]
# --bench also installs the references tools/bench.sh measures against
# (Open3D; scikit-image, numpy, torch and torchvision for Python are always
# installed: tests and tools use them, torchvision for the VGG19 reference;
# three.js for the 3D viewer of report.html, Chromium for its browser test).
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(
  build-essential cmake pkg-config ccache git
  libtorch-dev libopenblas0-openmp libjemalloc-dev libgloo-dev
  libeigen3-dev libyaml-cpp-dev libtinyobjloader-dev libopencv-dev
  libcli11-dev nlohmann-json3-dev libgtest-dev libbenchmark-dev zlib1g-dev
  python3-torch python3-torchvision python3-numpy python3-skimage
  libjs-three chromium
)

no_build=0
for arg in "$@"; do
  case "$arg" in
    --no-build) no_build=1 ;;
    --bench) packages+=(python3-open3d) ;;
    *) echo "setup: unknown option '$arg' (valid: --no-build, --bench)" >&2; exit 2 ;;
  esac
done

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

[ "$no_build" = 1 ] && exit 0

# Two compile jobs at most: a torch translation unit takes ~1 GB and these
# machines have 2 cores.
jobs="${RAFARE_JOBS:-2}"
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$jobs"
