#!/usr/bin/env python3
"""Irradiance at surface points: ivga's path tracer against Mitsuba 3.

Usage:
  tools/bench/mitsuba_compare.py SCENE.toml [--ivga target/release/ivga]
      [--points 40] [--spp 4096] [--mitsuba-spp 4096] [--mitsuba-runs 4]
      [--quantity indirect|direct|total] [--max-bounces 8] [--seed 1]
      [--out DIR]

Reads an ivga scene file (objects given as PLY meshes; rect, disk and sky
lights; Mitsuba's irradiance meters ignore point lights, so a scene with
point, spot or directional lights is refused), draws surface points
uniformly by area over the objects' triangles (normal: the triangle's
winding normal), asks `ivga reference` for the irradiance there, builds
the same scene in Mitsuba 3 (`scalar_rgb`) with one `irradiancemeter` on a
tiny disk at each point, and compares.

Estimands matched: `direct` = Mitsuba max_depth 1 (emitters seen straight
from the point); `indirect` = hide_emitters with max_depth = bounces + 1
(light that has bounced at least once); `total` = max_depth = bounces + 1.
Mitsuba's own noise is measured from `--mitsuba-runs` independent seeds
and reported with ivga's standard errors as the noise floor the relative
RMS is to be read against. Writes DIR/points.csv and DIR/summary.json.
Needs `mitsuba` and `numpy` (tools/setup/mitsuba.sh makes a venv).
"""
import argparse
import json
import math
import os
import subprocess
import sys
import time
import tomllib

import numpy as np


def read_ply_mesh(path):
    """Vertices and triangles of an ASCII or binary-LE PLY with faces
    (the fixtures' meshes; enough for this tool)."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header") + len(b"end_header")
    while data[end:end + 1] in (b"\r", b"\n"):
        end += 1
    header = data[:end].decode("ascii").splitlines()
    fmt = next(l.split()[1] for l in header if l.startswith("format"))
    nv = nf = 0
    props = []
    current = None
    for l in header:
        w = l.split()
        if w[:1] == ["element"]:
            current = w[1]
            if current == "vertex":
                nv = int(w[2])
            elif current == "face":
                nf = int(w[2])
        elif w[:1] == ["property"] and current == "vertex":
            props.append(w[-1])
    if fmt != "ascii":
        raise SystemExit(f"{path}: only ASCII PLY meshes are supported by this tool")
    rows = data[end:].decode("ascii").split("\n")
    verts = np.array([[float(x) for x in rows[i].split()[:3]] for i in range(nv)])
    tris = []
    for i in range(nv, nv + nf):
        w = [int(x) for x in rows[i].split()]
        k = w[0]
        idx = w[1:1 + k]
        for j in range(1, k - 1):
            tris.append([idx[0], idx[j], idx[j + 1]])
    return verts, np.array(tris, dtype=np.int64)


def rot(deg):
    rx, ry, rz = (math.radians(d) for d in deg)
    cx, sx, cy, sy, cz, sz = math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry), math.cos(rz), math.sin(rz)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def object_matrix(o):
    m = np.eye(4)
    m[:3, :3] = rot(o.get("rotate", [0, 0, 0])) * float(o.get("scale", 1.0))
    m[:3, 3] = o.get("translate", [0, 0, 0])
    return m


def frame(n):
    n = n / np.linalg.norm(n)
    a = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
    t1 = a - a.dot(n) * n
    t1 /= np.linalg.norm(t1)
    return t1, np.cross(n, t1), n


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("scene")
    ap.add_argument("--ivga", default="target/release/ivga")
    ap.add_argument("--points", type=int, default=40)
    ap.add_argument("--spp", type=int, default=4096)
    ap.add_argument("--mitsuba-spp", type=int, default=4096)
    ap.add_argument("--mitsuba-runs", type=int, default=4)
    ap.add_argument("--ivga-runs", type=int, default=4,
                    help="independent ivga runs (seeds), for its measured error; its own standard "
                         "error over-estimates the Sobol sampler's")
    ap.add_argument("--quantity", default="indirect", choices=["direct", "indirect", "total"])
    ap.add_argument("--max-bounces", type=int, default=8)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default="target/mitsuba-compare")
    a = ap.parse_args()

    import mitsuba as mi
    mi.set_variant("scalar_rgb")
    T = mi.ScalarTransform4f

    os.makedirs(a.out, exist_ok=True)
    scene_dir = os.path.dirname(os.path.abspath(a.scene))
    with open(a.scene, "rb") as f:
        sc = tomllib.load(f)

    rng = np.random.default_rng(a.seed)
    md = {"type": "scene"}
    tris_all = []  # (object name, world triangles)
    for i, o in enumerate(sc.get("object", [])):
        if "mesh" not in o:
            raise SystemExit(f"object {o['name']}: only `mesh` objects are supported by this tool")
        path = os.path.join(scene_dir, o["mesh"])
        v, t = read_ply_mesh(path)
        m = object_matrix(o)
        wv = (m[:3, :3] @ v.T).T + m[:3, 3]
        tris_all.append((o["name"], wv[t]))
        alb = o.get("albedo", [0.8, 0.8, 0.8])
        bsdf = {"type": "diffuse", "reflectance": {"type": "rgb", "value": alb}}
        if o.get("two_sided", True):
            bsdf = {"type": "twosided", "bsdf": bsdf}
        shape = {"type": "ply", "filename": path, "to_world": T(m.tolist()), "bsdf": bsdf, "face_normals": True}
        if any(e > 0 for e in o.get("emission", [0, 0, 0])):
            shape["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": o["emission"]}}
        md[f"obj{i}"] = shape
    black = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0, 0, 0]}}

    def blocker(kind, m, n):
        """ivga's area lights are opaque black shapes; Mitsuba's
        hide_emitters makes an emitter seen straight from the sensor
        transparent instead (a meter facing a light's back then sees
        through it). A black, non-emitting twin just behind each light
        keeps it opaque under hide_emitters, and changes nothing else."""
        b = m.copy()
        b[:3, 3] = b[:3, 3] - n * 1e-5
        return {"type": kind, "to_world": T(b.tolist()), "bsdf": black}
    for i, l in enumerate(sc.get("light", [])):
        k = l["type"]
        if k == "rect":
            e1, e2 = np.array(l["edge1"], float), np.array(l["edge2"], float)
            n = np.cross(e1, e2)
            n /= np.linalg.norm(n)
            m = np.eye(4)
            m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = e1 / 2, e2 / 2, n, l["centre"]
            md[f"light{i}"] = {"type": "rectangle", "to_world": T(m.tolist()), "bsdf": black,
                               "emitter": {"type": "area", "radiance": {"type": "rgb", "value": l["radiance"]}}}
            md[f"blocker{i}"] = blocker("rectangle", m, n)
        elif k == "disk":
            t1, t2, n = frame(np.array(l["normal"], float))
            r = float(l["radius"])
            m = np.eye(4)
            m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = t1 * r, t2 * r, n, l["centre"]
            md[f"light{i}"] = {"type": "disk", "to_world": T(m.tolist()), "bsdf": black,
                               "emitter": {"type": "area", "radiance": {"type": "rgb", "value": l["radiance"]}}}
            md[f"blocker{i}"] = blocker("disk", m, n)
        elif k == "sky":
            md[f"light{i}"] = {"type": "constant", "radiance": {"type": "rgb", "value": l["radiance"]}}
        else:
            raise SystemExit(f"light {i}: type {k} is not compared by this tool (irradiance meters "
                             "ignore delta lights; environment maps use another lat-long convention)")

    # Points uniformly by area over every object's triangles.
    areas = []
    for name, tw in tris_all:
        ar = 0.5 * np.linalg.norm(np.cross(tw[:, 1] - tw[:, 0], tw[:, 2] - tw[:, 0]), axis=1)
        areas.append(ar)
    total = sum(ar.sum() for ar in areas)
    pts = []
    for _ in range(a.points):
        x = rng.random() * total
        for (name, tw), ar in zip(tris_all, areas):
            if x < ar.sum():
                j = min(int(np.searchsorted(np.cumsum(ar), x)), len(ar) - 1)
                tri = tw[j]
                u, w = rng.random(), rng.random()
                if u + w > 1:
                    u, w = 1 - u, 1 - w
                # Keep away from the triangle's edges (a wall's corner).
                u, w = 0.05 + 0.9 * u, 0.05 + 0.9 * w
                p = tri[0] + u * (tri[1] - tri[0]) + w * (tri[2] - tri[0])
                n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
                n /= np.linalg.norm(n)
                pts.append((name, p, n))
                break
            x -= ar.sum()
    csv = os.path.join(a.out, "query.csv")
    with open(csv, "w") as f:
        f.write("object,x,y,z,nx,ny,nz\n")
        for name, p, n in pts:
            f.write(f"{name},{p[0]:.9f},{p[1]:.9f},{p[2]:.9f},{n[0]:.9f},{n[1]:.9f},{n[2]:.9f}\n")

    runs_e, trace_s, paths, rays = [], 0.0, 0, 0
    t0 = time.time()
    for r in range(a.ivga_runs):
        out_csv = os.path.join(a.out, f"ivga-{r}.csv")
        res = subprocess.run([a.ivga, "--json", "reference", a.scene, "--points", csv, "--samples", str(a.spp),
                              "--quantity", a.quantity, "--max-bounces", str(a.max_bounces), "--seed",
                              str(a.seed * 1000 + r), "-o", out_csv, "--force"], capture_output=True, text=True)
        if res.returncode != 0:
            raise SystemExit(res.stderr)
        j = json.loads(res.stdout)
        trace_s += j["trace_s"]
        paths += j["paths"]
        rays += j["rays"]
        rows = [l.split(",") for l in open(out_csv).read().splitlines()[1:]]
        runs_e.append([[float(c) for c in row[7:10]] for row in rows])
        if r == 0:
            ivga_se_own = np.array([[float(c) for c in row[10:13]] for row in rows])
    ivga_s = time.time() - t0
    runs_e = np.array(runs_e)
    ivga_e = runs_e.mean(axis=0)
    ivga_se = (runs_e.std(axis=0, ddof=1) / math.sqrt(a.ivga_runs) if a.ivga_runs > 1
               else ivga_se_own / math.sqrt(1))
    ivga_json = {"trace_s": trace_s, "paths_per_s": paths / trace_s, "rays_per_s": rays / trace_s}

    base = mi.load_dict(md)
    max_depth = 1 if a.quantity == "direct" else a.max_bounces + 1
    integ = mi.load_dict({"type": "path", "max_depth": max_depth, "hide_emitters": a.quantity == "indirect"})
    mits = np.zeros((a.mitsuba_runs, len(pts), 3))
    radius = 1e-4
    t0 = time.time()
    for i, (name, p, n) in enumerate(pts):
        t1, t2, nn = frame(n)
        m = np.eye(4)
        m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = t1 * radius, t2 * radius, nn, p + nn * 1e-5
        meter = mi.load_dict({
            "type": "disk", "to_world": T(m.tolist()),
            "sensor": {"type": "irradiancemeter",
                       "film": {"type": "hdrfilm", "width": 1, "height": 1, "rfilter": {"type": "box"},
                                "pixel_format": "rgb"}},
        })
        for r in range(a.mitsuba_runs):
            img = mi.render(base, sensor=meter.sensor(), integrator=integ, spp=a.mitsuba_spp,
                            seed=1000 * r + i)
            mits[r, i] = np.array(img).reshape(-1)[:3]
    mits_s = time.time() - t0
    m_mean = mits.mean(axis=0)
    m_se = mits.std(axis=0, ddof=1) / math.sqrt(a.mitsuba_runs) if a.mitsuba_runs > 1 else np.zeros_like(m_mean)

    lum = lambda c: 0.2126 * c[..., 0] + 0.7152 * c[..., 1] + 0.0722 * c[..., 2]
    ref = lum(m_mean)
    keep = ref > 1e-3 * np.median(ref)
    rel = (lum(ivga_e) - ref) / np.where(ref > 0, ref, 1)
    rel_rgb = (ivga_e - m_mean) / np.where(m_mean > 0, m_mean, 1)
    floor = np.sqrt((lum(ivga_se) ** 2 + lum(m_se) ** 2)) / np.where(ref > 0, ref, 1)
    summary = {
        "scene": a.scene, "quantity": a.quantity, "max_bounces": a.max_bounces,
        "points": int(keep.sum()), "points_dropped_dark": int((~keep).sum()),
        "ivga_spp": a.spp * a.ivga_runs, "mitsuba_spp": a.mitsuba_spp * a.mitsuba_runs,
        # ivga's own standard error of one run against the spread of its
        # runs' means (scaled to one run): > 1 means it over-estimates.
        "ivga_se_own_over_measured": float(np.mean(lum(ivga_se_own[keep]))
                                           / max(np.mean(lum(ivga_se[keep])) * math.sqrt(a.ivga_runs), 1e-30)),
        "rel_rms_luminance": float(np.sqrt(np.mean(rel[keep] ** 2))),
        "rel_rms_rgb": float(np.sqrt(np.mean(rel_rgb[keep] ** 2))),
        "mean_rel_bias_luminance": float(np.mean(rel[keep])),
        "noise_floor_rms": float(np.sqrt(np.mean(floor[keep] ** 2))),
        "ivga_trace_s": ivga_json["trace_s"], "ivga_paths_per_s": ivga_json["paths_per_s"],
        "ivga_rays_per_s": ivga_json["rays_per_s"], "ivga_wall_s": ivga_s,
        "mitsuba_s": mits_s,
        # Equal error per second: the work each renderer needs for a given
        # variance, as (relative variance x seconds) with both variances
        # measured from independent runs; > 1 means ivga needs less.
        "efficiency_ratio_ivga_over_mitsuba": float(
            (np.mean((lum(m_se[keep]) / ref[keep]) ** 2) * mits_s)
            / max(np.mean((lum(ivga_se[keep]) / ref[keep]) ** 2) * ivga_json["trace_s"], 1e-30)),
        "mitsuba_paths_per_s": len(pts) * a.mitsuba_spp * a.mitsuba_runs / mits_s,
    }
    with open(os.path.join(a.out, "points.csv"), "w") as f:
        f.write("object,x,y,z,nx,ny,nz,ivga_r,ivga_g,ivga_b,ivga_se_lum,mitsuba_r,mitsuba_g,mitsuba_b,mitsuba_se_lum,rel_lum\n")
        for i, (name, p, n) in enumerate(pts):
            f.write(",".join([name] + [f"{x:.6g}" for x in (*p, *n, *ivga_e[i], lum(ivga_se[i]), *m_mean[i],
                                                           lum(m_se[i]), rel[i])]) + "\n")
    with open(os.path.join(a.out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
