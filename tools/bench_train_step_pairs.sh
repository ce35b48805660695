#!/usr/bin/env bash
# The f_base training step and loop, rafare against the PyTorch reference
# (tools/bench_train_step.py), run as interleaved pairs (ABAB) under the same
# allocator (jemalloc keeping freed pages, as rafare's programs link it): each
# pair gives the ratios PyTorch / rafare for the step at batch 2 and the loop;
# the median and the range over pairs are printed. Used by tools/bench.sh.
#   tools/bench_train_step_pairs.sh [PAIRS [DATASET]]   (default 5, datasets/embedded)
set -euo pipefail
cd "$(dirname "$0")/.."
pairs=${1:-5}
data=${2:-datasets/embedded}
[ -f "$data/dataset.yaml" ] || { echo "bench_train_step_pairs: $data is missing" >&2; exit 1; }
jemalloc=$(ls /usr/lib/x86_64-linux-gnu/libjemalloc.so.2)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
echo "## f_base step (batch 2) and loop, 4 stacks, 512 px, 5000 points, RMSprop: rafare vs PyTorch $(/usr/bin/python3 -c 'import torch; print(torch.__version__)'), $pairs ABAB pairs, 2 threads, OPENBLAS_CORETYPE=${OPENBLAS_CORETYPE:-unset}"
for i in $(seq 1 "$pairs"); do
  RAFARE_THREADS=2 build/bin/bench_train_step --batch 2 --steps 2 --iters 2 "$data" > "$tmp/cpp$i.txt"
  RAFARE_THREADS=2 LD_PRELOAD="$jemalloc" MALLOC_CONF=dirty_decay_ms:-1,muzzy_decay_ms:-1 \
    /usr/bin/python3 tools/bench_train_step.py --batch 2 --steps 2 --iters 2 --threads 2 "$data" > "$tmp/py$i.txt"
  awk -v pair="$i" 'FNR == NR { if ($1 ~ /^train_/) cpp[$1] = $2; next }
       $1 ~ /^pytorch_train_/ { m = substr($1, 9); if (m in cpp && cpp[m] > 0)
         printf "pair %d %s rafare %s s pytorch %s s ratio %.3f\n", pair, m, cpp[m], $2, $2 / cpp[m] }' \
    "$tmp/cpp$i.txt" "$tmp/py$i.txt" | tee -a "$tmp/ratios.txt"
done
/usr/bin/python3 - "$tmp/ratios.txt" <<'PY'
import collections, statistics, sys
r = collections.defaultdict(list)
for line in open(sys.argv[1]):
    f = line.split()
    r[f[2]].append(float(f[-1]))
for m, v in sorted(r.items()):
    v.sort()
    print(f"ratio {m} pytorch/rafare median {statistics.median(v):.2f}x (range {v[0]:.2f}-{v[-1]:.2f}, {len(v)} pairs)")
PY
