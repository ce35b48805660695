#!/usr/bin/env bash
# Peak memory of a paper-size normals-stage checkpoint (configs/base.yaml:
# two pix2pixHD LocalEnhancers at 512 px with their discriminators and Adam
# states, about 4.5 GB): written by one training iteration, read back by
# `train --resume` and by `rafare export`. Prints each program's maximum
# resident set size and wall time (GNU time) beside the checkpoint's size.
# Needs about 11 GB of memory and 10 GB of disk; takes about 4 minutes on 2
# cores. RAFARE_BIN=DIR takes train and rafare from DIR instead of build/bin
# (an older build, side by side on the same checkpoint: give the same
# WORK_DIR and the checkpoint is made once).
#
# Usage: [RAFARE_BIN=DIR] tools/bench_checkpoint_memory.sh [WORK_DIR]   (default: a temporary folder, removed)
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${RAFARE_BIN:-build/bin}"
[[ -x $bin/train && -x $bin/rafare ]] || { echo "bench_checkpoint_memory.sh: build first ($bin)" >&2; exit 2; }
[[ -x /usr/bin/time ]] || { echo "bench_checkpoint_memory.sh: needs GNU time (/usr/bin/time, Debian package time)" >&2; exit 2; }
if [[ $# -gt 0 ]]; then work="$1"; mkdir -p "$work"; else work="$(mktemp -d /tmp/rafare_ckmem.XXXXXX)"; trap 'rm -rf "$work"' EXIT; fi

[[ -f $work/ds/dataset.yaml ]] ||
  "$bin/rafare" make-dataset --out "$work/ds" --count 3 --resolution 512 --grid 32 --band 0.08 --points 1000 \
    --subdivision 0 --overwrite >/dev/null 2>&1
args=(--config configs/base.yaml --work-dir "$work/run" "data.root=$work/ds" data.num_workers=0
      train.base.enabled=false train.fine.enabled=false train.normals.max_iters=1 train.val_period=0)
peak() { grep "Maximum resident" "$1" | awk '{printf "%.2f", $6 / 1024 / 1024}'; }  # GiB
wall() { grep "Elapsed (wall clock)" "$1" | awk '{n = split($NF, t, ":"); s = 0; for (i = 1; i <= n; i++) s = s * 60 + t[i]; printf "%.1f", s}'; }
if ! ls "$work"/run/checkpoints/*.pt >/dev/null 2>&1; then
  /usr/bin/time -v "$bin/train" "${args[@]}" >"$work/train.log" 2>&1
fi
/usr/bin/time -v "$bin/train" "${args[@]}" --resume >"$work/resume.log" 2>&1
rm -rf "$work/bundle"
/usr/bin/time -v "$bin/rafare" export --checkpoint "$work/run" --out "$work/bundle" >"$work/export.log" 2>&1
ck=$(ls "$work"/run/checkpoints/*.pt)
size=$(stat -c %s "$ck" | awk '{printf "%.2f", $1 / 1024 / 1024 / 1024}')
echo "checkpoint $(basename "$ck"): $size GiB"
grep "first iteration" "$work/train.log" | sed 's/^/  /'
printf '  %-34s %6s GiB peak resident %7s s\n' "train (1 iteration + its checkpoint)" "$(peak "$work/train.log")" \
  "$(wall "$work/train.log")" "train --resume (load only)" "$(peak "$work/resume.log")" "$(wall "$work/resume.log")" \
  "rafare export" "$(peak "$work/export.log")" "$(wall "$work/export.log")"
