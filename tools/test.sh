#!/usr/bin/env bash
# Builds everything (running the setup when needed) and runs the whole test
# suite through ctest, then tools/sanitize.sh. Extra arguments go to ctest
# (e.g. -R geometry) and skip the sanitizer pass.
set -euo pipefail
cd "$(dirname "$0")/.."
./tools/setup.sh
start=$(date +%s)
(cd build && ctest --output-on-failure -j2 "$@")
echo "test.sh: the suite took $(( $(date +%s) - start )) s"
# CI also runs the file-reading torch-free layers' tests and the
# malformed-input corpus under ASan + UBSan (tools/sanitize.sh --ci,
# docs/reliability.md); RAFARE_SANITIZE=0 skips it, and so do ctest
# arguments (a filtered run).
if [[ "${RAFARE_SANITIZE:-1}" != 0 && $# -eq 0 ]]; then
  ./tools/sanitize.sh --ci
fi
