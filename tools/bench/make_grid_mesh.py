#!/usr/bin/env python3
"""Writes a binary little-endian PLY height field of about N triangles
(a wavy square of side 2 at z ~ 0, facing +z), for memory and speed
benchmarks of the path tracer. Usage: make_grid_mesh.py N OUT.ply"""
import sys

import numpy as np

n = int(sys.argv[1])
k = int((n / 2) ** 0.5) + 1  # vertices a side
x, y = np.meshgrid(np.linspace(-1, 1, k), np.linspace(-1, 1, k))
z = 0.02 * np.sin(9 * x) * np.cos(7 * y)
v = np.stack([x, y, z], axis=-1).reshape(-1, 3).astype("<f4")
i = np.arange(k * k, dtype=np.int64).reshape(k, k)
a, b, c, d = i[:-1, :-1].ravel(), i[:-1, 1:].ravel(), i[1:, 1:].ravel(), i[1:, :-1].ravel()
t = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
faces = np.zeros(len(t), dtype=[("n", "u1"), ("i", "<i4", 3)])
faces["n"] = 3
faces["i"] = t
with open(sys.argv[2], "wb") as f:
    f.write((f"ply\nformat binary_little_endian 1.0\nelement vertex {len(v)}\n"
             "property float x\nproperty float y\nproperty float z\n"
             f"element face {len(t)}\nproperty list uchar int vertex_indices\nend_header\n").encode())
    f.write(v.tobytes())
    f.write(faces.tobytes())
print(f"{len(t)} triangles, {len(v)} vertices -> {sys.argv[2]}")
