#!/usr/bin/env python3
"""Plots a tile-streaming run of examples/gpu_stream.rs as a PNG.

Input: the example's JSON lines (one object a frame, then a summary).
Output: resident bytes over time against the pool and the budget, with
the phases (the still close-up until full detail, then the orbit) marked,
and the pages visible and visible-and-resident on a second panel.

    python3 tools/bench/plot_stream.py FRAMES.jsonl OUT.png
"""
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    frames, summary = [], None
    with open(sys.argv[1]) as f:
        for line in f:
            o = json.loads(line)
            if "summary" in o:
                summary = o["summary"]
            else:
                frames.append(o)
    if not frames or summary is None:
        sys.exit("no frames or no summary")
    t = [o["t_s"] for o in frames]
    mib = 1 << 20
    resident = [o["counters"]["resident_bytes"] / mib for o in frames]
    visible = [o["counters"]["pages_visible"] for o in frames]
    vis_res = [o["counters"]["pages_visible_resident"] for o in frames]
    uploaded = [o["counters"]["bytes_uploaded"] / mib for o in frames]
    evicted = [o["counters"]["pages_evicted"] for o in frames]
    fig, (a, b) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    a.plot(t, resident, label="resident tile pages")
    a.plot(t, uploaded, label="uploaded so far", color="tab:purple", lw=1)
    a.axhline(summary["budget_bytes"] / mib, color="r", ls="--", label="--gpu-budget")
    a.axhline(summary["tiles_bytes"] / mib, color="k", ls=":", label="all tiles (raw, as stored)")
    for ax in (a, b):
        if summary.get("full_detail_s"):
            ax.axvline(summary["full_detail_s"], color="g", ls="-.", lw=1)
        ax.axvline(summary["first_frame_s"], color="0.5", ls="-.", lw=1)
    a.set_ylabel("MiB on the device")
    a.legend(loc="center right", fontsize=8)
    a.set_title(
        "%s: %d pages, pool of %d (%.0f MiB); first frame %.2f s, full detail %.2f s"
        % (summary["asset"].split("/")[-1], summary["pages"], summary["pages_capacity"],
           summary["pool_bytes"] / mib, summary["first_frame_s"], summary["full_detail_s"] or -1),
        fontsize=9,
    )
    b.plot(t, visible, label="pages in the frustum")
    b.plot(t, vis_res, label="of them resident")
    b.plot(t, evicted, label="evicted so far", color="tab:red", lw=1)
    b.set_xlabel("seconds since start (still close-up, then orbit)")
    b.set_ylabel("pages")
    b.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(sys.argv[2], dpi=110)


if __name__ == "__main__":
    main()
