#!/usr/bin/env python3
"""The variance gain of Owen-scrambled Sobol over independent random
numbers at equal cost: `ivga reference` run with several seeds per
sampler on the same points; per point the spread of the runs' means.

Usage: tools/bench/sampler_gain.py SCENE.toml POINTS.csv [--ivga BIN]
       [--samples 64,256,1024] [--seeds 8] [--quantity indirect]
Prints, per sample count, each sampler's median relative variance over
the points, the median of the per-point variance ratios (random over
Sobol), each sampler's trace time, and the gain at equal cost (variance
ratio times the time ratio)."""
import argparse
import json
import statistics
import subprocess
import tempfile

ap = argparse.ArgumentParser()
ap.add_argument("scene")
ap.add_argument("points")
ap.add_argument("--ivga", default="target/release/ivga")
ap.add_argument("--samples", default="64,256,1024")
ap.add_argument("--seeds", type=int, default=8)
ap.add_argument("--quantity", default="indirect")
a = ap.parse_args()

rows = []
with tempfile.TemporaryDirectory() as tmp:
    for n in [int(x) for x in a.samples.split(",")]:
        res = {}
        for sampler in ("random", "sobol"):
            runs, secs = [], 0.0
            for seed in range(a.seeds):
                out = f"{tmp}/{sampler}-{n}-{seed}.csv"
                r = subprocess.run([a.ivga, "--json", "reference", a.scene, "--points", a.points, "--samples",
                                    str(n), "--quantity", a.quantity, "--sampler", sampler, "--seed",
                                    str(seed + 1), "-o", out, "--force"], capture_output=True, text=True,
                                   check=True)
                secs += json.loads(r.stdout)["trace_s"]
                lines = open(out).read().splitlines()[1:]
                runs.append([sum(float(c) for c in l.split(",")[-6:-3]) / 3 for l in lines])
            # Per point: the variance of the runs' means, relative to the
            # point's mean squared.
            rel_var = [statistics.variance(v) / statistics.mean(v) ** 2 if statistics.mean(v) > 0 else None
                       for v in zip(*runs)]
            res[sampler] = (rel_var, secs)
        pairs = [(r, s) for r, s in zip(res["random"][0], res["sobol"][0]) if r is not None and s]
        ratios = sorted(r / s for r, s in pairs)
        rows.append({"samples": n, "points": len(pairs),
                     "random_median_rel_var": statistics.median(r for r, _ in pairs),
                     "sobol_median_rel_var": statistics.median(s for _, s in pairs),
                     "median_variance_ratio": statistics.median(ratios),
                     "random_s": res["random"][1], "sobol_s": res["sobol"][1],
                     "efficiency_gain": statistics.median(ratios) * res["random"][1] / res["sobol"][1]})
        print(json.dumps(rows[-1]))
