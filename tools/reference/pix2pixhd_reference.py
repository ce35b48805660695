#!/usr/bin/env python3
"""Independent PyTorch reference of pix2pixHD's networks for rafare's parity tests.

Written from ../shared/reference/FACTS.md section 3 (pix2pixHD) and section 1
(f_norm), not from the C++ code: GlobalGenerator, LocalEnhancer (one enhancer)
and the MultiscaleDiscriminator with intermediate features, with pix2pixHD's
state-dict names (model.N, model1_1.N, model1_2.N, scale{i}_layer{j}.N).

Usage: pix2pixhd_reference.py CASE.pt
CASE.pt is a torch.load-able dict written by the C++ test (torch::pickle_save):
  kind    "global" | "local" | "multiscale_d"
  config  dict of ints (see build())
  state   dict name -> tensor (the C++ module's state dict)
  input   tensor [B, C, H, W]
  outputs list of tensors (the generator's output, or every feature of every
          scale, scale-major, for the discriminator)
Loads the state dict strictly (the key sets must match), runs, prints
  max_rel_diff=<max over outputs of max|ours - theirs| / max|theirs|>
and exits 0; exits 2 on a key or shape mismatch.
"""
import sys

import torch
import torch.nn as nn


def norm(c):
    # instance norm without affine parameters or running statistics
    return nn.InstanceNorm2d(c, affine=False, track_running_stats=False)


class ResBlock(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.conv_block = nn.Sequential(
            nn.ReflectionPad2d(1), nn.Conv2d(c, c, 3), norm(c), nn.ReLU(),
            nn.ReflectionPad2d(1), nn.Conv2d(c, c, 3), norm(c))

    def forward(self, x):
        return x + self.conv_block(x)


def global_layers(cin, cout, ngf, n_down, n_blocks):
    layers = [nn.ReflectionPad2d(3), nn.Conv2d(cin, ngf, 7), norm(ngf), nn.ReLU()]
    width = ngf
    for _ in range(n_down):
        layers += [nn.Conv2d(width, width * 2, 3, stride=2, padding=1), norm(width * 2), nn.ReLU()]
        width *= 2
    layers += [ResBlock(width) for _ in range(n_blocks)]
    for _ in range(n_down):
        layers += [nn.ConvTranspose2d(width, width // 2, 3, stride=2, padding=1, output_padding=1),
                   norm(width // 2), nn.ReLU()]
        width //= 2
    layers += [nn.ReflectionPad2d(3), nn.Conv2d(width, cout, 7), nn.Tanh()]
    return layers


class Global(nn.Module):
    def __init__(self, cfg):
        super().__init__()
        self.model = nn.Sequential(*global_layers(cfg["in_channels"], cfg["out_channels"], cfg["ngf"],
                                                  cfg["n_downsampling"], cfg["n_blocks"]))

    def forward(self, x):
        return [self.model(x)]


class Local(nn.Module):
    def __init__(self, cfg):
        super().__init__()
        ngf, cin, cout = cfg["ngf"], cfg["in_channels"], cfg["out_channels"]
        g = global_layers(cin, cout, 2 * ngf, cfg["n_downsample_global"], cfg["n_blocks_global"])
        self.model = nn.Sequential(*g[:-3])  # without the last pad, conv, tanh
        self.model1_1 = nn.Sequential(nn.ReflectionPad2d(3), nn.Conv2d(cin, ngf, 7), norm(ngf), nn.ReLU(),
                                      nn.Conv2d(ngf, 2 * ngf, 3, stride=2, padding=1), norm(2 * ngf), nn.ReLU())
        self.model1_2 = nn.Sequential(*[ResBlock(2 * ngf) for _ in range(cfg["n_blocks_local"])],
                                      nn.ConvTranspose2d(2 * ngf, ngf, 3, stride=2, padding=1, output_padding=1),
                                      norm(ngf), nn.ReLU(), nn.ReflectionPad2d(3), nn.Conv2d(ngf, cout, 7), nn.Tanh())
        self.pool = nn.AvgPool2d(3, stride=2, padding=1, count_include_pad=False)

    def forward(self, x):
        return [self.model1_2(self.model1_1(x) + self.model(self.pool(x)))]


class MultiD(nn.Module):
    def __init__(self, cfg):
        super().__init__()
        self.num_d, self.n_layers = cfg["num_D"], cfg["n_layers"]
        for i in range(self.num_d):
            nf = cfg["ndf"]
            seqs = [nn.Sequential(nn.Conv2d(cfg["in_channels"], nf, 4, stride=2, padding=2), nn.LeakyReLU(0.2))]
            for n in range(1, self.n_layers + 1):
                prev, nf = nf, min(nf * 2, 512)
                stride = 2 if n < self.n_layers else 1
                seqs.append(nn.Sequential(nn.Conv2d(prev, nf, 4, stride=stride, padding=2), norm(nf), nn.LeakyReLU(0.2)))
            seqs.append(nn.Sequential(nn.Conv2d(nf, 1, 4, stride=1, padding=2)))
            for j, s in enumerate(seqs):
                self.add_module("scale%d_layer%d" % (i, j), s)
        self.pool = nn.AvgPool2d(3, stride=2, padding=1, count_include_pad=False)

    def forward(self, x):
        feats = []
        for i in range(self.num_d):
            h = x
            for j in range(self.n_layers + 2):
                h = getattr(self, "scale%d_layer%d" % (self.num_d - 1 - i, j))(h)
                feats.append(h)
            if i + 1 < self.num_d:
                x = self.pool(x)
        return feats


def build(kind, cfg):
    return {"global": Global, "local": Local, "multiscale_d": MultiD}[kind](cfg)


def main():
    case = torch.load(sys.argv[1])
    cfg = {k: int(v) for k, v in case["config"].items()}
    net = build(case["kind"], cfg)
    state = dict(case["state"])
    mine = set(net.state_dict().keys())
    if mine != set(state.keys()):
        print("key mismatch: only reference %s, only C++ %s" % (sorted(mine - set(state)), sorted(set(state) - mine)))
        return 2
    net.load_state_dict(state, strict=True)
    net.eval()
    with torch.no_grad():
        ours = net(case["input"])
    theirs = list(case["outputs"])
    if len(ours) != len(theirs):
        print("output count mismatch: reference %d, C++ %d" % (len(ours), len(theirs)))
        return 2
    worst = 0.0
    for a, b in zip(ours, theirs):
        if a.shape != b.shape:
            print("shape mismatch: reference %s, C++ %s" % (tuple(a.shape), tuple(b.shape)))
            return 2
        worst = max(worst, ((a - b).abs().max() / b.abs().max().clamp_min(1e-30)).item())
    print("params=%d outputs=%d" % (sum(p.numel() for p in net.parameters()), len(ours)))
    print("max_rel_diff=%.3e" % worst)
    return 0


if __name__ == "__main__":
    sys.exit(main())
