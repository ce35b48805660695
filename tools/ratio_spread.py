#!/usr/bin/env python3
"""How much a dataset's CD ratio to the mean shape varies with its draw of images.

Pools the images of `rafare evaluate` folders (each folder's results.csv, the
rows of METHOD and of the mean shape that succeeded for the same id), then
draws N images at a time without replacement and reports the ratio
sum(CD of METHOD) / sum(CD of the mean shape) over the draws: its spread, and
the chance that a dataset of N images is above TARGET. The same with the
method's CD scaled so that the pool's ratio is each of --pooled (a model
uniformly better or worse by that factor: an assumption, not a measurement),
and the chance that K such datasets are all at most TARGET.

  python3 tools/ratio_spread.py EVAL_DIR... [--images 40] [--target 0.75] [--datasets 6]

Standard library only. The draws are seeded (--seed), so the output repeats.
"""
import argparse
import csv
import os
import random
import signal
import sys


def load(folder, method):
    path = os.path.join(folder, "results.csv")
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as e:
        sys.exit(f"ratio_spread: {path}: {e.strerror}")
    need = {"method", "id", "success", "cd_mm"}
    if rows and not need <= rows[0].keys():
        sys.exit(f"ratio_spread: {path}: expected columns {sorted(need)}, got {sorted(rows[0].keys())}")
    cd = {m: {} for m in (method, "mean shape")}
    for r in rows:
        if r["success"] == "1" and r["method"] in cd:
            cd[r["method"]][r["id"]] = float(r["cd_mm"])
    ids = sorted(cd[method].keys() & cd["mean shape"].keys())
    if not ids:
        sys.exit(f"ratio_spread: {path}: no id with a successful '{method}' and 'mean shape' row")
    return [(cd[method][i], cd["mean shape"][i]) for i in ids]


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("folders", nargs="+", metavar="EVAL_DIR")
    p.add_argument("--method", default="rafare")
    p.add_argument("--images", type=int, default=40, help="images per drawn dataset (default 40)")
    p.add_argument("--target", type=float, default=0.75)
    p.add_argument("--datasets", type=int, default=6, help="K datasets that must all hold the target (default 6)")
    p.add_argument("--pooled", type=float, nargs="*", default=[0.69, 0.67, 0.65])
    p.add_argument("--draws", type=int, default=20000)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    pairs = [x for f in a.folders for x in load(f, a.method)]
    if not 1 <= a.images <= len(pairs):
        sys.exit(f"ratio_spread: --images {a.images} (expected 1..{len(pairs)}, the pooled images)")
    pooled = sum(m for m, _ in pairs) / sum(b for _, b in pairs)

    # A draw's ratio counts as above TARGET by more than rounding: a draw of
    # the whole pool is the pooled ratio whatever order its sums take.
    def above_target(values):
        return sum(x > a.target + 1e-9 for x in values) / len(values)

    def draws(scale):
        rng = random.Random(a.seed)
        out = []
        for _ in range(a.draws):
            k = rng.sample(pairs, a.images)
            out.append(scale * sum(m for m, _ in k) / sum(b for _, b in k))
        return sorted(out)

    r = draws(1.0)
    mean = sum(r) / len(r)
    sd = (sum((x - mean) ** 2 for x in r) / len(r)) ** 0.5
    above = above_target(r)
    print(f"{len(pairs)} images from {len(a.folders)} folder(s): {a.method} / mean shape {pooled:.3f}x pooled")
    print(f"datasets of {a.images}: sd {sd:.3f}, 5-95% {r[len(r) // 20]:.3f}-{r[len(r) * 19 // 20]:.3f}, "
          f"above {a.target}x {above:.3f}, all {a.datasets} at most {a.target}x {(1 - above) ** a.datasets:.2f}")
    for q in a.pooled:
        s = draws(q / pooled)
        above = above_target(s)
        print(f"  scaled to {q:.3f}x pooled: above {a.target}x {above:.3f}, "
              f"all {a.datasets} at most {a.target}x {(1 - above) ** a.datasets:.2f}")


if __name__ == "__main__":
    signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # `| head` ends the output quietly
    main()
