#!/usr/bin/python3
"""Reference timing for benchmarks/bench_sdf.cpp: Open3D's Embree-based
RaycastingScene distances on the mesh and points that program writes.

    /usr/bin/python3 tools/bench_sdf_open3d.py DIR     (DIR/mesh.ply, DIR/points.npy)

Run with Debian's /usr/bin/python3 and python3-open3d (0.16).
"""
import sys
import time

import numpy as np
import open3d as o3d


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: bench_sdf_open3d.py DIR")
    mesh = o3d.io.read_triangle_mesh(sys.argv[1] + "/mesh.ply")
    pts = np.load(sys.argv[1] + "/points.npy").astype(np.float32)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))
    q = o3d.core.Tensor(pts)
    scene.compute_distance(q[:10000])  # warm-up (builds the BVH)
    for name, fn in (("unsigned", scene.compute_distance), ("signed", scene.compute_signed_distance)):
        best = float("inf")
        for _ in range(2):
            t0 = time.perf_counter()
            fn(q)
            best = min(best, time.perf_counter() - t0)
        print(f"open3d_{name}_distance {len(pts) / best / 1e6:.3f} Mpoints/s")


if __name__ == "__main__":
    main()
