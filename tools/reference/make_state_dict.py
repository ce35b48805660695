#!/usr/bin/env python3
"""Makes a PyTorch state dict like the released codes' (for `rafare import` tests).

  /usr/bin/python3 tools/reference/make_state_dict.py NAMES.txt OUT_PREFIX [--seed S]

NAMES.txt: one tensor per line, tab-separated: key, group, dtype (float32 |
int64), shape (comma-separated, empty for a scalar). Keys of one group get the
same values (the released code's aliases, e.g. a ConvBlock's bn4 and
downsample.0). Writes, all with torch.save in the zip format:
  OUT_PREFIX.bare.pth     the state dict (an OrderedDict, as module.state_dict())
  OUT_PREFIX.wrapped.pth  RAFaRe's checkpoint layout {'model_state_dict': ...,
                          'optimizer_state_dict': {...}, 'epoch': 3}
  OUT_PREFIX.dp.pth       the state dict with DataParallel's 'module.' prefix
  OUT_PREFIX.legacy.pth   the bare state dict in the legacy (non-zip) format
  OUT_PREFIX.plain.pth    the same tensors in a plain dict, which LibTorch's own
                          torch::pickle_load reads (it reads an OrderedDict as None):
                          the test's independent copy of what was written
"""
import argparse
import collections

import torch


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("names")
    ap.add_argument("out_prefix")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    g = torch.Generator().manual_seed(a.seed)
    groups = {}
    sd = collections.OrderedDict()
    with open(a.names) as f:
        for line in f:
            line = line.rstrip("\n")
            if not line:
                continue
            key, group, dtype, shape = line.split("\t")
            shape = [int(s) for s in shape.split(",")] if shape else []
            if group not in groups:
                if dtype == "int64":
                    groups[group] = torch.randint(0, 1000, shape, generator=g, dtype=torch.int64)
                elif dtype == "float32":
                    groups[group] = torch.randn(shape, generator=g)
                else:
                    raise SystemExit("unknown dtype " + dtype)
            sd[key] = groups[group].clone()
    torch.save(sd, a.out_prefix + ".bare.pth", _use_new_zipfile_serialization=True)
    wrapped = {"model_state_dict": sd, "optimizer_state_dict": {"state": {}, "param_groups": [{"lr": 1e-3}]},
               "epoch": 3}
    torch.save(wrapped, a.out_prefix + ".wrapped.pth", _use_new_zipfile_serialization=True)
    dp = collections.OrderedDict(("module." + k, v) for k, v in sd.items())
    torch.save(dp, a.out_prefix + ".dp.pth", _use_new_zipfile_serialization=True)
    torch.save(sd, a.out_prefix + ".legacy.pth", _use_new_zipfile_serialization=False)
    torch.save(dict(sd), a.out_prefix + ".plain.pth", _use_new_zipfile_serialization=True)
    print("wrote %d tensors to %s.{bare,wrapped,dp,legacy,plain}.pth" % (len(sd), a.out_prefix))


if __name__ == "__main__":
    main()
