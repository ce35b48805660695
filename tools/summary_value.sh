#!/usr/bin/env bash
# One cell of a `rafare evaluate` summary.csv, found by its row's method (the
# first column) and its column's name, printed as written (CD and MNE to 6
# decimals; "-" where a bin has no successful image):
#   tools/summary_value.sh experiments/demo/eval/summary.csv "rafare" "all CD/mm"
# Exits 1, naming the file and what it lacks, when the file, the row or the
# column is not there. demo.sh and ablation.sh read their figures through it.
set -euo pipefail
if [ $# -ne 3 ]; then
  echo "usage: tools/summary_value.sh SUMMARY_CSV METHOD COLUMN" >&2
  exit 2
fi
file=$1 method=$2 column=$3
[ -f "$file" ] || { echo "summary_value: $file does not exist (expected a summary.csv of rafare evaluate)" >&2; exit 1; }
awk -F, -v file="$file" -v method="$method" -v column="$column" '
  NR == 1 {
    for (i = 1; i <= NF; i++) if ($i == column) col = i
    if (!col) { printf "summary_value: %s has no column \"%s\" (its columns: %s)\n", file, column, $0 > "/dev/stderr"; bad = 1; exit }
    next
  }
  $1 == method { print $col; found = 1; exit }
  END {
    if (bad) exit 1
    if (!found) { printf "summary_value: %s has no row for method \"%s\"\n", file, method > "/dev/stderr"; exit 1 }
  }' "$file"
