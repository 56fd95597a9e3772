#!/usr/bin/env python3
"""Error of the GPU renderer's disk lights: the irradiance of the regular
16-gon of the disk's area (src/render/gpu/shaders/forward.wgsl) against the
disk's own (a 2048-gon), by Lambert's polygon formula, at points of a plane
facing the disk. Disk radius 1; h is the height of the disk above the
point's plane, d the point's distance from the disk's axis (both in
radii). Prints a Markdown table of the relative error. Stdlib only.

    python3 tools/bench/disk_polygon_error.py
"""
import math


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def dot(a, b):
    return sum(x * y for x, y in zip(a, b))


def polygon_irradiance(pts, n):
    """Lambert: E / L = 1/2 |sum angle(q_i, q_i+1) n . unit(q_i x q_i+1)|."""
    s = 0.0
    for i, a in enumerate(pts):
        b = pts[(i + 1) % len(pts)]
        c = cross(a, b)
        length = math.sqrt(dot(c, c))
        s += math.atan2(length, dot(a, b)) * dot(n, c) / length
    return 0.5 * abs(s)


def disk(sides, radius, d, h):
    step = 2 * math.pi / sides
    return [(radius * math.cos(step * k) - d, radius * math.sin(step * k), h) for k in range(sides)]


def main():
    sides = 16
    step = 2 * math.pi / sides
    equal_area = math.sqrt(step / math.sin(step))
    heights = [0.05, 0.1, 0.2, 0.5, 1, 2, 5]
    offsets = [0, 0.5, 0.9, 1.2, 2]
    up = (0.0, 0.0, 1.0)
    print("| h \\ d | " + " | ".join(f"{d:g}" for d in offsets) + " |")
    print("|---" * (len(offsets) + 1) + "|")
    for h in heights:
        row = []
        for d in offsets:
            approx = polygon_irradiance(disk(sides, equal_area, d, h), up)
            exact = polygon_irradiance(disk(2048, 1.0, d, h), up)
            row.append(f"{100 * (approx / exact - 1):+.3f}%")
        print(f"| {h:g} | " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()
