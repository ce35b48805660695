#!/usr/bin/env bash
# AddressSanitizer + UndefinedBehaviorSanitizer: builds the layers without
# torch (core, geometry, render, face, dataset, benchmark, synth) and the
# torch-free `rafare` with -DRAFARE_SANITIZE=ON in build-sanitize/, runs their
# tests and the malformed-input corpus (its cases for commands this build
# has) against it. Any sanitizer report fails. tools/test.sh runs it in CI
# (RAFARE_SANITIZE=0 skips it).
#
# Usage: tools/sanitize.sh [--ci] [ctest args...]
#   --ci   only the tests of the layers that read files (core, geometry,
#          render, dataset) beside the full corpus: what CI runs. Measured
#          cold here: build 743 s either way (the CLI needs every torch-free
#          layer), tests and corpus 97 s against 211 s for the full pass.
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
jobs=2
targets=()
if [[ "${1:-}" == --ci ]]; then
  shift
  targets=(--target rafare)
  for f in tests/{core,geometry,render,dataset}/test_*.cpp; do
    layer=$(basename "$(dirname "$f")") stem=$(basename "$f" .cpp)
    targets+=("test_${layer}_${stem#test_}")
  done
fi
# -O1 -g1: what the sanitizers' authors advise, and a faster build than -O2.
cmake -S . -B build-sanitize -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_FLAGS_RELEASE="-O1 -DNDEBUG" \
  -DRAFARE_SANITIZE=ON -DRAFARE_WITH_TORCH=OFF -DRAFARE_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build build-sanitize -j"$jobs" "${targets[@]}" >build-sanitize/build.log 2>&1 ||
  { tail -40 build-sanitize/build.log; echo "sanitize: the build failed (build-sanitize/build.log)"; exit 1; }
built=$(date +%s)
# Leaks are findings too; OpenMP's thread pool is freed at exit by the runtime.
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:halt_on_error=1${ASAN_OPTIONS:+:$ASAN_OPTIONS}"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1${UBSAN_OPTIONS:+:$UBSAN_OPTIONS}"
# Targets not built (--ci) leave placeholder tests named <target>_NOT_BUILT.
(cd build-sanitize && ctest --output-on-failure -j"$jobs" -E '_NOT_BUILT$' "$@")
RAFARE_CORPUS_CASES=91 tests/corpus/malformed_inputs.sh build-sanitize/bin
echo "sanitize: build $((built - start)) s, tests and corpus $(( $(date +%s) - built )) s"
