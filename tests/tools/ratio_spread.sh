#!/usr/bin/env bash
# tools/ratio_spread.py on results.csv files whose answers are
# known: a constant per-image ratio gives that ratio in every draw (sd 0);
# draws of the whole pool are the pooled ratio; the scaled rows scale it;
# bad input is refused by name with a non-zero exit.
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
tool="$root/tools/ratio_spread.py"
command -v python3 > /dev/null || { echo "ratio_spread: no python3, skipped"; exit 77; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAILED: $*"; exit 1; }
# write DIR N MODEL_CD... : N images, the mean shape's CD 2.0 for each
write() {
  local dir=$1; shift
  mkdir -p "$dir"
  echo "method,id,bin,yaw,success,cd_mm,mne_rad" > "$dir/results.csv"
  local i=0
  for cd in "$@"; do
    printf 'rafare,%06d,±5°,0,1,%s,0.05\nmean shape,%06d,±5°,0,1,2.0,0.06\n' $i "$cd" $i >> "$dir/results.csv"
    i=$((i + 1))
  done
  # a failed image is left out of both methods
  printf 'rafare,%06d,±5°,0,0,-,-\nmean shape,%06d,±5°,0,1,9.0,0.06\n' $i $i >> "$dir/results.csv"
}
write "$tmp/a" $(for i in $(seq 30); do echo 1.4; done)
write "$tmp/b" $(for i in $(seq 20); do echo 1.4; done)
out=$(python3 "$tool" "$tmp/a" "$tmp/b" --images 40 --draws 200 --pooled 0.77)
echo "$out"
grep -q '^50 images from 2 folder(s): rafare / mean shape 0.700x pooled$' <<< "$out" || fail "constant ratio: pooled line"
grep -q 'datasets of 40: sd 0.000, 5-95% 0.700-0.700, above 0.75x 0.000, all 6 at most 0.75x 1.00' <<< "$out" ||
  fail "constant ratio: every draw 0.700x"
grep -q 'scaled to 0.770x pooled: above 0.75x 1.000, all 6 at most 0.75x 0.00' <<< "$out" || fail "scaled row"
# half at 1.2, half at 1.8 (0.6x and 0.9x): a draw of all 20 is the pool, 0.750x, not above
write "$tmp/c" $(for i in $(seq 10); do echo 1.2 1.8; done)
out=$(python3 "$tool" "$tmp/c" --images 20 --draws 50 --pooled)
echo "$out"
grep -q 'datasets of 20: sd 0.000, 5-95% 0.750-0.750, above 0.75x 0.000' <<< "$out" || fail "whole-pool draws"
# ... and draws of 2 spread between 0.6 and 0.9
out=$(python3 "$tool" "$tmp/c" --images 2 --draws 2000 --pooled)
grep -q '5-95% 0.600-0.900' <<< "$out" || fail "two-image draws: $out"
# refusals
for args in "$tmp/none" "$tmp/c --images 21" "$tmp/c --images 0"; do
  if err=$(python3 "$tool" $args 2>&1); then fail "accepted: $args"; fi
  grep -q '^ratio_spread: ' <<< "$err" || fail "no clear error for $args: $err"
done
printf "id,cd_mm\n000000,1.0\n" > "$tmp/d.csv"; mkdir -p "$tmp/d"; mv "$tmp/d.csv" "$tmp/d/results.csv"
if err=$(python3 "$tool" "$tmp/d" 2>&1); then fail "accepted a results.csv without its columns"; fi
grep -q "expected columns" <<< "$err" || fail "columns: $err"
echo "ratio_spread: all checks passed"
