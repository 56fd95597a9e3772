#!/usr/bin/env python3
"""Checks the screenshots tools/dev/view-smoke.sh took of `ivga view`.

Input: the smoke folder holding `both.png`, `direct.png`, `indirect.png`,
`probes.png`, `residency.png`, `help.png` (screenshots of the window, in
that key order) and `render-both.png`, `render-direct.png`,
`render-indirect.png` (`ivga render` of the same camera and size). Each
image is read through ImageMagick's `convert` as 8-bit PPM. Output: one
line per check on stdout, `ok` or `FAIL`, and exit status 1 when any
failed. Memory: a few images of W x H x 3 floats. One thread.

The bounds, and why:
- not blank: the standard deviation of the screenshot's L* (CIE 1976)
  exceeds 5. The lit room shows a white ceiling, a red and a green wall
  and a box (L* from about 20 to over 90); a blank or uniform frame has 0.
- not garbage: mean CIE ΔE 1976 against `ivga render` of the same scene,
  camera, size and light, below the overlay's rows, at most 1. Both come
  from the same forward pass; they differ by the swapchain's sRGB
  rounding against `linear_to_srgb8`'s (at most one level, ΔE < 0.5) and
  by depth ties where the window's near and far planes differ from
  `ivga render`'s. A wrong camera, a wrong exposure or a garbled frame
  lands far above (tens).
- the keys acted: probe view differs from the plain frame on at least 1%
  of the pixels (ΔE > 2; thousands of probes are drawn) and shows magenta
  (the box's grid has invalid vertices); indirect light alone differs from
  both lights on at least 1% of the pixels (the direct light is most of
  the room's light; without the grid atlas the indirect frame is black);
  and each of direct, indirect and both matches `ivga render --light` of
  its own mode (above), which a key that did nothing would fail; the
  residency overlay
  and the help text each differ from the plain frame on at least 1% of the
  pixels below the status lines.
"""

import subprocess
import sys
from pathlib import Path

import numpy as np

# Rows the overlay's panel covers at the top of the window without the help
# (up to 6 lines of the 5 x 7 font at scale 2 on an 18-pixel line, from
# y = 8, with its margin), with room.
OVERLAY_ROWS = 120


def read(path):
    ppm = subprocess.run(
        ["convert", str(path), "-depth", "8", "ppm:-"], check=True, capture_output=True
    ).stdout
    # P6, width, height, maxval, each separated by one whitespace byte.
    fields, rest = [], ppm
    while len(fields) < 4:
        rest = rest.lstrip()
        end = min(i for i in (rest.find(b" "), rest.find(b"\n")) if i >= 0)
        fields.append(rest[:end])
        rest = rest[end:]
    rest = rest[1:]
    w, h = int(fields[1]), int(fields[2])
    return np.frombuffer(rest[: w * h * 3], dtype=np.uint8).reshape(h, w, 3)


def lab(img):
    """8-bit sRGB -> CIE L*a*b* (D65), as src/render/color.rs converts."""
    c = img.astype(np.float64) / 255.0
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    m = np.array(
        [
            [0.4124564, 0.3575761, 0.1804375],
            [0.2126729, 0.7151522, 0.0721750],
            [0.0193339, 0.1191920, 0.9503041],
        ]
    )
    xyz = lin @ m.T / np.array([0.95047, 1.0, 1.08883])
    d = 6.0 / 29.0
    f = np.where(xyz > d**3, np.cbrt(xyz), xyz / (3 * d * d) + 4.0 / 29.0)
    return np.stack(
        [116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]), 200 * (f[..., 1] - f[..., 2])],
        axis=-1,
    )


def delta_e(a, b):
    return np.linalg.norm(lab(a) - lab(b), axis=-1)


def main(folder):
    d = Path(folder)
    shots = {n: read(d / f"{n}.png") for n in ["both", "direct", "indirect", "probes", "residency", "help"]}
    failed = 0

    def check(ok, what):
        nonlocal failed
        print(f"{'ok  ' if ok else 'FAIL'} {what}")
        failed += 0 if ok else 1

    both = shots["both"]
    spread = lab(both)[OVERLAY_ROWS:, :, 0].std()
    check(spread > 5.0, f"both: not blank (std of L* {spread:.1f} > 5)")
    for light in ["both", "direct", "indirect"]:
        ref = read(d / f"render-{light}.png")
        shot = shots[light]
        if ref.shape != shot.shape:
            check(False, f"{light}: screenshot {shot.shape} and render {ref.shape} differ in size")
            continue
        de = delta_e(shot[OVERLAY_ROWS:], ref[OVERLAY_ROWS:])
        check(
            de.mean() <= 1.0,
            f"{light}: mean ΔE {de.mean():.3f} (p99 {np.percentile(de, 99):.2f}) against ivga render <= 1",
        )
    below = slice(OVERLAY_ROWS, None)
    changed = (delta_e(shots["probes"][below], both[below]) > 2).mean()
    check(changed >= 0.01, f"probes: {100 * changed:.1f}% of pixels differ from the plain frame (>= 1%)")
    p = shots["probes"].astype(int)
    magenta = ((p[..., 0] > 200) & (p[..., 1] < 60) & (p[..., 2] > 200)).sum()
    check(magenta > 0, f"probes: {magenta} magenta pixels (invalid vertices marked)")
    changed = (delta_e(shots["indirect"][below], both[below]) > 2).mean()
    check(changed >= 0.01, f"indirect: {100 * changed:.1f}% of pixels differ from both lights (>= 1%)")
    changed = (delta_e(shots["residency"][below], both[below]) > 2).mean()
    check(changed >= 0.01, f"residency: {100 * changed:.1f}% of pixels differ from the plain frame (>= 1%)")
    changed = (delta_e(shots["help"][below], both[below]) > 2).mean()
    check(changed >= 0.01, f"help: {100 * changed:.1f}% of pixels differ from the plain frame (>= 1%)")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
