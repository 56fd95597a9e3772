#!/usr/bin/env python3
"""What the validity rule buys: one 3D grid of 13 x 14 x 10 vertices over
a whole room (its six walls one mesh) with a scanned statue standing in
it, queried at floor and wall points, with and without the rule, against
the path tracer. Vertices inside the statue see its back faces and are
invalid; interpolated naively they darken the room around it.

Usage: tools/bench/room_grid_validity.py [--sweep target/bench-grid] [--samples 4096]
Needs the statue asset and points of tools/bench/grid_sweep.py (run it first)."""
import argparse
import json
import os
import random
import subprocess

ap = argparse.ArgumentParser()
ap.add_argument("--sweep", default="target/bench-grid")
ap.add_argument("--ivga", default="target/release/ivga")
ap.add_argument("--samples", type=int, default=4096)
a = ap.parse_args()
root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
room = os.path.join(root, "fixtures", "scenes", "room.ply")
statue = os.path.abspath(os.path.join(a.sweep, "statue-20000.ivga"))
out = os.path.join(a.sweep, "room-validity")
os.makedirs(out, exist_ok=True)
scene = os.path.join(out, "scene.toml")
with open(scene, "w") as f:
    f.write(f'[[object]]\nname = "room"\nmesh = "{room}"\nscale = 3\nalbedo = [0.75, 0.75, 0.75]\n'
            'grid = { kind = "3d", resolution = [13, 14, 10] }\n\n'
            f'[[object]]\nname = "statue"\nasset = "{statue}"\ntranslate = [1.5, 1.5, 0.97]\n'
            'albedo = [0.8, 0.75, 0.7]\ngrid = { kind = "none" }\n\n'
            '[[light]]\ntype = "rect"\ncentre = [1.5, 1.5, 2.98]\nedge1 = [0.6, 0, 0]\nedge2 = [0, -0.6, 0]\n'
            'radiance = [15, 15, 15]\n')
rng = random.Random(2)
pts = os.path.join(out, "points.csv")
with open(pts, "w") as f:
    f.write("object,x,y,z,nx,ny,nz\n")
    k = 0
    while k < 80:
        # Floor points around the statue (within 0.8 m of its axis, out of
        # its footprint), where its inside vertices are interpolated.
        x, y = rng.uniform(0.7, 2.3), rng.uniform(0.7, 2.3)
        if abs(x - 1.5) < 0.42 and abs(y - 1.5) < 0.38:
            continue
        f.write(f"room,{x},{y},0,0,0,1\n")
        k += 1
ref = os.path.join(out, "reference.csv")
subprocess.run([a.ivga, "-q", "reference", scene, "--points", pts, "--quantity", "grid", "--samples", "8192",
                "-o", ref, "--force"], check=True)
lit = os.path.join(out, "lit")
subprocess.run([a.ivga, "-q", "light", scene, "-o", lit, "--samples", str(a.samples), "--no-dilate", "--force"],
               check=True)
lum = lambda v: 0.2126 * v[0] + 0.7152 * v[1] + 0.0722 * v[2]
rs = [l.split(",") for l in open(ref).read().splitlines()[1:]]
res = {}
for label, extra in (("validity rule", []), ("naive (every vertex)", ["--ignore-validity"])):
    q = os.path.join(out, "q.csv")
    subprocess.run([a.ivga, "query", lit, "--irradiance", "--points", pts, "-o", q, "--force", *extra], check=True)
    qs = [l.split(",") for l in open(q).read().splitlines()[1:]]
    errs = []
    for x, r in zip(qs, rs):
        e_ref = lum([float(c) for c in r[7:10]])
        if e_ref > 0:
            errs.append((lum([float(c) for c in x[-3:]]) - e_ref) / e_ref)
    res[label] = {"points": len(errs), "rel_rms": (sum(e * e for e in errs) / len(errs)) ** 0.5,
                  "mean": sum(errs) / len(errs)}
print(json.dumps(res, indent=2))
with open(os.path.join(out, "result.json"), "w") as f:
    json.dump(res, f, indent=2)
