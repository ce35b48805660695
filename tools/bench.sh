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
