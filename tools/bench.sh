#!/usr/bin/env bash
# Runs every benchmark beside its reference, in one run, and prints the
# figures docs/benchmarks.md records. Speed targets live here, never in tests.
#   tools/bench.sh            (builds first; takes a few minutes)
set -euo pipefail
cd "$(dirname "$0")/.."
./tools/setup.sh --bench >/dev/null
bin=build/bin
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

echo "# rafare benchmarks, $(date -u +%Y-%m-%d), $(nproc) cores, OPENBLAS_CORETYPE=${OPENBLAS_CORETYPE:-unset}"
echo
echo "## marching cubes, 256^3 (rafare vs scikit-image $(/usr/bin/python3 -c 'import skimage; print(skimage.__version__)'))"
"$bin/bench_marching_cubes" "$tmp/grid.npy"
/usr/bin/python3 tools/bench_marching_cubes.py "$tmp/grid.npy"
echo
echo "## signed distance on a generated face (rafare vs Open3D $(/usr/bin/python3 -c 'import open3d; print(open3d.__version__)' 2>/dev/null || echo 'not installed'))"
"$bin/bench_sdf" "$tmp"
if /usr/bin/python3 -c 'import open3d' 2>/dev/null; then
  /usr/bin/python3 tools/bench_sdf_open3d.py "$tmp"
else
  echo "open3d: python3-open3d is not installed (apt-get install python3-open3d) - reference skipped"
fi
echo
echo "## make-dataset at 512 px (grid 256, band 0.04, 50000 points), 8 samples, 2 jobs"
"$bin/rafare" make-dataset --out "$tmp/ds" --count 8 --resolution 512 --jobs 2 --seed 1 --timing
echo
echo "## synthesize at 512 px (grid 256, 50000 points), 24 embedded hosts, 2 jobs, host parsing from files"
"$bin/rafare" make-hosts --out "$tmp/hosts" --count 24 --resolution 512 --seed 5 >/dev/null
synth_args="--hosts $tmp/hosts/images --landmarks $tmp/hosts/landmarks --textures $tmp/hosts/textures"
"$bin/rafare" synthesize $synth_args --host-parsing "$tmp/hosts/parsing" --jobs 2 --out "$tmp/pairs_files"
nets=experiments/synth/nets
if [ -d "$nets/inpaint/checkpoints" ]; then
  echo "## the same with the three synthesis networks of tools/synthesize.sh (parsing by the network), 2 jobs"
  "$bin/rafare" synthesize $synth_args --parser "$nets/parsing" --complement "$nets/complement" --inpaint "$nets/inpaint" \
    --jobs 2 --out "$tmp/pairs_nets"
else
  echo "(run tools/synthesize.sh first to time the chain with its networks)"
fi
echo
# Interleaved pairs (ABAB) under the same allocator; median and range of the ratios.
./tools/bench_train_step_pairs.sh 5 "$( [ -f datasets/embedded/dataset.yaml ] && echo datasets/embedded || echo "$tmp/ds")"
echo
echo "## the SDF stages' training step in fp32 and under bf16 autocast (configs/demo.yaml's nets and batch), 2 threads"
RAFARE_THREADS=2 "$bin/bench_precision" --rounds 5 --steps 10
echo
echo "## each training stage's loader: every field against the fields its step reads (configs/demo.yaml), 2 threads"
if [ -f datasets/embedded/dataset.yaml ]; then
  for stage in base normals; do RAFARE_THREADS=2 "$bin/bench_loader" --stage "$stage" --rounds 5 --epochs 4; done
else
  echo "bench_loader: skipped, datasets/embedded is not made (./tools/demo.sh makes it)"
fi
echo
echo "## SDF head queries against the sgemm ceiling (paper-size head, 2.1 MFLOP per point), 2 threads"
RAFARE_THREADS=2 "$bin/bench_mlp_query" 2
echo
echo "## image to mesh at 256^3 with the paper-size networks"
./tools/bench_reconstruct.sh
echo
# Distributed training: 2 processes x 1 thread against 1 x 2 threads (ABAB pairs), and the Gloo allreduce.
./tools/bench_dist.sh 5 5
