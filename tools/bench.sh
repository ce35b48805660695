#!/usr/bin/env bash
# Runs every benchmark beside its reference, in one run, and prints the
# figures README.md records. Speed targets live here, never in tests.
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
echo "## f_base training step, 4 stacks, 512 px, 5000 points, RMSprop (rafare vs PyTorch $(/usr/bin/python3 -c 'import torch; print(torch.__version__)') reference), 2 threads, jemalloc keeping freed memory"
# The same allocator for both: rafare programs link jemalloc with these
# settings built in (rafare/program/allocator_conf.cpp); Python gets it preloaded.
jemalloc=$(ls /usr/lib/x86_64-linux-gnu/libjemalloc.so.2)
step_ds=datasets/embedded
[ -f "$step_ds/dataset.yaml" ] || step_ds="$tmp/ds"  # made by the make-dataset section above
RAFARE_THREADS=2 "$bin/bench_train_step" "$step_ds" | tee "$tmp/step_cpp.txt"
RAFARE_THREADS=2 LD_PRELOAD="$jemalloc" MALLOC_CONF=dirty_decay_ms:-1,muzzy_decay_ms:-1 \
  /usr/bin/python3 tools/bench_train_step.py --threads 2 "$step_ds" | tee "$tmp/step_py.txt"
awk 'FNR == NR { if ($1 ~ /^train_/) cpp[$1] = $2; next }
     $1 ~ /^pytorch_train_/ { m = substr($1, 9); if (m in cpp && cpp[m] > 0)
       printf "ratio %s pytorch/rafare %.2fx (rafare %s s, pytorch %s s)\n", m, $2 / cpp[m], cpp[m], $2 }' \
  "$tmp/step_cpp.txt" "$tmp/step_py.txt"
echo
echo "## SDF head queries against the sgemm ceiling (paper-size head, 2.1 MFLOP per point), 2 threads"
RAFARE_THREADS=2 "$bin/bench_mlp_query" 2
echo
echo "## image to mesh at 256^3 with the paper-size networks"
./tools/bench_reconstruct.sh
