#!/usr/bin/env python3
"""Open3D's vertex clustering beside ivga's, for tools/bench/bench-simplify.sh.

    open3d_simplify.py ORIGINAL.ply IVGA_MESH.ply

ORIGINAL.ply is the input mesh; IVGA_MESH.ply is ivga's mesh as written by
`ivga extract --mesh` (binary PLY, positions relative to the origin named
in its `comment ivga origin X Y Z` line). For each of Open3D 0.20's two
contractions (Average, its default; Quadric, Lindstrom's minimiser) the
voxel size is bisected (in log space) until `simplify_vertex_clustering`
gives the triangle count closest to ivga's (within 0.1%, or the closest
of 30 steps). Then ONE measurer, Open3D's
RaycastingScene.compute_distance (exact unsigned distance to the nearest
triangle), takes every vertex of the ORIGINAL mesh to each simplified mesh.
Prints one JSON object.
"""
import json
import sys
import time

import numpy as np
import open3d as o3d


def read_ivga_ply(path):
    """The mesh `ivga extract --mesh` writes, in world coordinates."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    origin = np.zeros(3)
    nv = nt = 0
    colours = False
    for line in header:
        w = line.split()
        if w[:3] == ["comment", "ivga", "origin"]:
            origin = np.array([float(x) for x in w[3:6]])
        elif w[:2] == ["element", "vertex"]:
            nv = int(w[2])
        elif w[:2] == ["element", "face"]:
            nt = int(w[2])
        elif w[:3] == ["property", "uchar", "red"]:
            colours = True
    vdt = [("p", "<f4", 3), ("n", "<f4", 3)] + ([("c", "u1", 4)] if colours else [])
    fdt = [("k", "u1"), ("i", "<u4", 3), ("page", "<u4"), ("slot", "<u4")]
    v = np.frombuffer(data, dtype=np.dtype(vdt), count=nv, offset=end)
    t = np.frombuffer(data, dtype=np.dtype(fdt), count=nt, offset=end + v.nbytes)
    m = o3d.geometry.TriangleMesh()
    m.vertices = o3d.utility.Vector3dVector(v["p"].astype(np.float64) + origin)
    m.triangles = o3d.utility.Vector3iVector(t["i"].astype(np.int32))
    return m


def distances(mesh, points):
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))
    d = scene.compute_distance(o3d.core.Tensor(points, dtype=o3d.core.Dtype.Float32))
    d = d.numpy().astype(np.float64)
    return {"mean": float(d.mean()), "max": float(d.max()), "rms": float(np.sqrt((d * d).mean()))}


def match(original, target, contraction):
    """Bisects the voxel size for the triangle count closest to `target`."""
    bb = original.get_axis_aligned_bounding_box()
    diag = float(np.linalg.norm(bb.get_extent()))
    lo, hi = np.log(diag * 1e-5), np.log(diag)
    best = None
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        v = float(np.exp(mid))
        s = original.simplify_vertex_clustering(voxel_size=v, contraction=contraction)
        n = len(s.triangles)
        if best is None or abs(n - target) < abs(best[1] - target):
            best = (v, n, s)
        if abs(n - target) <= target // 1000:
            break
        # Larger voxels, fewer triangles.
        if n > target:
            lo = mid
        else:
            hi = mid
    return best


def main():
    original = o3d.io.read_triangle_mesh(sys.argv[1])
    ivga = read_ivga_ply(sys.argv[2])
    pts = np.asarray(original.vertices)
    target = len(ivga.triangles)
    out = {
        "tool": "open3d " + o3d.__version__,
        "original": sys.argv[1],
        "original_vertices": len(pts),
        "original_triangles": len(original.triangles),
        "ivga": {"triangles": target, "vertices": len(ivga.vertices), "distance": distances(ivga, pts)},
    }
    for name, c in [
        ("average", o3d.geometry.SimplificationContraction.Average),
        ("quadric", o3d.geometry.SimplificationContraction.Quadric),
    ]:
        t0 = time.perf_counter()
        v, n, s = match(original, target, c)
        t1 = time.perf_counter()
        out["open3d_" + name] = {
            "voxel": v,
            "triangles": n,
            "vertices": len(s.vertices),
            "bisection_seconds": t1 - t0,
            "distance": distances(s, pts),
        }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
