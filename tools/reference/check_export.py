#!/usr/bin/env python3
"""Checks a `rafare export` bundle with PyTorch (Debian's python3-torch).

  /usr/bin/python3 tools/reference/check_export.py BUNDLE_DIR EXPECTED.pt

EXPECTED.pt is a dict {file name: {key: tensor}} (written by the C++ test with
torch::pickle_save). Every expected file must torch.load to a dict with exactly
those keys and torch.equal tensors (dtype and shape included), the bundle must
hold no other .pth file, bundle.json must list them, and model.yaml must exist.
Prints OK and exits 0, else prints the first problem and exits 1.
"""
import json
import os
import sys

import torch


def fail(msg):
    print("FAIL: " + msg)
    sys.exit(1)


def main():
    if len(sys.argv) != 3:
        fail("usage: check_export.py BUNDLE_DIR EXPECTED.pt")
    bundle, expected_path = sys.argv[1], sys.argv[2]
    expected = torch.load(expected_path)
    present = sorted(f for f in os.listdir(bundle) if f.endswith(".pth"))
    if present != sorted(expected):
        fail("bundle has %s, expected %s" % (present, sorted(expected)))
    for fname, want in expected.items():
        got = torch.load(os.path.join(bundle, fname))
        if not isinstance(got, dict):
            fail("%s is a %s, not a dict" % (fname, type(got).__name__))
        if list(got.keys()) != list(want.keys()):
            missing = [k for k in want if k not in got]
            extra = [k for k in got if k not in want]
            if missing or extra:
                fail("%s: missing keys %s, unexpected keys %s" % (fname, missing[:5], extra[:5]))
            fail("%s: keys in another order" % fname)
        for k, t in want.items():
            g = got[k]
            if not torch.is_tensor(g):
                fail("%s: %s is not a tensor" % (fname, k))
            if g.dtype != t.dtype or g.shape != t.shape or not torch.equal(g, t):
                fail("%s: %s differs (%s %s vs expected %s %s)" %
                     (fname, k, g.dtype, tuple(g.shape), t.dtype, tuple(t.shape)))
    with open(os.path.join(bundle, "bundle.json")) as f:
        meta = json.load(f)
    listed = set()
    for m in meta["modules"]:
        listed.add(m["file"])
        if m.get("released_file"):
            listed.add(m["released_file"])
    if listed != set(expected):
        fail("bundle.json lists %s, expected %s" % (sorted(listed), sorted(expected)))
    if not os.path.isfile(os.path.join(bundle, "model.yaml")):
        fail("no model.yaml")
    print("OK %d files, %d tensors" % (len(expected), sum(len(v) for v in expected.values())))


if __name__ == "__main__":
    main()
