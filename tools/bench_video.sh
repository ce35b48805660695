#!/usr/bin/env bash
# `rafare reconstruct --video` speed: a synthetic clip (make-clip, 48 frames of
# 320 x 256 with a 224 px head), reconstructed with a bundle and a parsing
# network at 256^3, all three levels. Prints frames per second and how much
# of the per-frame work (tracking + reconstruction, from poses.csv) the
# pipeline hides: sum of per-frame seconds / wall seconds (1.0 = none; the
# rendering, mesh writing and video encoding run beside the networks).
#   tools/bench_video.sh BUNDLE PARSER [RESOLUTION]
#   e.g. tools/bench_video.sh experiments/demo/bundle experiments/parser
set -euo pipefail
cd "$(dirname "$0")/.."
bin=build/bin
bundle="${1:?usage: tools/bench_video.sh BUNDLE PARSER [RESOLUTION]}"
parser="${2:?usage: tools/bench_video.sh BUNDLE PARSER [RESOLUTION]}"
res="${3:-256}"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$bin/rafare" make-clip --out "$tmp/clip" --frames 48 --width 320 --height 256 --head-pixels 224 --drift 32 --seed 3
start=$(date +%s.%N)
"$bin/rafare" reconstruct --model "$bundle" --parser "$parser" --video "$tmp/clip/clip.mp4" --resolution "$res" \
  --out "$tmp/out" 2>&1 | grep -v "^reconstruct --video"
end=$(date +%s.%N)
awk -F, -v wall="$(echo "$end - $start" | bc)" 'NR > 1 && $3 == "ok" { n++; t += $11; r += $12 }
  END { printf "bench_video: %d frames in %.1f s wall (%.2f frames/s, program start included); per frame: tracking %.3f s, reconstruction %.3f s; their sum / wall = %.2f\n", n, wall, n / wall, t / n, r / n, (t + r) / wall }' "$tmp/out/poses.csv"
echo "bench_video: OPENBLAS_CORETYPE=${OPENBLAS_CORETYPE:-unset}, $(nproc) cores"
