#!/usr/bin/env python3
"""The f_base training step of benchmarks/bench_train_step.cpp in PyTorch, with
the reference model of tools/reference/rafare_reference.py (same architecture:
4 stacks, 256 features, group norm 32, head 257-1024-512-256-128-1): filter +
query of all stacks, MSE averaged over stacks, backward, RMSprop(lr 1e-3)
step; 512x512 4-channel input, 5000 points per image.

    LD_PRELOAD=$(ls /usr/lib/x86_64-linux-gnu/libjemalloc.so.2) \\
    MALLOC_CONF=dirty_decay_ms:-1,muzzy_decay_ms:-1 \\
    /usr/bin/python3 tools/bench_train_step.py [--batch 1|2|both] [--steps N] \\
        [--iters K] [--threads T] [--profile] [DATASET]

(tools/bench.sh runs it so, beside the C++ program.) --batch none runs only the
loop. KNOWN ISSUE (open): in a process that has loaded dataset items, every torch
op of the step runs 4-8x slower (RMSprop's step 150x), with or without workers;
so pytorch_train_loop_b2 is not yet a fair baseline. Prints the C++ metric
names with a pytorch_ prefix: pytorch_train_step_b<B> (best of N after one
warm-up), pytorch_peak_rss_b<B>, pytorch_peak_rss and, with DATASET,
pytorch_train_loop_b2: a torch DataLoader (2 workers, batch 2, shuffled, drop
last) over the train split, reading the files rafare's PairDataset reads
(image.png, parsing.png, normal_front.png, normal_back.png with PIL,
sdf_samples.npy, meta.json) and building the same fields (4-channel input,
image, mask, labels, normals, 5000 points drawn with replacement).
"""
import argparse
import json
import os
import statistics
import sys
import time

import numpy as np
import torch
import torch.nn as nn

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "reference"))
import rafare_reference as ref  # noqa: E402

RES = 512
POINTS = 5000
LR = 1e-3

# The paper's f_base (rafare's BaseSdfNetOptions defaults).
CONFIG = {
    "kind": "base", "in_channels": 4, "num_stacks": 4, "hg_depth": 2, "stem_channels": 64,
    "mid_channels": 128, "features": 256, "hourglass_dim": 256, "norm": "group", "norm_groups": 32,
    "filter_channels": [257, 1024, 512, 256, 128, 1], "res_layers": [2, 3, 4], "last_op": "none",
    "head_names": "filters", "input_size": 512, "z_size": 200.0,
}

# rafare/core/labels.h: face labels and the semantic group of each label.
FACE = np.array([0, 1, 1, 1, 1, 1, 1, 1, 0, 0, 1, 1, 1, 0, 0, 0, 0, 0, 0], dtype=bool)
GROUP = np.array([8, 4, 0, 4, 2, 2, 3, 3, 6, 6, 5, 1, 1, 7, 7, 6, 6, 6, 8], dtype=np.float32)


def peak_rss_mib():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    return 0.0


def reset_peak_rss():
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def make_net():
    torch.manual_seed(1)
    net = ref.Net(CONFIG)
    # The released init (rafare/nn/init_weights.h): conv/linear N(0, 0.02), bias 0; norms 1/0.
    for m in net.modules():
        if isinstance(m, (nn.Conv1d, nn.Conv2d, nn.Linear)):
            nn.init.normal_(m.weight, 0.0, 0.02)
            if m.bias is not None:
                nn.init.zeros_(m.bias)
        elif isinstance(m, (nn.GroupNorm, nn.BatchNorm2d)):
            nn.init.ones_(m.weight)
            nn.init.zeros_(m.bias)
    net.train()
    return net


def make_inputs(batch, seed):
    g = torch.Generator().manual_seed(seed)
    images = torch.rand(batch, 4, RES, RES, generator=g) * 2 - 1
    points = torch.rand(batch, POINTS, 3, generator=g) * 2 - 1
    calib = torch.diag(torch.tensor([1.0, -1.0, 1.0, 1.0])).unsqueeze(0).repeat(batch, 1, 1)
    target = torch.randn(batch, POINTS, generator=g) * 0.05
    return images, points, calib, target


def stacked_mse(preds, target):
    # preds [S, B, N]: the mean over stacks of each stack's MSE (rafare::models::stacked_mse).
    return sum(((p - target) ** 2).mean() for p in preds) / len(preds)


def train_step(net, opt, images, points, calib, target):
    preds = net(images, points, calib)
    loss = stacked_mse(preds, target)
    opt.zero_grad()
    loss.backward()
    opt.step()
    return loss.item()


def query(net, feats, points, calib):
    # The query half of rafare_reference.Net.forward, on given feature maps.
    pts = points.transpose(1, 2)
    xyz = torch.baddbmm(calib[:, :3, 3:4], calib[:, :3, :3], pts)
    xy, z = xyz[:, :2], xyz[:, 2:3]
    inside = ((xy[:, 0] >= -1) & (xy[:, 0] <= 1) & (xy[:, 1] >= -1) & (xy[:, 1] <= 1)).float()
    grid = xy.transpose(1, 2).unsqueeze(2)
    out = []
    for f in feats:
        s = torch.nn.functional.grid_sample(f, grid, mode="bilinear", padding_mode="zeros", align_corners=True)[..., 0]
        out.append(net.head(torch.cat([s, z * net.depth_scale], 1))[:, 0] * inside)
    return out


def profile_step(net, opt, images, points, calib, target, batch):
    t = time.perf_counter()
    opt.zero_grad()
    feats = net.backbone(images)
    filter_fwd = time.perf_counter() - t
    t = time.perf_counter()
    leaves = [f.detach().requires_grad_(True) for f in feats]
    loss = stacked_mse(query(net, leaves, points, calib), target)
    query_fwd = time.perf_counter() - t
    t = time.perf_counter()
    loss.backward()
    query_bwd = time.perf_counter() - t
    t = time.perf_counter()
    torch.autograd.backward(feats, [l.grad for l in leaves])
    filter_bwd = time.perf_counter() - t
    t = time.perf_counter()
    opt.step()
    step = time.perf_counter() - t
    total = filter_fwd + query_fwd + query_bwd + filter_bwd + step
    print("pytorch_profile_b%d filter_fwd %.3f s, query_fwd %.3f s, query_bwd %.3f s, filter_bwd %.3f s, "
          "optimizer %.3f s (sum %.3f s)" % (batch, filter_fwd, query_fwd, query_bwd, filter_bwd, step, total))


def read_png(path, channels):
    from PIL import Image
    with Image.open(path) as im:
        a = np.asarray(im)
    if a.shape[:2] != (RES, RES) or (a.ndim == 3 and a.shape[2] < channels):
        raise ValueError("%s: shape %s" % (path, a.shape))
    return a[..., :channels] if a.ndim == 3 else a


def decode_normals(a):
    n = a.astype(np.float32) / 127.5 - 1.0
    n[(a == 0).all(axis=2)] = 0.0
    return torch.from_numpy(np.ascontiguousarray(n.transpose(2, 0, 1)))


class PairDataset(torch.utils.data.Dataset):
    """rafare's PairDataset without augmentation (its default)."""

    def __init__(self, root, split="train", seed=0):
        with open(os.path.join(root, "splits", split + ".txt")) as f:
            self.ids = [l.strip() for l in f if l.strip()]
        self.dirs = [os.path.join(root, "samples", i) for i in self.ids]
        self.seed = seed
        self.epoch = 0

    def __len__(self):
        return len(self.ids)

    def __getitem__(self, i):
        d = self.dirs[i]
        rgb = read_png(os.path.join(d, "image.png"), 3)
        labels = read_png(os.path.join(d, "parsing.png"), 1).astype(np.int64)
        nf = read_png(os.path.join(d, "normal_front.png"), 3)
        nb = read_png(os.path.join(d, "normal_back.png"), 3)
        rows = np.load(os.path.join(d, "sdf_samples.npy"))
        with open(os.path.join(d, "meta.json")) as f:
            json.load(f)
        mask = FACE[labels].astype(np.float32)
        image = rgb.astype(np.float32).transpose(2, 0, 1) / 127.5 - 1.0
        inp = np.empty((4, RES, RES), np.float32)
        inp[:3] = image * mask
        inp[3] = mask * GROUP[labels] * (20.0 / 255.0)
        rng = np.random.default_rng([self.seed, i, self.epoch, 0])
        pick = rows[rng.integers(0, rows.shape[0], POINTS)]
        return {
            "input": torch.from_numpy(inp),
            "image": torch.from_numpy(np.ascontiguousarray(image)),
            "mask": torch.from_numpy(mask[None]),
            "parsing": torch.from_numpy(labels),
            "points": torch.from_numpy(np.ascontiguousarray(pick[:, :3])),
            "sdf": torch.from_numpy(np.ascontiguousarray(pick[:, 3])),
            "sdf_box": torch.from_numpy(np.ascontiguousarray(pick[:, 4])),
            "normal_front": decode_normals(nf),
            "normal_back": decode_normals(nb),
            "calib": torch.diag(torch.tensor([1.0, -1.0, 1.0, 1.0])),
            "augmentation": torch.eye(4),
            "index": i,
        }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--batch", default="both", choices=["1", "2", "both", "none"],
                    help="the step phases to run; none: only the loop (DATASET)")
    ap.add_argument("--steps", type=int, default=3)
    ap.add_argument("--iters", type=int, default=3)
    ap.add_argument("--threads", type=int, default=int(os.environ.get("RAFARE_THREADS", "2")))
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--verbose", action="store_true", help="print every step's time")
    ap.add_argument("dataset", nargs="?")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    print("pytorch %s, threads %d, OPENBLAS_CORETYPE=%s, MALLOC_CONF=%s, LD_PRELOAD=%s" % (
        torch.__version__, torch.get_num_threads(), os.environ.get("OPENBLAS_CORETYPE", "unset"),
        os.environ.get("MALLOC_CONF", "unset"), os.environ.get("LD_PRELOAD", "unset")))
    batches = {"both": [1, 2], "none": [], "1": [1], "2": [2]}[args.batch]

    peak = 0.0
    for b in batches:
        net = make_net()
        opt = torch.optim.RMSprop(net.parameters(), lr=LR)
        inputs = make_inputs(b, 7)
        reset = reset_peak_rss()
        train_step(net, opt, *inputs)  # warm-up
        times = []
        for _ in range(args.steps):
            t0 = time.perf_counter()
            train_step(net, opt, *inputs)
            times.append(time.perf_counter() - t0)
            if args.verbose:
                print("  step %.3f s" % times[-1], flush=True)
        rss = peak_rss_mib()
        peak = max(peak, rss)
        print("pytorch_train_step_b%d %.3f s (median %.3f s, %d steps after 1 warm-up)" % (
            b, min(times), statistics.median(times), args.steps))
        print("pytorch_peak_rss_b%d %.0f MiB%s" % (b, rss, "" if reset else " (VmHWM not resettable)"))
        if args.profile:
            profile_step(net, opt, *inputs, b)
        sys.stdout.flush()
        del net, opt
    if batches:
        print("pytorch_peak_rss %.0f MiB" % peak)
        sys.stdout.flush()

    if args.dataset:
        ds = PairDataset(args.dataset)
        loader = torch.utils.data.DataLoader(ds, batch_size=2, shuffle=True, num_workers=2, drop_last=True,
                                             generator=torch.Generator().manual_seed(0))
        net = make_net()
        opt = torch.optim.RMSprop(net.parameters(), lr=LR)
        state = {"it": iter(loader)}

        def next_batch():
            try:
                return next(state["it"])
            except StopIteration:
                ds.epoch += 1
                state["it"] = iter(loader)
                return next(state["it"])

        reset_peak_rss()
        b = next_batch()  # warm-up (starts the workers)
        train_step(net, opt, b["input"], b["points"], b["calib"], b["sdf"])
        t0 = time.perf_counter()
        for _ in range(args.iters):
            b = next_batch()
            train_step(net, opt, b["input"], b["points"], b["calib"], b["sdf"])
        per_iter = (time.perf_counter() - t0) / args.iters
        print("pytorch_train_loop_b2 %.3f s/iter (%d iterations after 1 warm-up, %s train split, %d samples, "
              "2 workers)" % (per_iter, args.iters, args.dataset, len(ds)))
        print("pytorch_peak_rss_loop %.0f MiB (main process)" % peak_rss_mib())
    return 0


if __name__ == "__main__":
    sys.exit(main())
