#!/usr/bin/env python3
"""Compares the normal-map tiles of two .ivga assets baked on one mesh.

Decodes both assets' OCT16 texels with the independent reader
(tools/ivga_read.py, from the spec alone) and prints how many texels
differ and the angle between the two normals where they do; then the
tiles that differ most.

    python3 tools/dev/compare_tiles.py A.ivga B.ivga

Needs numpy and zstandard (tools/setup/python.sh). Exit status 2 when
the assets do not have the same pages and tile resolutions.
"""

import os
import sys

import numpy as np

# The reader lives one folder up, in tools/.
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import ivga_read  # noqa: E402


def main(argv):
    if len(argv) != 3:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    a, b = ivga_read.read(argv[1]), ivga_read.read(argv[2])
    if sorted(a["tiles"]) != sorted(b["tiles"]):
        print("the assets have different tile pages", file=sys.stderr)
        return 2
    total = differing = 0
    angles = []
    per_tile = []
    for page in sorted(a["tiles"]):
        ta, tb = a["tiles"][page]["texels"], b["tiles"][page]["texels"]
        if ta.shape != tb.shape:
            print(f"page {page}: shapes {ta.shape} and {tb.shape}", file=sys.stderr)
            return 2
        ne = np.any(ta != tb, axis=-1)
        total += ne.size
        differing += int(ne.sum())
        if not ne.any():
            continue
        na, nb = ivga_read.oct_decode(ta[ne]), ivga_read.oct_decode(tb[ne])
        cos = np.clip(np.sum(na.astype(np.float64) * nb, axis=-1), -1.0, 1.0)
        angles.append(np.degrees(np.arccos(cos)))
        for slot in np.nonzero(ne.any(axis=(1, 2)))[0]:
            per_tile.append((int(ne[slot].sum()), page, int(slot)))
    print(f"texels {total}, differing {differing} ({100.0 * differing / max(total, 1):.4f}%)")
    if angles:
        d = np.concatenate(angles)
        print(
            "angle where they differ, deg: median %.4f, 99th percentile %.3f, max %.2f; over 1 deg: %d"
            % (np.median(d), np.percentile(d, 99), d.max(), int((d > 1.0).sum()))
        )
        per_tile.sort(reverse=True)
        print(f"tiles differing: {len(per_tile)}; most texels: " + ", ".join(
            f"page {p} slot {s} ({n})" for n, p, s in per_tile[:5]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
