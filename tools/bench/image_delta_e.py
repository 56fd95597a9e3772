#!/usr/bin/env python3
"""Mean and p95 CIE ΔE 1976 between two linear-RGB EXR images of one
camera (e.g. `ivga reference --camera`), and an optional heat map.

Usage: image_delta_e.py REFERENCE.exr TEST.exr [--out diff.png] [--max 5]

Both images are scaled by the same exposure, the one that puts the
reference's 99th-percentile luminance at Y = 1 (the display's white),
then converted from linear Rec. 709 / sRGB primaries (D65) to CIE Lab.
Pixels where both images are black (background) are left out. Needs
mitsuba (for reading EXR) and numpy: tools/setup/mitsuba.sh."""
import argparse
import json

import numpy as np


def read(path):
    import mitsuba as mi
    mi.set_variant("scalar_rgb")
    return np.array(mi.Bitmap(path).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, False))


def lab(rgb):
    m = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
    xyz = rgb @ m.T
    white = m.sum(axis=1)
    t = xyz / white
    d = 6 / 29
    f = np.where(t > d ** 3, np.cbrt(np.maximum(t, 0)), t / (3 * d * d) + 4 / 29)
    return np.stack([116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]), 200 * (f[..., 1] - f[..., 2])], -1)


ap = argparse.ArgumentParser()
ap.add_argument("reference")
ap.add_argument("test")
ap.add_argument("--out")
ap.add_argument("--max", type=float, default=5.0)
a = ap.parse_args()
ref, test = read(a.reference), read(a.test)
if ref.shape != test.shape:
    raise SystemExit(f"{a.reference} is {ref.shape}, {a.test} is {test.shape}")
y = ref @ np.array([0.2126, 0.7152, 0.0722])
k = 1.0 / max(np.percentile(y, 99), 1e-12)
de = np.linalg.norm(lab(ref * k) - lab(test * k), axis=-1)
mask = (ref.sum(-1) > 0) | (test.sum(-1) > 0)
out = {"mean_delta_e": float(de[mask].mean()), "p95_delta_e": float(np.percentile(de[mask], 95)),
       "pixels": int(mask.sum()), "exposure": float(k)}
if a.out:
    import mitsuba as mi
    t = np.clip(de / a.max, 0, 1)
    heat = np.stack([t, 1 - np.abs(2 * t - 1), 1 - t], -1) * mask[..., None]
    mi.util.write_bitmap(a.out, (heat * 255).astype(np.uint8))
    out["heat_map"] = a.out
print(json.dumps(out))
