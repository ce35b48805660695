#!/usr/bin/env python3
"""Writes a small .npz in the layout of FaceScape's bilinear model file for
rafare's tests (tests/synth/test_bilinear_face_model.cpp), and the vertices
the FaceScape toolkit's evaluation gives for one coefficient set.

Usage: make_bilinear_model.py OUT.npz [--compressed]
Members: shape_bm_core [3V, E, I] float32 (raw blendshapes: slice 0 neutral,
slices j the expressions), lm_list_v16 [68] int64, id_mean, id_var [I]
float64, fv_indices [F, 3] 1-based int32, a pickled object member (like the
real file's dictionaries), and for the test: test_id [I] (a full identity
vector), test_exp [E] (1, then weights) and test_vertices [V, 3], evaluated
as the toolkit does: residual core (C_j - C_0 for j >= 1), core.dot(id).dot(exp).
"""
import sys

import numpy as np

rng = np.random.default_rng(7)
V, E, I = 400, 6, 5
# A head-like point cloud (cm): an ellipsoid's front half with depth.
theta = rng.uniform(-1.3, 1.3, V)
phi = rng.uniform(-1.2, 1.2, V)
P = np.stack([7 * np.sin(theta) * np.cos(phi), 10 * np.sin(phi), 9 * np.cos(theta) * np.cos(phi)], 1)
core = np.zeros((3 * V, E, I))
core[:, 0, 0] = P.reshape(-1)
core[:, 0, 1:] = rng.normal(0, 0.4, (3 * V, I - 1))
for j in range(1, E):
    core[:, j, :] = core[:, 0, :] + rng.normal(0, 0.3, (3 * V, I))
core = core.astype(np.float32)
lm = rng.choice(V, 68, replace=False).astype(np.int64)
id_mean = np.zeros(I)
id_mean[0] = 1.0
id_var = np.full(I, 0.25)
faces = (np.arange(30).reshape(10, 3) + 1).astype(np.int32)

test_id = id_mean + np.sqrt(id_var) * np.array([0.0, 0.8, -0.5, 0.3, 0.6])
test_exp = np.array([1.0, 0.3, -0.2, 0.0, 0.5, 0.1])
res = core.astype(np.float64).copy()
res[:, 1:, :] -= res[:, :1, :]
test_vertices = res.dot(test_id).dot(test_exp).reshape(-1, 3)

save = np.savez_compressed if "--compressed" in sys.argv else np.savez
save(sys.argv[1], shape_bm_core=core, lm_list_v16=lm, id_mean=id_mean, id_var=id_var, fv_indices=faces,
     sym_dict=np.array({"a": 1}, dtype=object), test_id=test_id, test_exp=test_exp, test_vertices=test_vertices)
print("wrote", sys.argv[1])
