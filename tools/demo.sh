#!/usr/bin/env bash
# The main job on the embedded data: set up and build (when needed), generate
# the embedded procedural pseudo-pair dataset in datasets/embedded (once; it is
# deterministic for its seed), print its summary, load it through the training
# loader, train configs/quick.yaml (base -> fine -> normals, a few minutes on 2
# cores) into experiments/quick and export its deployment bundle.
#   tools/demo.sh            # 32 samples at 512 px
#   RAFARE_DEMO_COUNT=8 tools/demo.sh
#   RAFARE_DEMO_TRAIN=0 tools/demo.sh   # data only
set -euo pipefail
cd "$(dirname "$0")/.."
./tools/setup.sh

bin=build/bin/rafare
out=datasets/embedded
count="${RAFARE_DEMO_COUNT:-160}"
if [ -f "$out/dataset.yaml" ] && grep -q "^count: $count$" "$out/dataset.yaml" &&
   grep -q "^generator_version: 2$" "$out/dataset.yaml"; then
  echo "demo: $out already holds the embedded dataset ($count samples)"
else
  echo "demo: generating $count samples into $out"
  "$bin" make-dataset --out "$out" --count "$count" --resolution 512 --grid 256 --band 0.04 \
    --points 50000 --seed 0 --overwrite --timing
fi
"$bin" dataset-info "$out"
# Every item through the training loader (rafare/data), augmentation on for train.
"$bin" check-dataset "$out"

[ "${RAFARE_DEMO_TRAIN:-1}" = 0 ] && exit 0
# Training: a finished run is kept; an interrupted one resumes from its last checkpoint.
run=experiments/quick
if [ -f "$run/checkpoints/last" ] && [ ! -f "$run/DONE" ]; then
  build/bin/train --config configs/quick.yaml --resume
elif [ ! -f "$run/DONE" ]; then
  rm -rf "$run"
  build/bin/train --config configs/quick.yaml
fi
touch "$run/DONE"
"$bin" export --checkpoint "$run/checkpoints/last" --out "$run/bundle"
echo "demo: trained model in $run (logs/, tb/, meshes/, checkpoints/), deployment bundle in $run/bundle"
