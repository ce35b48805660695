#!/usr/bin/env bash
# Builds everything (running the setup when needed) and runs the whole test
# suite through ctest. Extra arguments go to ctest (e.g. -R geometry).
set -euo pipefail
cd "$(dirname "$0")/.."
./tools/setup.sh
cd build
ctest --output-on-failure -j2 "$@"
