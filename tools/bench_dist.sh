#!/usr/bin/env bash
# Distributed training on this machine, side by side and interleaved (ABAB):
#   A: 1 process x 2 threads        B: 2 processes x 1 thread (train --nproc-per-node 2)
# at the same global batch, for the quick and the paper-size f_base, then the
# gradient allreduce times (bench_allreduce). Each pair gives the throughput
# ratio A's s/iter / B's s/iter (> 1: two processes are faster); the median and
# the range over pairs are printed. docs/benchmarks.md records the figures.
#   tools/bench_dist.sh [PAIRS_QUICK [PAIRS_PAPER]]     (default 5 5; needs datasets/embedded)
set -euo pipefail
cd "$(dirname "$0")/.."
bin=build/bin
pairs_quick=${1:-5}
pairs_paper=${2:-5}
data=datasets/embedded
[ -f "$data/dataset.yaml" ] || { echo "bench_dist: $data is missing (./tools/demo.sh or rafare make-dataset makes it)" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
echo "# distributed training, $(date -u +%Y-%m-%d), $(nproc) cores, OPENBLAS_CORETYPE=${OPENBLAS_CORETYPE:-unset}"

# Mean seconds per iteration of a work dir's training lines after the first $2.
sec_per_iter() {
  /usr/bin/python3 - "$1" "$2" <<'PY'
import json, sys
t = [json.loads(l)["time"] for l in open(sys.argv[1] + "/logs/metrics.jsonl") if '"kind":"train"' in l]
skip = int(sys.argv[2])
print(sum(t[skip:]) / len(t[skip:]))
PY
}

# bench NAME PAIRS SKIP ARGS...: ABAB pairs of the two layouts.
bench() {
  local name=$1 pairs=$2 skip=$3
  shift 3
  local ratios=()
  for i in $(seq 1 "$pairs"); do
    rm -rf "$tmp/a" "$tmp/b"
    "$bin/train" "$@" --work-dir "$tmp/a" --threads 2 >/dev/null 2>&1
    "$bin/train" "$@" --work-dir "$tmp/b" --threads 1 --nproc-per-node 2 --master-port $((29800 + i)) >/dev/null 2>&1
    local a b
    a=$(sec_per_iter "$tmp/a" "$skip")
    b=$(sec_per_iter "$tmp/b" "$skip")
    ratios+=("$(/usr/bin/python3 -c "print($a / $b)")")
    printf '%s pair %d: 1x2 threads %.3f s/iter, 2x1 processes %.3f s/iter, ratio %.3f\n' "$name" "$i" "$a" "$b" "${ratios[-1]}"
  done
  /usr/bin/python3 -c "
import statistics, sys
r = sorted(float(x) for x in sys.argv[2:])
print(f'{sys.argv[1]}: throughput ratio 2 processes / 1 process median {statistics.median(r):.3f} (range {r[0]:.3f} - {r[-1]:.3f}, {len(r)} pairs)')
" "$name" "${ratios[@]}"
}

common="data.root=$data train.fine.enabled=false train.normals.enabled=false train.val_period=0 train.checkpoint_period=0 train.log_period=1"
echo "## quick f_base (configs/quick.yaml), global batch 4, 2000 points, 25 iterations (first 5 skipped)"
bench quick "$pairs_quick" 5 --config configs/quick.yaml $common train.base.max_iters=25 train.base.batch_size=4
echo "## paper-size f_base (configs/base.yaml: 4 stacks, 512 px, 5000 points), global batch 2, 4 iterations (first skipped)"
bench paper "$pairs_paper" 1 --config configs/base.yaml $common train.base.max_iters=4 train.base.batch_size=2
echo "## gradient allreduce, Gloo on 127.0.0.1, 2 processes, float32 gradients of configs/base.yaml's networks"
"$bin/bench_allreduce" configs/base.yaml 2 10
