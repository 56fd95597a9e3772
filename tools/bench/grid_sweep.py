#!/usr/bin/env python3
"""Accuracy against speed for the Irradiance Vector Grids, on a scanned
statue standing in a Cornell-style room (docs/light.md, "the curve").

Usage: tools/bench/grid_sweep.py [--points 2000000] [--out target/bench-grid]
       [--quick] [--ivga target/release/ivga]

1. Generates a statue scan (`ivga generate --shape statue`, exact normals)
   and builds simplified assets of it at several triangle counts
   (`ivga build --triangles N`, with normal-map tiles).
2. Scenes: the fixture room scaled to 3 m (PLY walls, coloured albedos, a
   one-sided rectangle light under the ceiling) with the statue on the
   floor, once per simplified asset and once as the full-resolution scan
   (`scan = ...`, one triangle a point).
3. For each setting (grid cell, samples per vertex, mesh resolution)
   `ivga light` precomputes the grids; recorded: precompute time, grid
   bytes, the relative RMS of the grids' irradiance at surface points
   (statue points are scan points with their exact normals, room points
   drawn on the walls) against `ivga reference --quantity grid` on the
   full-resolution scene, and the mean CIE ΔE 1976 between images shaded
   with those grids and with the full-resolution model's grids
   (`ivga reference --camera --grids`, the same traced direct light),
   and against the fully path-traced image.
4. The paper's comparison: grids precomputed on the simplified model
   against grids precomputed on the full model, ΔE and time ratio.
5. Precompute time of the statue's grid at the paper's sizes 13x14x10 and
   10x20x10.
Writes OUT/results.json, OUT/table.md and OUT/curve.png.
"""
import argparse
import json
import os
import random
import subprocess
import sys
import time

ap = argparse.ArgumentParser()
ap.add_argument("--points", type=int, default=2_000_000)
ap.add_argument("--out", default="target/bench-grid")
ap.add_argument("--ivga", default="target/release/ivga")
ap.add_argument("--quick", action="store_true", help="fewer settings and samples (a smoke run)")
a = ap.parse_args()
os.makedirs(a.out, exist_ok=True)
here = os.path.dirname(os.path.abspath(__file__))
root = os.path.dirname(os.path.dirname(here))
fixtures = os.path.join(root, "fixtures", "scenes")
py = sys.executable


def run(*args, json_out=False):
    t = time.time()
    r = subprocess.run([a.ivga, *(["--json"] if json_out else ["-q"]), *args], capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"ivga {' '.join(args)}: {r.stderr}")
    return (json.loads(r.stdout) if json_out else None), time.time() - t


scan = os.path.join(a.out, f"statue-{a.points}.ply")
if not os.path.exists(scan):
    run("generate", "--shape", "statue", "--points", str(a.points), "--seed", "1", "--float", "-o", scan)
meshes = [5000, 20000] if a.quick else [5000, 20000, 80000]
for n in meshes:
    asset = os.path.join(a.out, f"statue-{n}.ivga")
    if not os.path.exists(asset):
        run("build", scan, "--triangles", str(n), "-o", asset)

# The statue's bounds are about +-0.35 x +-0.32 x +-0.97: standing on the
# floor in the middle of the 3 m room.
lift = [1.5, 1.5, 0.97]
walls = [("floor", [0.75] * 3), ("ceiling", [0.75] * 3), ("back", [0.75] * 3), ("front", [0.75] * 3),
         ("left", [0.63, 0.065, 0.05]), ("right", [0.14, 0.45, 0.091])]


def scene(path, statue_source, statue_grid=None, cell=None):
    s = ""
    for name, albedo in walls:
        grid = f'grid = {{ kind = "2d"{", cell = " + str(cell * 2) if cell else ""} }}\n'
        s += (f'[[object]]\nname = "{name}"\nmesh = "{fixtures}/{name}.ply"\nscale = 3\n'
              f'albedo = {albedo}\n{grid}\n')
    sg = statue_grid or (f"cell = {cell}" if cell else "")
    s += (f'[[object]]\nname = "statue"\n{statue_source}\ntranslate = {lift}\nalbedo = [0.8, 0.75, 0.7]\n'
          f'{"grid = { " + sg + " }" if sg else ""}\n\n'
          '[[light]]\ntype = "rect"\ncentre = [1.5, 1.5, 2.98]\nedge1 = [0.6, 0, 0]\nedge2 = [0, -0.6, 0]\n'
          'radiance = [15, 15, 15]\n\n'
          '[[camera]]\nname = "main"\nposition = [1.5, 0.1, 1.2]\ntarget = [1.5, 1.5, 0.9]\nup = [0, 0, 1]\n'
          'fov = 60\nwidth = 160\nheight = 160\n')
    with open(path, "w") as f:
        f.write(s)
    return path


full_source = f'scan = "{os.path.abspath(scan)}"\ntriangles = {a.points}'
full_scene = scene(os.path.join(a.out, "full.toml"), full_source)

# Query points: scan points on the statue (exact normals) and points on
# the walls, in scene coordinates.
rng = random.Random(1)
pts_path = os.path.join(a.out, "points.csv")
if not os.path.exists(pts_path):
    with open(scan, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    import struct
    rec = 24
    n = (len(data) - end) // rec
    rows = []
    # A scan point lies on the true surface, which the meshes approximate
    # to within about a cell: half of the points would sit just inside
    # the traced statue and see its inside. Each point is moved 1 cm out
    # along its exact normal (the irradiance changes little over 1 cm).
    push = 0.01
    for i in rng.sample(range(n), 60):
        x, y, z, nx, ny, nz = struct.unpack_from("<6f", data, end + i * rec)
        x, y, z = x + push * nx, y + push * ny, z + push * nz
        rows.append(f"statue,{x + lift[0]},{y + lift[1]},{z + lift[2]},{nx},{ny},{nz}")
    planes = {"floor": ((0, 0, 0), (0, 0, 1)), "back": ((0, 3, 0), (0, -1, 0)), "left": ((0, 0, 0), (1, 0, 0)),
              "right": ((3, 0, 0), (-1, 0, 0)), "ceiling": ((0, 0, 3), (0, 0, -1)), "front": ((0, 0, 0), (0, 1, 0))}
    for name, (o, nrm) in planes.items():
        for _ in range(10):
            u, v = rng.uniform(0.1, 2.9), rng.uniform(0.1, 2.9)
            p = [u, v, 0] if nrm[2] else ([0, u, v] if nrm[0] else [u, 0, v])
            p = [p[i] if nrm[i] == 0 else o[i] for i in range(3)]
            # Floor points under the statue are inside it: keep them out.
            if name == "floor" and abs(p[0] - 1.5) < 0.45 and abs(p[1] - 1.5) < 0.45:
                continue
            rows.append(f"{name},{p[0]},{p[1]},{p[2]},{nrm[0]},{nrm[1]},{nrm[2]}")
    with open(pts_path, "w") as f:
        f.write("object,x,y,z,nx,ny,nz\n" + "\n".join(rows) + "\n")

ref_samples = 2048 if a.quick else 8192
ref_csv = os.path.join(a.out, "reference.csv")
if not os.path.exists(ref_csv):
    run("reference", full_scene, "--points", pts_path, "--quantity", "grid", "--samples", str(ref_samples),
        "-o", ref_csv, "--force")
ref_img = os.path.join(a.out, "reference.exr")
if not os.path.exists(ref_img):
    run("reference", full_scene, "--camera", "main", "--samples", "256" if a.quick else "1024", "-o", ref_img,
        "--force")


def lum(v):
    return 0.2126 * v[0] + 0.7152 * v[1] + 0.0722 * v[2]


def accuracy(lit, reconstruction="harmonics"):
    out = os.path.join(a.out, "q.csv")
    run("query", lit, "--irradiance", "--points", pts_path, "--reconstruction", reconstruction, "-o", out,
        "--force")
    qs = [l.split(",") for l in open(out).read().splitlines()[1:]]
    rs = [l.split(",") for l in open(ref_csv).read().splitlines()[1:]]
    errs = {"all": [], "statue": []}
    for x, r in zip(qs, rs):
        e_ref = lum([float(c) for c in r[7:10]])
        e = lum([float(c) for c in x[-3:]])
        if e_ref <= 0:
            continue
        d = (e - e_ref) / e_ref
        errs["all"].append(d)
        if x[0] == "statue":
            errs["statue"].append(d)
    rms = lambda v: (sum(x * x for x in v) / len(v)) ** 0.5
    return rms(errs["all"]), rms(errs["statue"])


def delta_e(img_a, img_b):
    r = subprocess.run([py, os.path.join(here, "image_delta_e.py"), img_a, img_b], capture_output=True, text=True,
                       check=True)
    return json.loads(r.stdout)["mean_delta_e"]


def shade(lit, name):
    img = os.path.join(a.out, f"{name}.exr")
    run("reference", full_scene, "--camera", "main", "--grids", lit, "--samples", "64", "-o", img, "--force")
    return img


results = []


def setting(label, scene_file, samples, extra=()):
    lit = os.path.join(a.out, "lit-" + label)
    j, wall = run("light", scene_file, "-o", lit, "--samples", str(samples), "--force", *extra, json_out=True)
    grid_bytes = sum(g["bytes"] for g in j["grids"])
    statue = next(g for g in j["grids"] if g["object"] == "statue")
    rms_all, rms_statue = accuracy(lit)
    img = shade(lit, "shaded-" + label)
    row = {"label": label, "samples": samples, "precompute_s": j["light_s"], "load_s": j["load_s"],
           "statue_grid_s": statue["seconds"], "statue_dims": statue["dims"], "grid_bytes": grid_bytes,
           "rel_rms_all": rms_all, "rel_rms_statue": rms_statue, "image": img,
           "delta_e_vs_path_traced": delta_e(ref_img, img),
           "compact_error_p95": max(g["compact_error"][1] for g in j["grids"])}
    for rec in ("paper", "balanced"):
        r_all, r_statue = accuracy(lit, rec)
        row[f"rel_rms_all_{rec}"] = r_all
        row[f"rel_rms_statue_{rec}"] = r_statue
    results.append(row)
    print(json.dumps(row), flush=True)
    return row


base_samples = 256 if a.quick else 1024
full = setting("full", full_scene, base_samples)
for n in meshes:
    s = scene(os.path.join(a.out, f"simplified-{n}.toml"), f'asset = "{os.path.abspath(os.path.join(a.out, f"statue-{n}.ivga"))}"')
    setting(f"mesh-{n}", s, base_samples)
default_mesh = 20000
simp = os.path.join(a.out, f"simplified-{default_mesh}.toml")
for samples in ([64] if a.quick else [256, 4096]):
    setting(f"samples-{samples}", simp, samples)
for cell in ([0.25] if a.quick else [0.25, 0.12, 0.03]):
    s = scene(os.path.join(a.out, f"cell-{cell}.toml"),
              f'asset = "{os.path.abspath(os.path.join(a.out, f"statue-{default_mesh}.ivga"))}"', cell=cell)
    setting(f"cell-{cell}", s, base_samples)
for dims in ([13, 14, 10], [10, 20, 10]):
    s = scene(os.path.join(a.out, f"paper-{dims[0]}x{dims[1]}x{dims[2]}.toml"),
              f'asset = "{os.path.abspath(os.path.join(a.out, f"statue-{default_mesh}.ivga"))}"',
              statue_grid=f"resolution = {dims}")
    setting(f"paper-{dims[0]}x{dims[1]}x{dims[2]}", s, base_samples)

for r in results:
    r["delta_e_vs_full_grids"] = delta_e(full["image"], r["image"])
    r["speedup_vs_full"] = full["precompute_s"] / r["precompute_s"]
with open(os.path.join(a.out, "results.json"), "w") as f:
    json.dump(results, f, indent=2)
with open(os.path.join(a.out, "table.md"), "w") as f:
    f.write("| setting | samples/vertex | statue grid | precompute s | speed-up vs full | grid bytes | rel. RMS all | rel. RMS statue | statue, paper's weights | ΔE vs full-model grids | ΔE vs path traced |\n")
    f.write("|---|---|---|---|---|---|---|---|---|---|---|\n")
    for r in results:
        d = "x".join(str(x) for x in r["statue_dims"])
        f.write(f"| {r['label']} | {r['samples']} | {d} | {r['precompute_s']:.1f} | {r['speedup_vs_full']:.2f} | "
                f"{r['grid_bytes']} | {100 * r['rel_rms_all']:.1f}% | {100 * r['rel_rms_statue']:.1f}% | "
                f"{100 * r['rel_rms_statue_paper']:.1f}% | "
                f"{r['delta_e_vs_full_grids']:.2f} | {r['delta_e_vs_path_traced']:.2f} |\n")
print(open(os.path.join(a.out, "table.md")).read())
try:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for r in results:
        ax[0].scatter(r["precompute_s"], 100 * r["rel_rms_all"])
        ax[0].annotate(r["label"], (r["precompute_s"], 100 * r["rel_rms_all"]), fontsize=7)
        ax[1].scatter(r["precompute_s"], r["delta_e_vs_path_traced"])
        ax[1].annotate(r["label"], (r["precompute_s"], r["delta_e_vs_path_traced"]), fontsize=7)
    ax[0].set_xlabel("precompute time (s)")
    ax[0].set_ylabel("relative RMS irradiance vs path tracer (%)")
    ax[1].set_xlabel("precompute time (s)")
    ax[1].set_ylabel("mean CIE ΔE 1976 vs path-traced image")
    for x in ax:
        x.set_xscale("log")
        x.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, "curve.png"), dpi=110)
except ImportError:
    print("matplotlib missing: no plot (tools/setup/mitsuba.sh installs it)")
