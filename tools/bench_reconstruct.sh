#!/usr/bin/env bash
# Image to mesh at 256^3 with the paper-size networks (f_base 4 stacks, f_fine,
# the two pix2pixHD LocalEnhancer normal nets at 512 px), coarse to fine and
# dense, on one embedded image. The weights are those of one training step per
# stage (there is no trained paper-size model here): timings and the dense
# query count do not depend on the weights, the coarse-to-fine query count
# does (an untrained SDF is near 0 everywhere, so nearly every face column is
# refined), so the trained demo model's coarse-to-fine saving and its
# distance to the dense mesh are printed after it.
#   tools/bench_reconstruct.sh [DATASET]      (default datasets/embedded)
set -euo pipefail
cd "$(dirname "$0")/.."
bin=build/bin
data="${1:-datasets/embedded}"
[ -f "$data/dataset.yaml" ] || { echo "bench_reconstruct: $data has no dataset (run tools/demo.sh)"; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
id=$(head -1 "$data/splits/test.txt")
img="$data/samples/$id/image.png"
par="$data/samples/$id/parsing.png"

echo "making a paper-size bundle (configs/base.yaml, one step per stage, batch 1)"
"$bin/train" --config configs/base.yaml --work-dir "$tmp/run" "data.root=$data" data.num_workers=0 \
  train.base.max_iters=1 train.base.batch_size=1 train.fine.max_iters=1 train.fine.batch_size=1 \
  train.normals.max_iters=1 train.val_period=0 train.checkpoint_period=0 > "$tmp/train.log" 2>&1 ||
  { cat "$tmp/train.log"; exit 1; }
"$bin/rafare" export --checkpoint "$tmp/run/checkpoints/last" --out "$tmp/bundle" > /dev/null
echo "## paper-size networks, sample $id, coarse to fine, 256^3"
"$bin/rafare" reconstruct --model "$tmp/bundle" --image "$img" --parsing "$par" --out "$tmp/m.ply"
# Dense at 256^3 is 2 x 16.8M queries (about 10 minutes here); its time is
# the query count over the rate, so it is measured at 128^3 (1/8 the queries)
# and projected.
echo "## paper-size networks, sample $id, dense, 128^3 (x8 queries at 256^3)"
"$bin/rafare" reconstruct --model "$tmp/bundle" --image "$img" --parsing "$par" --out "$tmp/d.ply" --dense --resolution 128
# The trained demo model (tools/demo.sh): coarse to fine against dense on the
# same image, the chamfer distance between the two meshes (mm) and the query
# saving, all three stages, by the test that CI runs on a model it trains.
if [ -d experiments/demo/bundle ]; then
  echo "## the trained demo model (experiments/demo/bundle), sample $id: coarse to fine against dense, 256^3"
  mm=$(/usr/bin/python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['mm_per_unit'])" "$data/samples/$id/meta.json")
  RAFARE_TEST_BUNDLE=experiments/demo/bundle RAFARE_TEST_IMAGE="$img" RAFARE_TEST_PARSING="$par" RAFARE_TEST_MM="$mm" \
    "$bin/test_eval_reconstructor" --gtest_filter='Reconstructor.TrainedBundleCoarseToFineMatchesDense' |
    grep -E '^(dense|coarse to fine|R = )|OK|FAILED'
fi
