#!/usr/bin/env python3
"""Plots the bake's accuracy curve as a self-contained SVG (no dependencies).

Input: a TSV written by tools/bench/bench-bake.sh, one row per setting:
label, texels per point, median deg, p95 deg, asset MB, bake s.
Output: two panels over texels per point (log scale): the median and 95th
percentile angle (with the issue's 1 and 5 degree bounds), and the asset
size and bake time.

    python3 tools/bench/plot_curve.py CURVE.tsv OUT.svg
"""
import math
import sys


def main():
    rows = []
    with open(sys.argv[1]) as f:
        for line in f:
            parts = line.rstrip("\n").split("\t")
            if len(parts) == 6:
                rows.append((parts[0], *map(float, parts[1:])))
    rows = [r for r in rows if r[1] > 0]
    if not rows:
        sys.exit("no rows to plot")
    rows.sort(key=lambda r: r[1])
    W, H, M = 900, 360, 60
    pw = (W - 3 * M) / 2
    ph = H - 2 * M
    xs = [math.log10(r[1]) for r in rows]
    x0, x1 = min(xs) - 0.1, max(xs) + 0.1

    def px(x, panel):
        return M + panel * (pw + M) + (x - x0) / (x1 - x0) * pw

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="12">',
           '<rect width="100%" height="100%" fill="white"/>']

    def panel(idx, series, ymax, ylabel, bounds=()):
        def py(y):
            return M + ph - y / ymax * ph
        out.append(f'<rect x="{px(x0, idx):.1f}" y="{M}" width="{pw:.1f}" height="{ph}" fill="none" stroke="black"/>')
        for k in range(6):
            y = ymax * k / 5
            out.append(f'<text x="{px(x0, idx) - 6:.1f}" y="{py(y) + 4:.1f}" text-anchor="end">{y:.3g}</text>')
        for d in range(math.floor(x0), math.ceil(x1) + 1):
            for m in (1, 2, 5):
                x = d + math.log10(m)
                if x0 <= x <= x1:
                    out.append(f'<line x1="{px(x, idx):.1f}" x2="{px(x, idx):.1f}" y1="{M + ph}" y2="{M + ph + 4}" stroke="black"/>')
                    out.append(f'<text x="{px(x, idx):.1f}" y="{M + ph + 16}" text-anchor="middle">{10 ** x:g}</text>')
        out.append(f'<text x="{px((x0 + x1) / 2, idx):.1f}" y="{H - 14}" text-anchor="middle">texels per point (log)</text>')
        out.append(f'<text x="{px(x0, idx):.1f}" y="{M - 10}">{ylabel}</text>')
        for y, text in bounds:
            out.append(f'<line x1="{px(x0, idx):.1f}" x2="{px(x1, idx):.1f}" y1="{py(y):.1f}" y2="{py(y):.1f}" stroke="#999" stroke-dasharray="4 3"/>')
            out.append(f'<text x="{px(x1, idx) - 4:.1f}" y="{py(y) - 4:.1f}" text-anchor="end" fill="#666">{text}</text>')
        for n, (col, colour, name) in enumerate(series):
            pts = " ".join(f"{px(math.log10(r[1]), idx):.1f},{py(r[col]):.1f}" for r in rows)
            out.append(f'<polyline points="{pts}" fill="none" stroke="{colour}" stroke-width="2"/>')
            for r in rows:
                out.append(f'<circle cx="{px(math.log10(r[1]), idx):.1f}" cy="{py(r[col]):.1f}" r="3" fill="{colour}"/>')
            out.append(f'<text x="{px(x0, idx) + 8:.1f}" y="{M + 16 + 14 * n}" fill="{colour}">{name}</text>')

    emax = max(max(r[3] for r in rows), 5.5) * 1.1
    panel(0, [(2, "#1f77b4", "median angle (deg)"), (3, "#d62728", "95th percentile (deg)")], emax,
          "angle to the points' normals, degrees", [(1, "1 deg"), (5, "5 deg")])
    smax = max(max(r[4] for r in rows), max(r[5] for r in rows)) * 1.1
    panel(1, [(4, "#2ca02c", "asset size (MB)"), (5, "#9467bd", "pass 2 + fill (s)")], smax, "asset MB, bake seconds")
    out.append("</svg>")
    with open(sys.argv[2], "w") as f:
        f.write("\n".join(out) + "\n")


if __name__ == "__main__":
    main()
