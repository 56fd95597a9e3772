#!/usr/bin/env bash
# Pass 2 of `ivga bake`, two (or more) builds alternated: on a shared VM
# the same binary's speed moves by up to 40% from minute to minute, so a
# change is only measured against the code before it in the same minutes.
#
#   tools/bench/bench-pass2-ab.sh ROUNDS MESH SCAN BIN...
#       ROUNDS  rounds; each runs every BIN once, in the order given
#       MESH    the asset to bake (`ivga simplify SCAN --cell 0.005`)
#       SCAN    the scan (e.g. bench-data/statue-20000000-bin.ply)
#       BIN     `ivga` binaries (copies of target/release/ivga of each
#               commit: `git worktree add` + `cargo build --release`)
#
# Every run follows `cat SCAN > /dev/null` (warm page cache, as the issue
# asks) and bakes to a temporary file with the default settings. Prints a
# line a run (pass 2 seconds and Mpoints/s, CPU-ns a point of pass 2, the
# locator phase, the whole bake, peak RSS, the load average at its start),
# then per binary the median and range of each, and whether its assets
# were byte-identical to the first binary's (`cmp`).
set -euo pipefail
[ $# -ge 4 ] || { sed -n '2,18p' "$0" >&2; exit 2; }
rounds=$1 mesh=$2 scan=$3
shift 3
bins=("$@")
for b in "${bins[@]}"; do [ -x "$b" ] || { echo "$b: not an executable" >&2; exit 2; }; done
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
runs=$tmp/runs.tsv
for r in $(seq "$rounds"); do
    for i in "${!bins[@]}"; do
        b=${bins[$i]}
        cat "$scan" > /dev/null
        load=$(cut -d' ' -f1 /proc/loadavg)
        /usr/bin/time -f "%e %M" -o "$tmp/time" "$b" --json bake "$mesh" --scan "$scan" \
            -o "$tmp/out-$i.ivga" --force > "$tmp/report.json" 2> "$tmp/err" ||
            { cat "$tmp/err" >&2; exit 1; }
        same=-
        if [ "$i" -gt 0 ]; then cmp -s "$tmp/out-0.ivga" "$tmp/out-$i.ivga" && same=yes || same=NO; fi
        read -r wall rss < "$tmp/time"
        python3 - "$tmp/report.json" "$i" "$wall" "$rss" "$load" "$same" >> "$runs" <<'EOF'
import json, sys
path, i, wall, rss, load, same = sys.argv[1:]
b = json.load(open(path))["bake"]
t, n = b["timings"], b["splat"]["points"]
cpu = t.get("pass2_cpu_s") or 0.0
print("\t".join(str(x) for x in [i, round(t["pass2_s"], 3), round(n / 1e6 / t["pass2_s"], 2),
      round(cpu * 1e9 / max(n, 1)), round(t["locator_s"], 2), wall, int(rss) // 1024, load, same]))
EOF
        tail -1 "$runs" | awk -v b="$b" -F'\t' '{printf "%s  pass2 %.2f s %.2f Mpoints/s %d CPU-ns/pt  locator %.2f s  whole %s s  peak %d MiB  load %s  identical %s\n", b, $2, $3, $4, $5, $6, $7, $8, $9}'
    done
done
python3 - "$runs" "${bins[@]}" <<'EOF'
import sys, statistics
rows = [l.rstrip("\n").split("\t") for l in open(sys.argv[1])]
bins = sys.argv[2:]
cols = [("pass 2 s", 1), ("Mpoints/s", 2), ("CPU-ns/pt", 3), ("locator s", 4), ("whole s", 5), ("peak MiB", 6)]
print("\nbinary | " + " | ".join(c for c, _ in cols) + " | identical to the first")
for i, b in enumerate(bins):
    mine = [r for r in rows if r[0] == str(i)]
    cells = []
    for _, k in cols:
        v = [float(r[k]) for r in mine]
        cells.append(f"{statistics.median(v):g} ({min(v):g}-{max(v):g})")
    same = "-" if i == 0 else ("yes" if all(r[8] == "yes" for r in mine) else "NO")
    print(f"{b} | " + " | ".join(cells) + f" | {same}")
EOF
