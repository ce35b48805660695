#!/usr/bin/env bash
# The pseudo-pair synthesis chain end to end on the embedded hosts (the
# paper's Figure 3, docs/synthesis.md): make the host set, train
# the three synthesis networks on it (parsing, complement, inpaint), then
# synthesize pairs with them and print the throughput by stage, projected to
# the paper's 100k pairs. About 10 minutes on 2 cores with the defaults.
#   tools/synthesize.sh
#   HOSTS=16 ITERS=100 tools/synthesize.sh     # a quick look
# Output under experiments/synth/: hosts/, nets/<task>/, pairs/ (a dataset:
# `train --config configs/quick.yaml data.root=experiments/synth/pairs`).
set -euo pipefail
cd "$(dirname "$0")/.."
./tools/setup.sh --programs
bin=build/bin/rafare
out=experiments/synth
hosts=${HOSTS:-64}
iters=${ITERS:-600}
res=${RESOLUTION:-512}
mkdir -p "$out"

echo "synthesize: $hosts embedded hosts at $res px"
"$bin" make-hosts --out "$out/hosts" --count "$hosts" --resolution "$res" --overwrite
for task in parsing complement inpaint; do
  echo "synthesize: training the $task network ($iters iterations at 128 px)"
  rm -rf "$out/nets/$task"
  "$bin" train-synth --task "$task" --data "$out/hosts" --work-dir "$out/nets/$task" --iters "$iters" \
    --resolution 128 --batch 4 --log-period 50
done

rm -rf "$out/pairs"
"$bin" synthesize --hosts "$out/hosts/images" --landmarks "$out/hosts/landmarks" --textures "$out/hosts/textures" \
  --parser "$out/nets/parsing" --complement "$out/nets/complement" --inpaint "$out/nets/inpaint" \
  --resolution "$res" --out "$out/pairs" --jobs 2 | tee "$out/throughput.txt"
"$bin" dataset-info "$out/pairs"
awk '/pairs\/s/ { for (i = 1; i <= NF; ++i) if ($i ~ /^\(/) { r = substr($i, 2) + 0 }
                  if (r > 0) printf "projection: 100k pairs at %.3f pairs/s take %.1f days on this machine\n", r, 100000 / r / 86400 }' \
  "$out/throughput.txt" | tee -a "$out/throughput.txt"
