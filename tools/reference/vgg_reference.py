#!/usr/bin/env python3
"""Independent PyTorch reference of pix2pixHD's VGG19 perceptual loss, for rafare's parity test.

Written from ../shared/reference/FACTS.md section 3 (pix2pixHD: "optional VGG19 L1 x 10 with layer
weights 1/32 ... 1"): torchvision's vgg19().features sliced after relu1_1, relu2_1, relu3_1,
relu4_1 and relu5_1 (features[0:2], [2:7], [7:12], [12:21], [21:30]), the L1 (mean) of each
slice's output between prediction and target (the target detached), weighted 1/32, 1/16, 1/8,
1/4, 1 and summed, times lambda.

Usage: vgg_reference.py OUT_DIR [LAMBDA]
Writes into OUT_DIR:
  vgg19.pth       torchvision.models.vgg19() (seeded random weights: nothing is downloaded)
                  state_dict()'s features.* entries, torch.save'd
  pred.npy, target.npy   float32 [2, 3, 40, 48] in [-1, 1]
  grad.npy        d loss / d pred, float32, the same shape
and prints  loss=<value>
"""
import os
import sys

import numpy as np
import torch
import torchvision

WEIGHTS = [1.0 / 32, 1.0 / 16, 1.0 / 8, 1.0 / 4, 1.0]
ENDS = [2, 7, 12, 21, 30]


def slices(features):
    out, start = [], 0
    for end in ENDS:
        out.append(torch.nn.Sequential(*[features[i] for i in range(start, end)]))
        start = end
    return out


def vgg_loss(parts, pred, target, lam):
    total = 0.0
    x, y = pred, target
    for w, part in zip(WEIGHTS, parts):
        x, y = part(x), part(y)
        total = total + w * torch.nn.functional.l1_loss(x, y.detach())
    return lam * total


def main():
    out = sys.argv[1]
    lam = float(sys.argv[2]) if len(sys.argv) > 2 else 10.0
    os.makedirs(out, exist_ok=True)
    torch.manual_seed(0)
    net = torchvision.models.vgg19()
    net.eval()
    # The convolutional part of the state dict (the classifier's 120M weights are not used by the
    # loss and would make the file 575 MB instead of 80 MB); keys are torchvision's own.
    features = {k: v for k, v in net.state_dict().items() if k.startswith("features.")}
    torch.save(features, os.path.join(out, "vgg19.pth"))
    for p in net.parameters():
        p.requires_grad_(False)
    g = torch.Generator().manual_seed(1)
    pred = (torch.rand(2, 3, 40, 48, generator=g) * 2 - 1).requires_grad_(True)
    target = torch.rand(2, 3, 40, 48, generator=g) * 2 - 1
    loss = vgg_loss(slices(net.features), pred, target, lam)
    loss.backward()
    np.save(os.path.join(out, "pred.npy"), pred.detach().numpy().astype(np.float32))
    np.save(os.path.join(out, "target.npy"), target.numpy().astype(np.float32))
    np.save(os.path.join(out, "grad.npy"), pred.grad.numpy().astype(np.float32))
    print("loss=%.9g" % loss.item())


if __name__ == "__main__":
    main()
