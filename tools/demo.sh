#!/usr/bin/env bash
# The main job on the embedded data: set up and build (when needed), generate
# the embedded procedural pseudo-pair dataset in datasets/embedded (once; it is
# deterministic for its seed), print its summary, load it through the training
# loader, train configs/demo.yaml (quick.yaml with a deeper, wider, longer
# f_base reading a quarter of the image, 16 images a step, the SDF stages
# under bfloat16 autocast where the CPU has AVX512-BF16; base -> fine ->
# normals, 25-31 minutes on 2 cores) into
# experiments/demo, export its deployment bundle, then reconstruct and
# evaluate the test split (FaceScape protocol) level by level (f_base,
# f_base + f_fine, all three) beside the mean-shape baseline.
#   tools/demo.sh            # 960 samples at 512 px (864 / 48 / 48)
#   RAFARE_DEMO_COUNT=8 tools/demo.sh
#   RAFARE_DEMO_TRAIN=0 tools/demo.sh   # data only
set -euo pipefail
cd "$(dirname "$0")/.."
./tools/setup.sh --programs

bin=build/bin/rafare
out=datasets/embedded
count="${RAFARE_DEMO_COUNT:-960}"
# val and test each the last 5% (configs/demo.yaml trains on the other 90%)
holdout=0.05
if [ -f "$out/dataset.yaml" ] && grep -q "^count: $count$" "$out/dataset.yaml" &&
   grep -q "^generator_version: 3$" "$out/dataset.yaml" && grep -q "^holdout: $holdout$" "$out/dataset.yaml"; then
  echo "demo: $out already holds the embedded dataset ($count samples)"
else
  echo "demo: generating $count samples into $out"
  "$bin" make-dataset --out "$out" --count "$count" --resolution 512 --grid 256 --band 0.04 \
    --points 50000 --seed 0 --holdout "$holdout" --overwrite --timing
fi
"$bin" dataset-info "$out"
# Every item through the training loader (rafare/data), augmentation on for train.
"$bin" check-dataset "$out"

[ "${RAFARE_DEMO_TRAIN:-1}" = 0 ] && exit 0
# Training: a finished run of the same configs and data is kept; an
# interrupted one resumes from its last checkpoint; anything else retrains.
run=experiments/demo
config=configs/demo.yaml
stamp=$(cat "$config" configs/demo_720.yaml configs/demo_480.yaml configs/quick.yaml configs/base.yaml configs/data/embedded.yaml "$out/dataset.yaml" | sha256sum | cut -c1-16)
if [ -f "$run/DONE" ] && [ "$(cat "$run/DONE")" = "$stamp" ]; then
  echo "demo: $run already holds the trained demo model"
elif [ -f "$run/checkpoints/last" ] && [ ! -f "$run/DONE" ] && [ "$(cat "$run/STAMP" 2>/dev/null)" = "$stamp" ]; then
  build/bin/train --config "$config" --resume
else
  rm -rf "$run"
  mkdir -p "$run"
  echo "$stamp" > "$run/STAMP"
  build/bin/train --config "$config"
fi
echo "$stamp" > "$run/DONE"
"$bin" export --checkpoint "$run/checkpoints/last" --out "$run/bundle"
echo "demo: trained model in $run (logs/, tb/, meshes/, checkpoints/), deployment bundle in $run/bundle"

# Image -> mesh for every test image (one reconstruction per image gives the
# three levels' meshes), then the FaceScape protocol beside the mean shape.
"$bin" evaluate --dataset "$out" --split test --model "$run/bundle" --stages --out "$run/eval"
# The means over each method's successful images, from summary.csv (to 6
# decimals there; the tables round them for reading).
summary="$run/eval/summary.csv"
mean() { tools/summary_value.sh "$summary" "$1" "all $2"; }
# (assignments, so that set -e stops at a missing row or column)
b_cd=$(mean "rafare f_base" CD/mm); b_mne=$(mean "rafare f_base" MNE/rad)
f_cd=$(mean "rafare f_base + f_fine" CD/mm); f_mne=$(mean "rafare f_base + f_fine" MNE/rad)
m=$(mean rafare CD/mm); m_mne=$(mean rafare MNE/rad); b=$(mean "mean shape" CD/mm)
awk -v b_cd="$b_cd" -v b_mne="$b_mne" -v f_cd="$f_cd" -v f_mne="$f_mne" -v m="$m" -v m_mne="$m_mne" -v b="$b" 'BEGIN {
  if (b_cd == "-" || f_cd == "-" || m == "-" || b == "-") { print "demo: a row has no successful image"; exit }
  printf "demo: by level, CD / MNE: f_base %.4f mm / %.4f rad, + f_fine %.4f / %.4f, + f_norm %.4f / %.4f\n",
         b_cd, b_mne, f_cd, f_mne, m, m_mne
  printf "demo: CD %.4f mm against the mean-shape baseline'"'"'s %.4f mm (%.3fx): %s\n", m, b, m / b,
         (m < b) ? "the model beats pose alone" : "the model does NOT beat pose alone"
}'
echo "demo: evaluation in $run/eval (results.csv, summary.md/.tex, heatmaps/, renders/)"
