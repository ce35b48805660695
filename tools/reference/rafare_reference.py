#!/usr/bin/env python3
"""Independent PyTorch reference of RAFaRe's pixel-aligned SDF networks.

Written from ../shared/reference/FACTS.md (section 1: f_base, f_fine, the MLP
head, the pixel-aligned feature; section 3: PIFu's occupancy head) with the
released code's module names (zhuhao-nju/rafare: Hourglass / EqualConv
backbones, PIFuhd_Surface_Head / SurfaceHead heads, ConvBlock with bn1..bn4),
so a state dict in released keys loads with strict=True. Not derived from the
C++ sources; the C++ tests use it as the parity oracle.

    /usr/bin/python3 tools/reference/rafare_reference.py --check FILE

FILE (written by tests/models/test_reference_parity.cpp with torch::pickle_save)
is a dict: config (dict), state_dict (released keys), and the inputs and C++
outputs of one or both of: a whole net (images, points, calib -> preds
[S, B, N]) and the MLP head alone (mlp_rows [M, C] -> mlp_out [M, 1]).
Prints one line per check, "<name> max_rel_diff <x>", where
x = max |ours - reference| / max |reference|, and exits 0 (1 on a load error).
"""
import argparse
import sys

import torch
import torch.nn as nn
import torch.nn.functional as F


def norm_layer(kind, groups, channels):
    if kind == "group":
        return nn.GroupNorm(groups, channels)
    return nn.BatchNorm2d(channels)


class ConvBlock(nn.Module):
    """Pre-activation: 3 x (norm -> ReLU -> conv3x3 no bias), widths out/2,
    out/4, out/4 concatenated; residual: identity, or norm -> ReLU -> conv1x1
    when in != out; none at all for the shallow (EqualConv) variant. bn4 is
    always created, as in the released code (the downsample norm, or unused)."""

    def __init__(self, cin, cout, norm, groups, residual=True):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout // 2, 3, 1, 1, bias=False)
        self.conv2 = nn.Conv2d(cout // 2, cout // 4, 3, 1, 1, bias=False)
        self.conv3 = nn.Conv2d(cout // 4, cout // 4, 3, 1, 1, bias=False)
        self.bn1 = norm_layer(norm, groups, cin)
        self.bn2 = norm_layer(norm, groups, cout // 2)
        self.bn3 = norm_layer(norm, groups, cout // 4)
        self.bn4 = norm_layer(norm, groups, cin)
        self.residual = residual
        if residual and cin != cout:
            self.downsample = nn.Sequential(self.bn4, nn.ReLU(), nn.Conv2d(cin, cout, 1, 1, 0, bias=False))
        else:
            self.downsample = None

    def forward(self, x):
        a = self.conv1(F.relu(self.bn1(x)))
        b = self.conv2(F.relu(self.bn2(a)))
        c = self.conv3(F.relu(self.bn3(b)))
        y = torch.cat([a, b, c], 1)
        if not self.residual:
            return y
        return y + (self.downsample(x) if self.downsample is not None else x)


class HourGlass(nn.Module):
    def __init__(self, depth, features, norm, groups):
        super().__init__()
        self.depth = depth
        self._make(depth, features, norm, groups)

    def _make(self, level, f, norm, groups):
        setattr(self, "b1_%d" % level, ConvBlock(f, f, norm, groups))
        setattr(self, "b2_%d" % level, ConvBlock(f, f, norm, groups))
        if level > 1:
            self._make(level - 1, f, norm, groups)
        else:
            setattr(self, "b2_plus_%d" % level, ConvBlock(f, f, norm, groups))
        setattr(self, "b3_%d" % level, ConvBlock(f, f, norm, groups))

    def _run(self, level, x):
        up1 = getattr(self, "b1_%d" % level)(x)
        low = getattr(self, "b2_%d" % level)(F.avg_pool2d(x, 2, stride=2))
        if level > 1:
            low = self._run(level - 1, low)
        else:
            low = getattr(self, "b2_plus_%d" % level)(low)
        low = getattr(self, "b3_%d" % level)(low)
        return up1 + F.interpolate(low, scale_factor=2, mode="bicubic", align_corners=True)

    def forward(self, x):
        return self._run(self.depth, x)


class HGFilter(nn.Module):
    def __init__(self, c):
        super().__init__()
        norm, g = c["norm"], c["norm_groups"]
        self.num_stacks = c["num_stacks"]
        self.conv1 = nn.Conv2d(c["in_channels"], c["stem_channels"], 7, 2, 3)
        self.bn1 = norm_layer(norm, g, c["stem_channels"])
        self.conv2 = ConvBlock(c["stem_channels"], c["mid_channels"], norm, g)
        self.conv3 = ConvBlock(c["mid_channels"], c["mid_channels"], norm, g)
        self.conv4 = ConvBlock(c["mid_channels"], c["features"], norm, g)
        f, d = c["features"], c["hourglass_dim"]
        for i in range(self.num_stacks):
            setattr(self, "m%d" % i, HourGlass(c["hg_depth"], f, norm, g))
            setattr(self, "top_m_%d" % i, ConvBlock(f, f, norm, g))
            setattr(self, "conv_last%d" % i, nn.Conv2d(f, f, 1))
            setattr(self, "bn_end%d" % i, norm_layer(norm, g, f))
            setattr(self, "l%d" % i, nn.Conv2d(f, d, 1))
            if i < self.num_stacks - 1:
                setattr(self, "bl%d" % i, nn.Conv2d(f, f, 1))
                setattr(self, "al%d" % i, nn.Conv2d(d, f, 1))

    def forward(self, x):
        x = F.relu(self.bn1(self.conv1(x)))
        x = F.avg_pool2d(self.conv2(x), 2, stride=2)
        prev = self.conv4(self.conv3(x))
        outs = []
        for i in range(self.num_stacks):
            ll = getattr(self, "top_m_%d" % i)(getattr(self, "m%d" % i)(prev))
            ll = F.relu(getattr(self, "bn_end%d" % i)(getattr(self, "conv_last%d" % i)(ll)))
            o = getattr(self, "l%d" % i)(ll)
            outs.append(o)
            if i < self.num_stacks - 1:
                prev = prev + getattr(self, "bl%d" % i)(ll) + getattr(self, "al%d" % i)(o)
        return outs


class EqualConv(nn.Module):
    def __init__(self, c):
        super().__init__()
        norm, g = c["norm"], c["norm_groups"]
        self.conv1 = nn.Conv2d(c["in_channels"], c["stem_channels"], 7, 2, 3)
        self.bn1 = norm_layer(norm, g, c["stem_channels"])
        self.conv2 = ConvBlock(c["stem_channels"], c["mid_channels"], norm, g, residual=False)
        self.conv3 = ConvBlock(c["mid_channels"], c["mid_channels"], norm, g, residual=False)
        self.conv4 = ConvBlock(c["mid_channels"], c["features"], norm, g, residual=False)

    def forward(self, x):
        x = F.relu(self.bn1(self.conv1(x)))
        return [self.conv4(self.conv3(self.conv2(x)))]


class Head(nn.Module):
    """1x1 Conv1d layers; cat([y, raw]) before the layers in res_layers; leaky
    ReLU 0.01 between layers; optional sigmoid. names 'filters' -> a ModuleList
    (RAFaRe SDF head), 'conv' -> conv<i> attributes (PIFu occupancy head)."""

    def __init__(self, channels, res_layers, last_op, names):
        super().__init__()
        self.res = set(res_layers)
        self.last_op = last_op
        layers = []
        for i in range(len(channels) - 1):
            cin = channels[i] + (channels[0] if i in self.res else 0)
            layers.append(nn.Conv1d(cin, channels[i + 1], 1))
        if names == "filters":
            self.filters = nn.ModuleList(layers)
            self._layers = lambda: list(self.filters)
        else:
            for i, l in enumerate(layers):
                setattr(self, "conv%d" % i, l)
            self._layers = lambda: [getattr(self, "conv%d" % i) for i in range(len(layers))]

    def forward(self, x):  # [B, C, N]
        y = x
        layers = self._layers()
        for i, l in enumerate(layers):
            y = l(torch.cat([y, x], 1) if i in self.res else y)
            if i != len(layers) - 1:
                y = F.leaky_relu(y, 0.01)
        return torch.sigmoid(y) if self.last_op == "sigmoid" else y


class Net(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.backbone = EqualConv(c) if c["kind"] == "fine" else HGFilter(c)
        self.head = Head(c["filter_channels"], c["res_layers"], c["last_op"], c["head_names"])
        self.depth_scale = (c["input_size"] // 2) / c["z_size"]

    def forward(self, images, points, calib):
        feats = self.backbone(images)
        pts = points.transpose(1, 2)  # [B, 3, N]
        xyz = torch.baddbmm(calib[:, :3, 3:4], calib[:, :3, :3], pts)
        xy, z = xyz[:, :2], xyz[:, 2:3]
        inside = ((xy[:, 0] >= -1) & (xy[:, 0] <= 1) & (xy[:, 1] >= -1) & (xy[:, 1] <= 1)).float()
        grid = xy.transpose(1, 2).unsqueeze(2)  # [B, N, 1, 2]
        preds = []
        for f in feats:
            s = F.grid_sample(f, grid, mode="bilinear", padding_mode="zeros", align_corners=True)[..., 0]
            p = self.head(torch.cat([s, z * self.depth_scale], 1))[:, 0]
            preds.append(p * inside)
        return torch.stack(preds)


def rel_diff(ours, ref):
    return ((ours - ref).abs().max() / ref.abs().max().clamp_min(1e-30)).item()


def to_py(v):
    if isinstance(v, torch.Tensor):
        return v.item()
    if isinstance(v, (list, tuple)):
        return [to_py(x) for x in v]
    return v


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", required=True, help="file from torch::pickle_save")
    args = ap.parse_args()
    torch.set_num_threads(2)
    data = torch.load(args.check)
    c = {k: to_py(v) for k, v in data["config"].items()}
    with torch.no_grad():
        if "images" in data:
            net = Net(c)
            try:
                net.load_state_dict(dict(data["state_dict"]), strict=True)
            except RuntimeError as e:
                print("load_state_dict failed: %s" % e)
                return 1
            net.train()  # GroupNorm: same as eval; all stacks are returned either way
            ref = net(data["images"], data["points"], data["calib"])
            print("model max_rel_diff %.3e (max_abs_ref %.3e)" % (rel_diff(data["preds"], ref), ref.abs().max()))
        if "mlp_rows" in data:
            head = Head(c["mlp_filter_channels"], c["mlp_res_layers"], "none", "filters")
            head.load_state_dict(dict(data["mlp_state_dict"]), strict=True)
            rows = data["mlp_rows"]
            ref = head(rows.t().unsqueeze(0))[0].t()  # Conv1d over [1, C, M]
            print("mlp max_rel_diff %.3e (max_abs_ref %.3e)" % (rel_diff(data["mlp_out"], ref), ref.abs().max()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
