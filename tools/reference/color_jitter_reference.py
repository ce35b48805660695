#!/usr/bin/env python3
"""torchvision's colour adjustments for rafare's ColorJitter parity test.

Usage: color_jitter_reference.py CASE.pt
CASE.pt (torch::pickle_save from the C++ test): {"image": tensor [3, H, W] in
[0, 1], "factors": [brightness, contrast, saturation, hue] per draw, flat,
"outputs": [tensor [3, H, W]] per draw, rafare's}. Applies
torchvision.transforms.functional's adjust_brightness, adjust_contrast,
adjust_saturation and adjust_hue in that order (rafare's fixed order) and
prints max_abs_diff=... over every draw.
"""
import sys

import torch
import torchvision.transforms.functional as TF


def main():
    case = torch.load(sys.argv[1])
    image = case["image"].float()
    factors = list(case["factors"])
    outputs = list(case["outputs"])
    if len(factors) != 4 * len(outputs):
        print(f"{len(factors)} factors for {len(outputs)} outputs")
        return 2
    worst = 0.0
    for k, got in enumerate(outputs):
        b, c, s, h = factors[4 * k:4 * k + 4]
        x = TF.adjust_brightness(image, b)
        x = TF.adjust_contrast(x, c)
        x = TF.adjust_saturation(x, s)
        x = TF.adjust_hue(x, h)
        diff = (x - got.float()).abs().max().item()
        print(f"draw {k}: b {b:.4f} c {c:.4f} s {s:.4f} h {h:+.4f}: max abs diff {diff:.3g}")
        worst = max(worst, diff)
    print(f"max_abs_diff={worst:.9g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
