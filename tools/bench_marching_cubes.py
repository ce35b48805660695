#!/usr/bin/python3
"""Reference timing for benchmarks/bench_marching_cubes.cpp: scikit-image's
marching cubes (Lewiner, its default) on the grid that program writes.

    /usr/bin/python3 tools/bench_marching_cubes.py GRID.npy

Run with Debian's /usr/bin/python3 (python3-skimage, python3-numpy).
"""
import sys
import time

import numpy as np
from skimage import measure


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: bench_marching_cubes.py GRID.npy")
    grid = np.load(sys.argv[1])
    if grid.ndim != 3 or grid.dtype != np.float32:
        sys.exit(f"{sys.argv[1]}: expected float32 [R,R,R], got {grid.dtype} {grid.shape}")
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        verts, faces, _, _ = measure.marching_cubes(grid, 0)
        best = min(best, time.perf_counter() - t0)
    print(f"skimage_marching_cubes_{grid.shape[0]} {best:.4f} s")
    print(f"triangles {len(faces)} vertices {len(verts)}")


if __name__ == "__main__":
    main()
