#!/usr/bin/env python3
"""Times Open3D's point cloud reader on one file, for tools/bench/bench-ingest.sh.

Prints one JSON line: seconds, points, MB/s, Mpoints/s and peak resident
memory (ru_maxrss), so the comparison runs in the same shell as ivga's.
Optionally also runs voxel_down_sample (the simplification benchmark).
"""
import json
import os
import resource
import sys
import time

import open3d as o3d


def main():
    path = sys.argv[1]
    voxel = float(sys.argv[2]) if len(sys.argv) > 2 else None
    t0 = time.perf_counter()
    pcd = o3d.io.read_point_cloud(path)
    t1 = time.perf_counter()
    n = len(pcd.points)
    out = {
        "tool": "open3d " + o3d.__version__,
        "file": path,
        "bytes": os.path.getsize(path),
        "points": n,
        "read_seconds": t1 - t0,
        "read_mb_per_s": os.path.getsize(path) / 1e6 / (t1 - t0),
        "read_mpoints_per_s": n / 1e6 / (t1 - t0),
    }
    if voxel:
        down = pcd.voxel_down_sample(voxel)
        t2 = time.perf_counter()
        out["voxel"] = voxel
        out["voxel_points"] = len(down.points)
        out["total_seconds"] = t2 - t0
        out["total_mpoints_per_s"] = n / 1e6 / (t2 - t0)
    out["peak_rss_bytes"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    print(json.dumps(out))


if __name__ == "__main__":
    main()
