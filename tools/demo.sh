#!/usr/bin/env bash
# The main job on the embedded data: set up and build (when needed), generate
# the embedded procedural pseudo-pair dataset in datasets/embedded (once; it is
# deterministic for its seed) and print its summary.
#   tools/demo.sh            # 32 samples at 512 px
#   RAFARE_DEMO_COUNT=8 tools/demo.sh
set -euo pipefail
cd "$(dirname "$0")/.."
./tools/setup.sh

bin=build/bin/rafare
out=datasets/embedded
count="${RAFARE_DEMO_COUNT:-32}"
if [ -f "$out/dataset.yaml" ] && grep -q "^count: $count$" "$out/dataset.yaml"; then
  echo "demo: $out already holds the embedded dataset ($count samples)"
else
  echo "demo: generating $count samples into $out"
  "$bin" make-dataset --out "$out" --count "$count" --resolution 512 --grid 256 --band 0.04 \
    --points 50000 --seed 0 --overwrite --timing
fi
"$bin" dataset-info "$out"
# Every item through the training loader (rafare/data), augmentation on for train.
"$bin" check-dataset "$out"
