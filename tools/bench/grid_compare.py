#!/usr/bin/env python3
"""The grids' irradiance against the path tracer at surface points.

Usage: tools/bench/grid_compare.py LIT_DIR POINTS.csv REFERENCE.csv [--ivga BIN]
  LIT_DIR        a folder written by `ivga light`
  POINTS.csv     rows object,x,y,z,nx,ny,nz (e.g. mitsuba_compare.py's query.csv)
  REFERENCE.csv  `ivga reference SCENE --points POINTS.csv --quantity grid` output
Prints the relative RMS of the luminance over all points and per object,
and the share of points whose cell had an invalid corner."""
import argparse
import json
import math
import subprocess
import tempfile

ap = argparse.ArgumentParser()
ap.add_argument("lit")
ap.add_argument("points")
ap.add_argument("reference")
ap.add_argument("--ivga", default="target/release/ivga")
a = ap.parse_args()
lum = lambda v: 0.2126 * v[0] + 0.7152 * v[1] + 0.0722 * v[2]
with tempfile.NamedTemporaryFile(suffix=".csv") as t:
    subprocess.run([a.ivga, "query", a.lit, "--irradiance", "--points", a.points, "-o", t.name, "--force"],
                   check=True)
    q = [l.split(",") for l in open(t.name).read().splitlines()[1:]]
r = [l.split(",") for l in open(a.reference).read().splitlines()[1:]]
per, allerr, invalid = {}, [], 0
for a_, b in zip(q, r):
    eq, er = lum([float(x) for x in a_[-3:]]), lum([float(x) for x in b[7:10]])
    if er <= 0:
        continue
    e = (eq - er) / er
    allerr.append(e)
    per.setdefault(a_[0], []).append(e)
    invalid += a_[-4] != "true"
rms = lambda es: math.sqrt(sum(x * x for x in es) / len(es))
print(json.dumps({"points": len(allerr), "rel_rms": rms(allerr), "with_invalid_corner": invalid,
                  "per_object": {k: {"points": len(v), "rel_rms": rms(v)} for k, v in per.items()}}, indent=2))
