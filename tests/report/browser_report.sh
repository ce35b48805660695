#!/usr/bin/env bash
# ctest report.browser: `rafare evaluate` of a small embedded split, two
# prediction folders (ground-truth copies with one image missing; the same
# meshes with a ripple) and the mean shape, then its report.html opened in
# headless Chromium (check_report.py: rows, sorting, a 3D viewer that draws,
# no console error). Where the build has `train`, two tiny runs (another
# learning rate) and `rafare report` comparing them, checked the same way.
# Exit 77 (skipped) without Chromium or Python.
#   tests/report/browser_report.sh BIN_DIR [--keep DIR]
set -euo pipefail
bin=${1:?usage: browser_report.sh BIN_DIR [--keep DIR]}
keep=""
[[ "${2:-}" == "--keep" ]] && keep=${3:?--keep needs a folder}
here=$(cd "$(dirname "$0")" && pwd)
command -v chromium >/dev/null || { echo "browser_report: no chromium (tools/setup.sh installs it); skipped"; exit 77; }
command -v python3 >/dev/null || { echo "browser_report: no python3; skipped"; exit 77; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$bin/rafare" make-dataset --out "$tmp/ds" --count 4 --resolution 64 --grid 64 --points 1000 --seed 3 --jobs 2 >/dev/null
printf '000000\n000001\n000002\n000003\n' > "$tmp/ds/splits/all.txt"
mkdir -p "$tmp/exact" "$tmp/ripple"
for i in 0 1 2 3; do
  mesh="$tmp/ds/samples/00000$i/mesh.obj"
  [[ $i != 2 ]] && cp "$mesh" "$tmp/exact/00000$i.obj"
  awk '$1 == "v" { $4 = $4 + 0.01 * sin(40 * $2) * cos(40 * $3) } { print }' "$mesh" > "$tmp/ripple/00000$i.obj"
done
"$bin/rafare" evaluate --dataset "$tmp/ds" --split all --pred "$tmp/exact" --pred "$tmp/ripple" \
  --out "$tmp/eval" > "$tmp/evaluate.log" 2>&1 || { cat "$tmp/evaluate.log"; exit 1; }
status=0
python3 "$here/check_report.py" "$tmp/eval/report.html" --results "$tmp/eval/results.csv" \
  --screenshot "$tmp/eval/viewer.png" || status=$?
if [[ -x "$bin/train" ]]; then
  for lr in 0.001 0.0003; do
    "$bin/train" --config "$here/../../configs/quick.yaml" --work-dir "$tmp/runs/lr$lr" data.root="$tmp/ds" \
      data.resolution=64 data.num_workers=0 data.train_split=all data.val_split=all model.normals.resolution=64 \
      train.base.batch_size=2 train.fine.batch_size=2 train.base.max_iters=6 train.fine.max_iters=4 \
      train.normals.enabled=false train.log_period=2 train.val_period=3 train.base.lr=$lr \
      > "$tmp/train_$lr.log" 2>&1 || { cat "$tmp/train_$lr.log"; exit 1; }
  done
  [[ -f "$tmp/runs/lr0.001/report.html" ]] || { echo "browser_report: train wrote no report.html"; exit 1; }
  "$bin/rafare" report --work-dir "$tmp/runs/lr0.001" --work-dir "$tmp/runs/lr0.0003" --out "$tmp/runs/compare.html"
  python3 "$here/check_report.py" "$tmp/runs/compare.html" --runs 2 --screenshot "$tmp/runs/viewer.png" || status=$?
  python3 "$here/check_report.py" "$tmp/runs/lr0.001/report.html" --runs 1 || status=$?
fi
if [[ -n "$keep" ]]; then
  rm -rf "$keep" && mkdir -p "$keep" && cp -r "$tmp/eval" "$keep/eval"
  [[ -d "$tmp/runs" ]] && cp -r "$tmp/runs" "$keep/runs"
  echo "browser_report: kept $keep"
fi
exit $status
