#!/usr/bin/env python3
"""Independent PyTorch reference of BiSeNet for rafare's parity test.

Written from the architecture as face-parsing.PyTorch (zllrunning) publishes
it, with that repository's state-dict names (cp.resnet.*, cp.arm16/32,
cp.conv_head32/16, cp.conv_avg, ffm.*, conv_out/conv_out16/conv_out32), not
from the C++ code: so a state dict that loads here strictly also loads into
the public 79999_iter.pth's network, and vice versa.

Usage: bisenet_reference.py CASE.pt
CASE.pt (torch::pickle_save from the C++ test): {"state": dict, "input":
tensor [B, 3, H, W], "outputs": [main, aux16, aux32], "classes": int}.
Prints max_rel_diff=... (eval mode) and exits 0; exits 2 on a key mismatch.
"""
import sys

import torch
import torch.nn as nn
import torch.nn.functional as F


class ConvBNReLU(nn.Module):
    def __init__(self, cin, cout, ks=3, stride=1, padding=1):
        super().__init__()
        self.conv = nn.Conv2d(cin, cout, ks, stride, padding, bias=False)
        self.bn = nn.BatchNorm2d(cout)

    def forward(self, x):
        return F.relu(self.bn(self.conv(x)))


class BasicBlock(nn.Module):
    def __init__(self, cin, cout, stride=1):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(cout)
        self.downsample = None
        if cin != cout or stride != 1:
            self.downsample = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout))

    def forward(self, x):
        r = F.relu(self.bn1(self.conv1(x)))
        r = self.bn2(self.conv2(r))
        s = x if self.downsample is None else self.downsample(x)
        return F.relu(s + r)


class Resnet18(nn.Module):
    def __init__(self):
        super().__init__()
        self.conv1 = nn.Conv2d(3, 64, 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        self.layer1 = nn.Sequential(BasicBlock(64, 64), BasicBlock(64, 64))
        self.layer2 = nn.Sequential(BasicBlock(64, 128, 2), BasicBlock(128, 128))
        self.layer3 = nn.Sequential(BasicBlock(128, 256, 2), BasicBlock(256, 256))
        self.layer4 = nn.Sequential(BasicBlock(256, 512, 2), BasicBlock(512, 512))

    def forward(self, x):
        x = self.maxpool(F.relu(self.bn1(self.conv1(x))))
        x = self.layer1(x)
        f8 = self.layer2(x)
        f16 = self.layer3(f8)
        f32 = self.layer4(f16)
        return f8, f16, f32


class ARM(nn.Module):
    def __init__(self, cin, cout):
        super().__init__()
        self.conv = ConvBNReLU(cin, cout)
        self.conv_atten = nn.Conv2d(cout, cout, 1, bias=False)
        self.bn_atten = nn.BatchNorm2d(cout)

    def forward(self, x):
        f = self.conv(x)
        a = torch.sigmoid(self.bn_atten(self.conv_atten(F.avg_pool2d(f, f.shape[2:]))))
        return f * a


class ContextPath(nn.Module):
    def __init__(self):
        super().__init__()
        self.resnet = Resnet18()
        self.arm16 = ARM(256, 128)
        self.arm32 = ARM(512, 128)
        self.conv_head32 = ConvBNReLU(128, 128)
        self.conv_head16 = ConvBNReLU(128, 128)
        self.conv_avg = ConvBNReLU(512, 128, 1, 1, 0)

    def forward(self, x):
        f8, f16, f32 = self.resnet(x)
        avg = F.interpolate(self.conv_avg(F.avg_pool2d(f32, f32.shape[2:])), f32.shape[2:], mode="nearest")
        up32 = self.conv_head32(F.interpolate(self.arm32(f32) + avg, f16.shape[2:], mode="nearest"))
        up16 = self.conv_head16(F.interpolate(self.arm16(f16) + up32, f8.shape[2:], mode="nearest"))
        return f8, up16, up32


class FFM(nn.Module):
    def __init__(self, cin, cout):
        super().__init__()
        self.convblk = ConvBNReLU(cin, cout, 1, 1, 0)
        self.conv1 = nn.Conv2d(cout, cout // 4, 1, bias=False)
        self.conv2 = nn.Conv2d(cout // 4, cout, 1, bias=False)

    def forward(self, fsp, fcp):
        f = self.convblk(torch.cat([fsp, fcp], 1))
        a = torch.sigmoid(self.conv2(F.relu(self.conv1(F.avg_pool2d(f, f.shape[2:])))))
        return f * a + f


class Output(nn.Module):
    def __init__(self, cin, mid, n):
        super().__init__()
        self.conv = ConvBNReLU(cin, mid)
        self.conv_out = nn.Conv2d(mid, n, 1, bias=False)

    def forward(self, x):
        return self.conv_out(self.conv(x))


class BiSeNet(nn.Module):
    def __init__(self, n):
        super().__init__()
        self.cp = ContextPath()
        self.ffm = FFM(256, 256)
        self.conv_out = Output(256, 256, n)
        self.conv_out16 = Output(128, 64, n)
        self.conv_out32 = Output(128, 64, n)

    def forward(self, x):
        h, w = x.shape[2:]
        f8, c8, c16 = self.cp(x)
        up = lambda t: F.interpolate(t, (h, w), mode="bilinear", align_corners=True)
        return [up(self.conv_out(self.ffm(f8, c8))), up(self.conv_out16(c8)), up(self.conv_out32(c16))]


def main():
    case = torch.load(sys.argv[1])
    net = BiSeNet(int(case["classes"]))
    state = dict(case["state"])
    mine = set(net.state_dict().keys())
    if mine != set(state.keys()):
        print("key mismatch: only reference %s, only C++ %s" % (sorted(mine - set(state)), sorted(set(state) - mine)))
        return 2
    net.load_state_dict(state, strict=True)
    net.eval()
    with torch.no_grad():
        ours = net(case["input"])
    worst = 0.0
    for a, b in zip(ours, list(case["outputs"])):
        if a.shape != b.shape:
            print("shape mismatch: reference %s, C++ %s" % (tuple(a.shape), tuple(b.shape)))
            return 2
        worst = max(worst, ((a - b).abs().max() / b.abs().max().clamp_min(1e-30)).item())
    print("keys=%d params=%d" % (len(mine), sum(p.numel() for p in net.parameters())))
    print("max_rel_diff=%.3e" % worst)
    return 0


if __name__ == "__main__":
    sys.exit(main())
