#!/usr/bin/env python3
"""Writes a small .npz in the layout of FaceScape's bilinear model file for
rafare's tests (tests/synth/test_bilinear_face_model.cpp), and the vertices
the FaceScape toolkit's evaluation gives for one coefficient set.

Usage: make_bilinear_model.py OUT.npz [--compressed]
       make_bilinear_model.py OUT.npz --from-head DIR

--from-head: a head-shaped model of that layout for synthesis tests
(tests/synth/test_synthesis_face_model.cpp), made from a linear head model
the test writes to DIR as .npy: mean [V, 3] (cm), identity [I, V, 3],
expression [E, V, 3], faces [F, 3] (0-based), labels [F], uv [V, 2],
face_weight [V], landmarks [68]. Like FaceScape's: millimetres, its own
origin and a slight tilt, another vertex order, open at the neck (the faces
labelled neck (17) below y = -6 cm are dropped, and the vertices left
unreferenced), raw blendshapes with a bilinear cross term. For the test it
also holds test_labels [F'] and test_uv [V', 2], test_face_weight [V'] (the
source attributes in the file's order) and test_rotation [3, 3],
test_translation [3] (file point = R (10 * cm point) + t).
Members: shape_bm_core [3V, E, I] float32 (raw blendshapes: slice 0 neutral,
slices j the expressions), lm_list_v16 [68] int64, id_mean, id_var [I]
float64, fv_indices [F, 3] 1-based int32, a pickled object member (like the
real file's dictionaries), and for the test: test_id [I] (a full identity
vector), test_exp [E] (1, then weights) and test_vertices [V, 3], evaluated
as the toolkit does: residual core (C_j - C_0 for j >= 1), core.dot(id).dot(exp).
"""
import sys

import numpy as np


def from_head(out, d):
    load = lambda n: np.load(d + "/" + n + ".npy")
    mean, ident, expr = load("mean"), load("identity"), load("expression")
    faces, labels, uv, fw, lm = load("faces"), load("labels"), load("uv"), load("face_weight"), load("landmarks")
    cy = mean[faces].mean(1)[:, 1]
    keep = ~((labels == 17) & (cy < -6.0))
    faces, labels = faces[keep], labels[keep]
    used = np.unique(faces)
    rng = np.random.default_rng(11)
    order = rng.permutation(used)            # new vertex k is old vertex order[k]
    new_of = np.full(mean.shape[0], -1, np.int64)
    new_of[order] = np.arange(order.size)
    fperm = rng.permutation(faces.shape[0])
    faces, labels = new_of[faces[fperm]], labels[fperm]
    a = np.deg2rad(6.0)
    R = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    t = np.array([3.0, 1650.0, -40.0])
    to_file = lambda x: (10.0 * x[..., order, :]) @ R.T + t
    rot = lambda x: (10.0 * x[..., order, :]) @ R.T
    V, I, E = order.size, ident.shape[0] + 1, expr.shape[0] + 1
    var = np.full(I, 0.25)
    var[0] = 1e-6  # component 0 carries the mean face (and the origin): held
    id_mean = np.zeros(I)
    id_mean[0] = 1.0
    c0 = np.zeros((V, 3, I))
    c0[:, :, 0] = to_file(mean)
    for i in range(1, I):
        c0[:, :, i] = rot(ident[i - 1]) / np.sqrt(var[i])
    core = np.zeros((V, 3, E, I))
    core[:, :, 0, :] = c0
    for j in range(1, E):
        ej = rot(expr[j - 1])
        core[:, :, j, :] = c0
        core[:, :, j, 0] += ej
        for i in range(1, I):  # the cross term: expressions grow with identity i
            core[:, :, j, i] += 0.2 * ej / np.sqrt(var[i]) * (1 if i % 2 else -1)
    np.savez(out, shape_bm_core=core.reshape(3 * V, E, I).astype(np.float32), lm_list_v16=new_of[lm].astype(np.int64),
             id_mean=id_mean, id_var=var, fv_indices=(faces + 1).astype(np.int32),
             test_labels=labels.astype(np.uint8), test_uv=uv[order], test_face_weight=fw[order], test_rotation=R,
             test_translation=t)
    print("wrote", out, "vertices", V, "faces", faces.shape[0])


if "--from-head" in sys.argv:
    from_head(sys.argv[1], sys.argv[sys.argv.index("--from-head") + 1])
    sys.exit(0)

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
