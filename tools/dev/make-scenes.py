#!/usr/bin/env python3
"""Writes the scene fixtures of fixtures/scenes/: a Cornell-style closed
room (walls as PLY meshes with coloured albedos, a one-sided rectangular
area light under the ceiling) with a box standing on the floor.

Usage: tools/dev/make-scenes.py [OUT_DIR]   (default fixtures/scenes)

Plain Python, no dependencies; the files are small ASCII PLY so that
anyone can read them. Units: metres, z up.
"""
import math
import os
import sys

out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "..", "fixtures", "scenes")
os.makedirs(out, exist_ok=True)


def write_ply(name, verts, faces):
    with open(os.path.join(out, name), "w", newline="\n") as f:
        # The old path stays in the comment: the committed fixtures carry this
        # line, and rerunning the script must give them byte for byte.
        f.write("ply\nformat ascii 1.0\ncomment written by tools/make-scenes.py\n")
        f.write(f"element vertex {len(verts)}\nproperty float x\nproperty float y\nproperty float z\n")
        f.write(f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n")
        for v in verts:
            f.write(" ".join(f"{c:.6f}" for c in v) + "\n")
        for t in faces:
            f.write(f"{len(t)} " + " ".join(str(i) for i in t) + "\n")


def quad(name, a, b, c, d):
    """A quad a-b-c-d, counter-clockwise seen from the side it faces,
    as two triangles."""
    write_ply(name, [a, b, c, d], [[0, 1, 2], [0, 2, 3]])


# The room [0, 1]^3, every wall facing inwards.
quad("floor.ply", (0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0))
quad("ceiling.ply", (0, 0, 1), (0, 1, 1), (1, 1, 1), (1, 0, 1))
quad("back.ply", (0, 1, 0), (1, 1, 0), (1, 1, 1), (0, 1, 1))
quad("front.ply", (0, 0, 0), (0, 0, 1), (1, 0, 1), (1, 0, 0))
quad("left.ply", (0, 0, 0), (0, 1, 0), (0, 1, 1), (0, 0, 1))
quad("right.ply", (1, 0, 0), (1, 0, 1), (1, 1, 1), (1, 1, 0))

# The whole room as one mesh (every wall facing inwards), for a single 3D
# grid over a room.
room_v, room_f = [], []
for a, b, c, d in [
    ((0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)),
    ((0, 0, 1), (0, 1, 1), (1, 1, 1), (1, 0, 1)),
    ((0, 1, 0), (1, 1, 0), (1, 1, 1), (0, 1, 1)),
    ((0, 0, 0), (0, 0, 1), (1, 0, 1), (1, 0, 0)),
    ((0, 0, 0), (0, 1, 0), (0, 1, 1), (0, 0, 1)),
    ((1, 0, 0), (1, 0, 1), (1, 1, 1), (1, 1, 0)),
]:
    k = len(room_v)
    room_v += [a, b, c, d]
    room_f += [[k, k + 1, k + 2], [k, k + 2, k + 3]]
write_ply("room.ply", room_v, room_f)

# A unit cube [0, 1]^3 with outward faces (placed by the scene's transform).
cube_v = [(x, y, z) for z in (0, 1) for y in (0, 1) for x in (0, 1)]
cube_f = [
    [0, 2, 3], [0, 3, 1],  # z = 0, facing -z
    [4, 5, 7], [4, 7, 6],  # z = 1
    [0, 1, 5], [0, 5, 4],  # y = 0
    [2, 6, 7], [2, 7, 3],  # y = 1
    [0, 4, 6], [0, 6, 2],  # x = 0
    [1, 3, 7], [1, 7, 5],  # x = 1
]
write_ply("cube.ply", cube_v, cube_f)

print(f"wrote the scene meshes to {out}")
