#!/usr/bin/env bash
# The ablation experiment of the paper's Table 4 on the embedded data, at a
# size that finishes within an hour on 2 cores: generate the ablation dataset
# (once; datasets/embedded_480, 480 samples of seed 0, as configs/demo_480.yaml's), train the four rows of configs/ablations/embedded/ (PIFu occupancy,
# f_base, f_base + f_fine, f_base + f_fine + f_norm) into experiments/ablation/,
# export their bundles, evaluate them and the mean-shape baseline on the test
# split with the FaceScape protocol, and write experiments/ablation/RESULTS.md.
#   tools/ablation.sh
#   RAFARE_ABLATION_COUNT=64 tools/ablation.sh    # a smaller dataset
# A finished row is kept (its DONE file); an interrupted one resumes.
set -euo pipefail
cd "$(dirname "$0")/.."
./tools/setup.sh --programs

bin=build/bin/rafare
out=experiments/ablation
data="${RAFARE_ABLATION_DATA:-datasets/embedded_480}"
count="${RAFARE_ABLATION_COUNT:-480}"
mkdir -p "$out"
start=$(date +%s)
if [ -f "$data/dataset.yaml" ] && grep -q "^count: $count$" "$data/dataset.yaml" &&
   grep -q "^generator_version: 3$" "$data/dataset.yaml"; then
  echo "ablation: $data already holds the dataset ($count samples)"
else
  "$bin" make-dataset --out "$data" --count "$count" --resolution 512 --grid 256 --band 0.04 \
    --points 50000 --seed 0 --overwrite
fi

rows=(pifu_occupancy base base_fine base_fine_norm)
names=("PIFu (occupancy)" "f_base" "f_base + f_fine" "f_base + f_fine + f_norm")
models=()
for row in "${rows[@]}"; do
  run="$out/$row"
  if [ ! -f "$run/DONE" ]; then
    if [ -f "$run/checkpoints/last" ]; then
      build/bin/train --config "configs/ablations/embedded/$row.yaml" --work-dir "$run" --resume "data.root=$data"
    else
      rm -rf "$run"
      build/bin/train --config "configs/ablations/embedded/$row.yaml" --work-dir "$run" "data.root=$data"
    fi
    "$bin" export --checkpoint "$run/checkpoints/last" --out "$run/bundle"
    touch "$run/DONE"
  fi
  models+=(--model "$run/bundle" --method "${names[${#models[@]} / 4]}")
done
"$bin" evaluate --dataset "$data" --split test "${models[@]}" --out "$out/eval"
minutes=$(( ($(date +%s) - start + 59) / 60 ))

# RESULTS.md: the table, then each claim of the paper checked against it.
all() {  # the all-images mean (CD/mm, MNE/rad) of a row of summary.csv, to 6 decimals
  tools/summary_value.sh "$out/eval/summary.csv" "$1" "all $2"
}
show() {  # a mean as RESULTS.md prints it: CD to 4 decimals (mm), MNE to 5 (rad)
  if [ "$1" = "-" ]; then echo -; else printf "%.${2}f" "$1"; fi
}
verdict() {  # verdict A B lower|higher: whether A is better than B
  awk -v a="$1" -v b="$2" -v d="$3" 'BEGIN {
    if (a == "-" || b == "-") { print "cannot be judged (a row has no successful image)"; exit }
    better = (d == "lower") ? (a + 0 < b + 0) : (a + 0 > b + 0)
    print (better ? "holds here" : "does not hold here") }'
}
cd_pifu=$(all "PIFu (occupancy)" CD/mm); cd_base=$(all "f_base" CD/mm); cd_fine=$(all "f_base + f_fine" CD/mm)
mne_fine=$(all "f_base + f_fine" MNE/rad); mne_full=$(all "f_base + f_fine + f_norm" MNE/rad)
cd_full=$(all "f_base + f_fine + f_norm" CD/mm); cd_mean=$(all "mean shape" CD/mm)
{
  echo "# Ablation on the embedded data (the paper's Table 4 analogue)"
  echo
  echo "Written by \`tools/ablation.sh\` on $(date -u +%Y-%m-%d) in ${minutes} min ($(nproc) cores)."
  echo "Dataset: \`$data\` ($count samples at 512 px, $(grep '^splits' "$data/dataset.yaml" | sed 's/splits: //'))."
  echo "Rows: configs/ablations/embedded/*.yaml (configs/quick.yaml plus the row's difference); evaluation:"
  echo "\`rafare evaluate\` (FaceScape-wild protocol, ground-truth parsing as input, mean-shape baseline)."
  echo "The demo recipe's experiments, the longer configs/demo_long.yaml and configs/embedded_full.yaml, configs/demo_480.yaml and configs/demo_720.yaml (the previous demos) and configs/embedded_fast.yaml (demo_720 on seed 7's data, trained longer; their tables and training times) and the diagnostics of issue 11: [diagnostics.md](diagnostics.md)."
  echo
  cat "$out/eval/summary.md"
  echo
  echo "## The paper's claims, checked on these numbers"
  echo
  echo "- SDF over occupancy (CD of f_base $(show "$cd_base" 4) mm against PIFu's $(show "$cd_pifu" 4) mm): $(verdict "$cd_base" "$cd_pifu" lower)."
  echo "- f_fine improves CD (f_base + f_fine $(show "$cd_fine" 4) mm against f_base $(show "$cd_base" 4) mm): $(verdict "$cd_fine" "$cd_base" lower)."
  echo "- f_norm improves MNE (full $(show "$mne_full" 5) rad against f_base + f_fine $(show "$mne_fine" 5) rad): $(verdict "$mne_full" "$mne_fine" lower)."
  echo "- The full method against the pose-only mean shape (CD $(show "$cd_full" 4) mm against $(show "$cd_mean" 4) mm): $(verdict "$cd_full" "$cd_mean" lower)."
} > "$out/RESULTS.md.tmp"
mv "$out/RESULTS.md.tmp" "$out/RESULTS.md"
cat "$out/RESULTS.md"
