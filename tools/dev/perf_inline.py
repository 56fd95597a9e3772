#!/usr/bin/env python3
"""Where a window of a `perf record` went, by inlined function.

Release builds inline nearly all of pass 2 into a few symbols, so
`perf report --sort sym` says little. This maps each sample's address
through `addr2line -i` (the inline chain, from the debug info the release
profile keeps) and counts the samples by one frame of that chain.

    perf record -F 2000 -o P.data target/release/ivga --json bake MESH --scan SCAN -o OUT --force
    python3 tools/dev/perf_inline.py P.data target/release/ivga [DEPTH] [WINDOW]

DEPTH   0 (default): the innermost frame; 1: its caller; ... Negative: the
        outermost |DEPTH| frames, outermost last ("a < b": a is inlined
        into b), e.g. -2 for the parts of each real function.
WINDOW  FIRST[,LAST]: only the samples from the first one whose symbol
        contains FIRST to the last one whose symbol contains LAST (default
        `route_fixed,locate_group`: pass 2 of a bake of binary records).

Samples outside the binary are counted by their DSO and symbol. Needs perf,
addr2line and readelf (binutils).
"""
import collections
import re
import subprocess
import sys


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    data, binary = sys.argv[1], sys.argv[2]
    depth = int(sys.argv[3]) if len(sys.argv) > 3 else 0
    window = (sys.argv[4] if len(sys.argv) > 4 else "route_fixed,locate_group").split(",")
    name = binary.split("/")[-1]

    script = subprocess.run(["perf", "script", "-i", data, "-F", "time,ip,sym,dso"],
                            capture_output=True, text=True, check=True).stdout
    rows = []
    for line in script.splitlines():
        f = line.split()
        if len(f) < 3:
            continue
        rows.append((float(f[0].rstrip(":")), f[1], " ".join(f[2:-1]), f[-1]))

    # The binary is position-independent: a sample's address less the
    # mapping's start, plus the file offset it maps, plus the executable
    # segment's address less its offset, is the address in the file.
    mmaps = subprocess.run(["perf", "script", "-i", data, "--show-mmap-events"],
                           capture_output=True, text=True, check=True).stdout
    base = None
    for line in mmaps.splitlines():
        if "PERF_RECORD_MMAP" in line and line.rstrip().endswith(binary) and "r-xp" in line:
            m = re.search(r"\[(0x[0-9a-f]+)\((0x[0-9a-f]+)\) @ (0x[0-9a-f]+|0)", line)
            if m:
                base = int(m.group(1), 16) - int(m.group(3), 16)
                break
    delta = 0
    for line in subprocess.run(["readelf", "-lW", binary], capture_output=True, text=True,
                               check=True).stdout.splitlines():
        f = line.split()
        if f and f[0] == "LOAD" and "E" in f[-2]:
            delta = int(f[2], 16) - int(f[1], 16)
    base = (base or 0) - delta

    def ours(dso):
        return name in dso

    rows = [(t, hex(int(ip, 16) - base) if ours(dso) else ip, sym, dso)
            for t, ip, sym, dso in rows]
    starts = [r[0] for r in rows if window[0] in r[2]]
    ends = [r[0] for r in rows if window[-1] in r[2]]
    if not starts or not ends:
        sys.exit(f"no samples in {window[0]} or {window[-1]}")
    lo, hi = min(starts), max(ends)
    rows = [r for r in rows if lo <= r[0] <= hi]

    addresses = sorted({r[1] for r in rows if ours(r[3])})
    out = subprocess.run(["addr2line", "-e", binary, "-i", "-f", "-C", "-a"] + addresses,
                         capture_output=True, text=True, check=True).stdout.splitlines()
    chains, at, i = {}, None, 0
    while i < len(out):
        if out[i].startswith("0x"):
            at = int(out[i], 16)
            chains[at] = []
            i += 1
            continue
        chains[at].append(out[i].split("::")[-1])
        i += 2  # the function, then its file:line

    count = collections.Counter()
    for _, ip, sym, dso in rows:
        if not ours(dso):
            count[f"[{dso.split('/')[-1].strip('()')}] {sym[:40]}"] += 1
            continue
        chain = chains.get(int(ip, 16)) or ["?"]
        if depth >= 0:
            count[chain[min(depth, len(chain) - 1)]] += 1
        else:
            count[" < ".join(chain[max(0, len(chain) + depth):])] += 1
    n = sum(count.values())
    print(f"{n} samples from {lo:.3f} to {hi:.3f} s ({hi - lo:.2f} s)")
    for key, v in count.most_common(40):
        print(f"{100 * v / n:5.1f}%  {key}")


if __name__ == "__main__":
    main()
