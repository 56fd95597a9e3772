#!/usr/bin/env python3
"""The size/appearance curve's rows, table and plot (tools/bench/asset_curve.sh).

Input: the JSON reports of `ivga simplify`, `ivga bake` or `ivga build`
(`--json --measure`) and of `ivga appearance --views all --json`; output: one
CSV row per asset, a Markdown table and a PNG (asset bytes against close-up
mean ΔE, one series per scan and mesh resolution, the Pareto front marked).
Memory: the CSV and one report at a time. One thread.

    asset_curve.py header
    asset_curve.py row KEY=VALUE... --build B.json [--simplify S.json] --appearance A.json
    asset_curve.py table CURVE.csv [--scan NAME]
    asset_curve.py plot CURVE.csv OUT.png

`row` reads: the asset's bytes; build time (simplify + bake, or the build's
own total, without the --measure pass); the baked normals' angle to the
points' normals (median, p95); each view's mean and p95 ΔE. "Close-up" is
the mean over the close-up views of both light sets; a scan too small for
a close-up (its full view already shows more than a pixel a texel) has
none, and then the full view stands in for it (`closeup_from` says which).

The plot needs matplotlib (tools/setup/python.sh --plot).
"""
import csv
import json
import sys

COLUMNS = [
    "scan", "scan_points", "scan_bytes", "label", "target_triangles", "triangles",
    "tiles", "tile_codec", "mesh_codec", "asset_bytes", "ratio", "texels",
    "build_s", "baked_median_deg", "baked_p95_deg",
    "full_mean", "full_p95", "full_grazing_mean", "full_grazing_p95",
    "closeup_mean", "closeup_p95", "closeup_worst_mean", "closeups", "closeup_from",
    "full_px_per_texel",
]


def load(path):
    with open(path) as f:
        return json.load(f)


def row(args):
    fields, files = {}, {}
    it = iter(args)
    for a in it:
        if a.startswith("--"):
            files[a[2:]] = next(it)
        else:
            k, v = a.split("=", 1)
            fields[k] = v
    b = load(files["build"])
    s = load(files["simplify"]) if "simplify" in files else b.get("simplify")
    app = load(files["appearance"])
    simplify_s = 0.0
    if "simplify" in files:
        # `ivga simplify`'s own report: its whole run.
        simplify_s = s["total_s"]
    build_s = simplify_s + b["total_s"] - (b.get("measure_s") or 0.0)
    acc = (b.get("accuracy") or {}).get("baked") or {}
    views = {v["name"]: v for v in app["views"]}

    def de(name, key):
        v = views.get(name)
        return v["delta_e"][key] if v else ""

    close = [v for v in app["views"] if v["kind"] != "full"]
    if close:
        closeup_from = "closeups"
        means = [v["delta_e"]["mean"] for v in close]
        p95s = [v["delta_e"]["p95"] for v in close]
    else:
        closeup_from = "full"
        full = [v for v in app["views"] if v["kind"] == "full"]
        means = [v["delta_e"]["mean"] for v in full]
        p95s = [v["delta_e"]["p95"] for v in full]
    full_ppt = (views.get("full-studio") or {}).get("pixels_per_texel", {}).get("tiles")
    scan_bytes = int(fields["scan_bytes"])
    asset_bytes = b["asset_bytes"]
    out = dict(fields)
    if fields.get("tiles") == "preset":
        lo, hi = b["bake"]["res_min"], b["bake"]["res_max"]
        out["tiles"] = f"{lo}" if lo == hi else f"{lo}..{hi}"
    out.update({
        "scan_points": s["clustering"]["points"],
        "target_triangles": s.get("target_triangles") or "",
        "triangles": s["quality"]["triangles"],
        "asset_bytes": asset_bytes,
        "ratio": f"{asset_bytes / scan_bytes:.4f}",
        "texels": b["bake"]["texels"],
        "build_s": f"{build_s:.2f}",
        "baked_median_deg": fmt(acc.get("median_deg", "")),
        "baked_p95_deg": fmt(acc.get("p95_deg", "")),
        "full_mean": fmt(de("full-studio", "mean")),
        "full_p95": fmt(de("full-studio", "p95")),
        "full_grazing_mean": fmt(de("full-grazing", "mean")),
        "full_grazing_p95": fmt(de("full-grazing", "p95")),
        "closeup_mean": fmt(sum(means) / len(means)),
        "closeup_p95": fmt(sum(p95s) / len(p95s)),
        "closeup_worst_mean": fmt(max(means)),
        "closeups": len(close) // 2,
        "closeup_from": closeup_from,
        "full_px_per_texel": fmt(full_ppt) if full_ppt else "",
    })
    w = csv.DictWriter(sys.stdout, COLUMNS, lineterminator="\n")
    w.writerow({k: out.get(k, "") for k in COLUMNS})


def fmt(x):
    return f"{x:.3f}" if isinstance(x, float) else x


def num(x):
    """A CSV number as the table shows it (two decimals), or as found."""
    try:
        return f"{float(x):.2f}"
    except ValueError:
        return x


def read(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def pareto(rows):
    """The rows no other row beats on both bytes and close-up mean ΔE."""
    front = []
    for r in rows:
        b, e = int(r["asset_bytes"]), float(r["closeup_mean"])
        beaten = any(
            int(o["asset_bytes"]) <= b and float(o["closeup_mean"]) <= e
            and (int(o["asset_bytes"]) < b or float(o["closeup_mean"]) < e)
            for o in rows
        )
        if not beaten:
            front.append(r)
    return front


def table(args):
    rows = read(args[0])
    if "--scan" in args:
        rows = [r for r in rows if r["scan"] == args[args.index("--scan") + 1]]
    front = {id(r) for r in pareto(rows)}
    print("| scan | run | triangles | tiles | tile codec | mesh | MB | % of scan | build s | "
          "baked median/p95 deg | full ΔE mean/p95 | close-up ΔE mean/p95 (worst) | Pareto |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        mb = int(r["asset_bytes"]) / 1e6
        print(f"| {r['scan']} | {r['label']} | {r['triangles']} | {r['tiles']} | {r['tile_codec']} | "
              f"{r['mesh_codec']} | {mb:.2f} | {100 * float(r['ratio']):.1f} | {r['build_s']} | "
              f"{num(r['baked_median_deg'])}/{num(r['baked_p95_deg'])} | {r['full_mean']}/{r['full_p95']} | "
              f"{r['closeup_mean']}/{r['closeup_p95']} ({r['closeup_worst_mean']})"
              f"{'' if r['closeup_from'] == 'closeups' else ' full'} | "
              f"{'*' if id(r) in front else ''} |")


def plot(args):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = read(args[0])
    scans = sorted({r["scan"] for r in rows})
    fig, axes = plt.subplots(1, len(scans), figsize=(6.5 * len(scans), 5), squeeze=False)
    for ax, scan in zip(axes[0], scans):
        rs = [r for r in rows if r["scan"] == scan]
        scan_bytes = int(rs[0]["scan_bytes"])
        series = {}
        for r in rs:
            key = (int(r["triangles"]), r["tile_codec"], r["mesh_codec"])
            series.setdefault(key, []).append(r)
        for (tri, codec, mesh), pts in sorted(series.items()):
            pts.sort(key=lambda r: int(r["asset_bytes"]))
            xs = [int(r["asset_bytes"]) / 1e6 for r in pts]
            ys = [float(r["closeup_mean"]) for r in pts]
            style = "-o" if mesh == "compact" else ":s"
            ax.plot(xs, ys, style, ms=4, label=f"{tri} tri, {codec}, {mesh}")
            for r, x, y in zip(pts, xs, ys):
                ax.annotate(r["tiles"], (x, y), fontsize=7, xytext=(2, 2),
                            textcoords="offset points")
        front = sorted(pareto(rs), key=lambda r: int(r["asset_bytes"]))
        ax.plot([int(r["asset_bytes"]) / 1e6 for r in front],
                [float(r["closeup_mean"]) for r in front],
                "k--", lw=1.5, label="Pareto front", zorder=0)
        ax.scatter([int(r["asset_bytes"]) / 1e6 for r in front],
                   [float(r["closeup_mean"]) for r in front],
                   s=80, facecolors="none", edgecolors="k", zorder=3)
        ax.axvline(0.1 * scan_bytes / 1e6, color="r", lw=1, ls="-.",
                   label="10% of the binary scan")
        ax.axhline(1.0, color="g", lw=1, ls="-.", label="close-up mean ΔE 1")
        ax.set_xscale("log")
        ax.set_xlabel("asset MB (log)")
        ax.set_ylabel("close-up mean ΔE 1976")
        ax.set_title(f"{scan} ({scan_bytes / 1e6:.1f} MB binary scan)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(args[1], dpi=110)


def main():
    cmd, rest = sys.argv[1], sys.argv[2:]
    if cmd == "header":
        print(",".join(COLUMNS))
    elif cmd == "row":
        row(rest)
    elif cmd == "table":
        table(rest)
    elif cmd == "plot":
        plot(rest)
    else:
        sys.exit(f"unknown command {cmd!r}: expected header, row, table or plot")


if __name__ == "__main__":
    main()
