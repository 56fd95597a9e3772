#!/usr/bin/env python3
"""Writes a mesh's vertices with area-weighted vertex normals as a point PLY.

For measuring the bake on a mesh that carries no normals (lucy_vtk.ply): the
reference normals are those of the full-resolution mesh's own faces, the
normals a renderer of the original would shade with. Reads binary
little-endian PLY with float x, y, z vertices and `list uchar int|uint`
faces (the layout of the Stanford and VTK exports); numpy only.

    python3 tools/dev/mesh_normals.py IN.ply OUT.ply
"""
import sys

import numpy as np


def read_ply(path):
    data = open(path, "rb").read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    if "format binary_little_endian 1.0" not in header:
        sys.exit(f"{path}: expected a binary little-endian PLY")
    nv = nf = None
    props = []
    element = None
    for line in header:
        w = line.split()
        if w[:1] == ["element"]:
            element = w[1]
            if element == "vertex":
                nv = int(w[2])
            elif element == "face":
                nf = int(w[2])
        elif w[:1] == ["property"] and element == "vertex":
            props.append(w[-1])
    if props[:3] != ["x", "y", "z"] or nv is None or nf is None:
        sys.exit(f"{path}: expected vertex x, y, z first and a face element")
    stride = 4 * len(props)
    verts = np.frombuffer(data, dtype="<f4", count=nv * len(props), offset=end).reshape(nv, -1)[:, :3]
    at = end + nv * stride
    faces = np.empty((nf, 3), dtype=np.int64)
    for i in range(nf):
        n = data[at]
        if n != 3:
            sys.exit(f"{path}: byte {at}: expected triangles, found a {n}-gon")
        faces[i] = np.frombuffer(data, dtype="<i4", count=3, offset=at + 1)
        at += 13
    return verts.astype(np.float64), faces


def main():
    verts, faces = read_ply(sys.argv[1])
    p = verts[faces]
    fn = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])  # twice the area
    vn = np.zeros_like(verts)
    for k in range(3):
        np.add.at(vn, faces[:, k], fn)
    length = np.linalg.norm(vn, axis=1)
    keep = length > 0
    vn[keep] /= length[keep][:, None]
    out = np.hstack([verts, vn]).astype("<f4")[keep]
    with open(sys.argv[2], "wb") as f:
        f.write(
            (
                "ply\nformat binary_little_endian 1.0\n"
                f"comment vertices of {sys.argv[1].split('/')[-1]} with area-weighted face normals\n"
                f"element vertex {len(out)}\nproperty float x\nproperty float y\nproperty float z\n"
                "property float nx\nproperty float ny\nproperty float nz\nend_header\n"
            ).encode()
        )
        f.write(out.tobytes())
    print(f"wrote {len(out)} points ({(~keep).sum()} unreferenced or degenerate vertices dropped)")


if __name__ == "__main__":
    main()
