#!/usr/bin/env bash
# Kill -9 chaos: a small staged run (base -> fine -> normals, 2 loader
# workers, deterministic kernels) is killed with SIGKILL again and again and
# resumed with `train --resume` each time; at the end its final checkpoint
# must hold the same weights, bit for bit, as an uninterrupted run's, and
# logs/metrics.jsonl each iteration once, in order.
#
# Kills rotate over four moments:
#   step        a random time (0.3-2.5 s) after the process started, mostly inside a step
#   checkpoint  as soon as a checkpoint's temporary file appears (mid-write)
#   validation  0-0.4 s after a checkpoint of a validation iteration is in place
#               (the trainer checkpoints, then validates and writes val meshes)
#   stage       as soon as train.log announces the next stage (a stage switch)
# A trigger that does not come within 60 s is a failure.
#
# Usage: tools/chaos_train.sh [--kills N] [--seed S] [--keep DIR] [--bin DIR]
#   --kills N   kills to survive (default 20)
#   --seed S    seed of the kill times (default 1)
#   --keep DIR  work folder to keep (default: a temporary one, removed)
#   --bin DIR   the built programs (default build/bin)
# Needs /usr/bin/python3 with torch (python3-torch) to compare checkpoints
# (exit 77 without it, which ctest reports as skipped).
# Prints one line per kill and a summary; exits 0 only if every resume worked
# and the weights are identical.
set -euo pipefail
cd "$(dirname "$0")/.."

kills=20 seed=1 keep="" bin="build/bin"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --kills) kills="$2"; shift 2 ;;
    --seed) seed="$2"; shift 2 ;;
    --keep) keep="$2"; shift 2 ;;
    --bin) bin="$2"; shift 2 ;;
    -h|--help) sed -n '2,23p' "$0"; exit 0 ;;
    *) echo "chaos_train.sh: unknown argument '$1' (expected --kills, --seed, --keep, --bin)" >&2; exit 2 ;;
  esac
done
[[ "$kills" =~ ^[0-9]+$ ]] || { echo "chaos_train.sh: --kills '$kills' is not a count" >&2; exit 2; }
[[ -x "$bin/train" && -x "$bin/rafare" ]] || { echo "chaos_train.sh: no train and rafare in '$bin' (build first)" >&2; exit 2; }
[[ -x /usr/bin/python3 ]] && /usr/bin/python3 -c 'import torch' 2>/dev/null ||
  { echo "chaos_train.sh: /usr/bin/python3 cannot import torch (python3-torch), needed to compare checkpoints" >&2; exit 77; }

if [[ -n "$keep" ]]; then
  mkdir -p "$keep"
  work="$(cd "$keep" && pwd)"
else
  work="$(mktemp -d /tmp/rafare_chaos.XXXXXX)"
  trap 'rm -rf "$work"' EXIT
fi
bin="$(cd "$bin" && pwd)"
RANDOM=$seed

"$bin/rafare" make-dataset --out "$work/ds" --count 8 --resolution 64 --grid 32 --band 0.08 --points 1500 \
  --seed 7 --subdivision 0 --overwrite >/dev/null 2>&1 || { echo "chaos_train.sh: make-dataset failed" >&2; exit 1; }

args=(--config configs/quick.yaml "data.root=$work/ds" data.resolution=64 data.num_workers=2
      model.normals.resolution=64 train.base.max_iters=60 train.fine.max_iters=40 train.normals.max_iters=100
      train.normals.niter=25
      train.base.batch_size=2 train.fine.batch_size=2 train.checkpoint_period=5 train.val_period=10
      train.keep_checkpoints=0 train.log_period=1 runtime.deterministic=true)
total=200

t0=$(date +%s)
"$bin/train" "${args[@]}" --work-dir "$work/straight" >"$work/straight.log" 2>&1 ||
  { echo "chaos_train.sh: the uninterrupted run failed:"; tail -20 "$work/straight.log"; exit 1; }
straight_s=$(( $(date +%s) - t0 ))

run="$work/chaos"
moments=(step checkpoint validation stage)
done_kills=0 resumes=0
declare -A hit=()
resume_flag=()
count() { ls "$run/checkpoints" 2>/dev/null | grep -cE "$1" || true; }
while (( done_kills < kills )); do
  moment=${moments[$(( done_kills % 4 ))]}
  # No stage switch is left once the run is in its last stage: kill in a step.
  [[ $moment == stage ]] && [[ -f "$run/checkpoints/last" ]] && grep -q '_normals\.pt' "$run/checkpoints/last" && moment=step
  start_ckpts=$(count '\.pt$')
  start_vals=$(count '^ckpt_[0-9]{9}0_.*\.pt$')  # validation iterations: multiples of 10
  start_done=$(grep -c "stage '[a-z]*' done" "$run/logs/train.log" 2>/dev/null || true)
  "$bin/train" "${args[@]}" --work-dir "$run" "${resume_flag[@]}" >>"$run.log" 2>&1 &
  pid=$!
  fired=""
  deadline=$(( $(date +%s) + 60 ))
  case $moment in
    step)
      sleep "$(( RANDOM % 3 )).$(( RANDOM % 10 ))"
      fired="after a random delay" ;;
    checkpoint)
      while kill -0 $pid 2>/dev/null && (( $(date +%s) < deadline )); do
        if compgen -G "$run/checkpoints/*.pt.tmp.$pid.*" >/dev/null; then fired="mid-write"; break; fi
        sleep 0.002
      done ;;
    validation)
      while kill -0 $pid 2>/dev/null && (( $(date +%s) < deadline )); do
        if (( $(count '^ckpt_[0-9]{9}0_.*\.pt$') > start_vals )); then
          sleep "0.$(( RANDOM % 4 ))"; fired="0-0.3 s after a validation iteration's checkpoint"; break
        fi
        sleep 0.01
      done ;;
    stage)
      while kill -0 $pid 2>/dev/null && (( $(date +%s) < deadline )); do
        if (( $(grep -c "stage '[a-z]*' done" "$run/logs/train.log" 2>/dev/null || true) > start_done )); then
          fired="as a stage ends, before the next one starts"; break
        fi
        sleep 0.005
      done ;;
  esac
  if ! kill -0 $pid 2>/dev/null; then
    if wait $pid; then echo "chaos_train.sh: the run finished after $done_kills kills, before the next '$moment' moment (make the run longer)"; exit 1; fi
    echo "chaos_train.sh: the run failed on its own (not killed):"; tail -20 "$run.log"; exit 1
  fi
  if [[ -z "$fired" ]]; then
    echo "chaos_train.sh: no '$moment' moment within 60 s; the process's threads:"
    command -v gdb >/dev/null && gdb -p $pid -batch -ex 'thread apply all bt' 2>&1 | grep -E '^(#|Thread)' | head -80
    tail -5 "$run.log"; kill -9 $pid; exit 1
  fi
  kill -9 $pid
  wait $pid 2>/dev/null || true
  done_kills=$(( done_kills + 1 ))
  hit[$moment]=$(( ${hit[$moment]:-0} + 1 ))
  last="none"; [[ -f "$run/checkpoints/last" ]] && last=$(cat "$run/checkpoints/last")
  iters=$(grep -c '"kind":"train"' "$run/logs/metrics.jsonl" 2>/dev/null || true)
  printf 'kill %2d  %-10s %-50s last=%s  logged=%s\n' "$done_kills" "$moment" "($fired)" "$last" "$iters"
  if [[ -f "$run/checkpoints/last" ]]; then
    resume_flag=(--resume)
    resumes=$(( resumes + 1 ))
  else  # killed before its first checkpoint: start again, as a user would
    rm -rf "$run"
  fi
done
# The last process: run to the end.
"$bin/train" "${args[@]}" --work-dir "$run" "${resume_flag[@]}" >>"$run.log" 2>&1 ||
  { echo "chaos_train.sh: the final resume failed:"; tail -20 "$run.log"; exit 1; }

final=$(cat "$run/checkpoints/last")
[[ "$final" == "$(cat "$work/straight/checkpoints/last")" ]] ||
  { echo "chaos_train.sh: final checkpoints differ in name: $final"; exit 1; }
verdict=$(/usr/bin/python3 - "$work/straight/checkpoints/$final" "$run/checkpoints/$final" "$run/logs/metrics.jsonl" "$total" <<'PY'
import json, sys, torch
a = torch.load(sys.argv[1])["modules"]
b = torch.load(sys.argv[2])["modules"]
bad = [f"{m}.{k}" for m in a for k in a[m] if not torch.equal(a[m][k], b[m][k])]
n = sum(t.numel() for m in a for t in a[m].values())
iters = [json.loads(l)["iter"] for l in open(sys.argv[3]) if '"kind":"train"' in l]
once = iters == list(range(1, int(sys.argv[4]) + 1))
print(f"{'identical' if not bad and a.keys() == b.keys() else 'DIFFERENT (' + ', '.join(bad[:5]) + ')'} "
      f"({len(a)} modules, {n} weights); metrics.jsonl {'holds each iteration once, in order' if once else 'is WRONG: ' + str(len(iters)) + ' train lines'}")
sys.exit(0 if not bad and once else 1)
PY
) && ok=1 || ok=0
summary=""
for m in "${moments[@]}"; do summary+=" $m ${hit[$m]:-0},"; done
echo "chaos: $done_kills kills (${summary%,} ), $resumes resumes; final weights $verdict; uninterrupted run ${straight_s} s"
(( ok == 1 ))
