#!/usr/bin/env bash
# The quality pass and the write phase before and after issue 23 (the
# quality pass measuring a uniform sample by default, `ivga simplify`
# writing at zstd level 3): the base commit's `ivga` and this tree's,
# alternated on one generated scan, so that both see the same minutes of a
# shared machine.
#
#   tools/bench/quality-pass.sh [POINTS [ROUNDS]]
#       POINTS  points of the generated statue (default 20000000: a binary
#               PLY of float xyz and normals, 480 MB, under target/bench/)
#       ROUNDS  rounds (default 3); each runs, in this order, the base's
#               and the new `ivga simplify`, the new one with
#               `--quality-sample all`, then the base's and the new
#               `ivga build`
#   BASE      the commit to compare with (default bc768f5), built in release
#             from `git archive` into target/bench-base/
#   CELL      cell size (default 0.01, the issue's)
#   OUT_DIR   where the CSV goes (default docs/bench/runs/2026-12-24-quality)
#
# Every run follows `cat SCAN > /dev/null` (warm page cache) and writes to
# a temporary file. One CSV row a run (runs.csv): the stage timings the
# `--json` report gives, the wall time and peak RSS (/usr/bin/time), the
# asset's size, the quality figures with their standard errors, and the
# load average at the run's start. summary.md gives each column's median
# per binary and command; machine.txt says where it ran.
set -euo pipefail
cd "$(dirname "$0")/../.."
points=${1:-20000000}
rounds=${2:-3}
base=${BASE:-bc768f5}
cell=${CELL:-0.01}
out_dir=${OUT_DIR:-docs/bench/runs/2026-12-24-quality}

# The base: its sources at `base`, built in a target directory of its own.
# The dependencies' artifacts are copied from ours when it has none (same
# Cargo.lock: cargo then rebuilds only ivga); copied, not hard-linked,
# since cargo rewrites some of its files in place.
base_src=target/bench-base/src-$base
base_target=target/bench-base/target
if [ ! -x "$base_target/release/ivga" ] || [ "$(cat target/bench-base/built 2>/dev/null)" != "$base" ]; then
    rm -rf "$base_src"
    mkdir -p "$base_src" "$base_target/release"
    git archive "$base" | tar -x -C "$base_src"
    if [ -d target/release/deps ] && [ ! -d "$base_target/release/deps" ]; then
        mkdir -p "$base_target/release/deps" "$base_target/release/build" "$base_target/release/.fingerprint"
        find target/release/deps -maxdepth 1 -type f ! -name '*ivga*' -exec cp -a {} "$base_target/release/deps/" \;
        find target/release/build -mindepth 1 -maxdepth 1 ! -name 'ivga-*' -exec cp -a {} "$base_target/release/build/" \;
        find target/release/.fingerprint -mindepth 1 -maxdepth 1 ! -name 'ivga-*' -exec cp -a {} "$base_target/release/.fingerprint/" \;
    fi
    cargo build --release --quiet --manifest-path "$base_src/Cargo.toml" --target-dir "$base_target" --bin ivga
    echo "$base" > target/bench-base/built
fi
cargo build --release --quiet --bin ivga
mkdir -p target/bench-new
cp target/release/ivga target/bench-new/ivga
old=$base_target/release/ivga
new=target/bench-new/ivga

scan=target/bench/statue-$points-float.ply
if [ ! -f "$scan" ]; then
    mkdir -p target/bench
    # The scan of tools/bench/bench-simplify.sh: float xyz and normals, 24
    # bytes a point, with 0.5 mm of noise along the normal.
    "$new" -q generate --shape statue --points "$points" --seed 1 --noise 0.0005 --float -o "$scan"
fi

mkdir -p "$out_dir"
csv=$out_dir/runs.csv
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
{
    echo "Date: $(date -u +%Y-%m-%dT%H:%MZ)"
    echo "Machine: $(nproc) cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)), $(($(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 1024)) GiB RAM, $(uname -sr)"
    echo "Command: tools/bench/quality-pass.sh $points $rounds (BASE=$base CELL=$cell)"
    echo "Base: $base ($old); new: $(git rev-parse --short HEAD)$(git diff --quiet HEAD || echo '+dirty') ($new)"
    echo "Scan: $scan ($(stat -c %s "$scan") bytes, $points points)"
} > "$out_dir/machine.txt"

echo "round,binary,command,quality_sample,load1,wall_s,peak_rss_mib,asset_bytes,pass1_s,surface_s,tree_s,quality_s,quality_points,points,hash_s,bake_layout_s,bake_locator_s,bake_pass_s,bake_fill_s,write_s,total_s,mean_distance_cells,mean_distance_se_cells,max_distance_cells,beyond_one_cell,overlap_fraction" > "$csv"

# run ROUND NAME BINARY COMMAND [ARGS...]
run() {
    local round=$1 name=$2 bin=$3 cmd=$4
    shift 4
    cat "$scan" > /dev/null
    local load
    load=$(cut -d' ' -f1 /proc/loadavg)
    /usr/bin/time -f "%e %M" -o "$tmp/time" "$bin" --json "$cmd" "$scan" --cell "$cell" \
        -o "$tmp/out.ivga" --force "$@" > "$tmp/report.json" 2> "$tmp/err" ||
        { cat "$tmp/err" >&2; exit 1; }
    python3 - "$tmp/report.json" "$tmp/time" "$round" "$name" "$cmd" "${*:-default}" "$load" >> "$csv" <<'EOF'
import json, sys
path, timef, rnd, name, cmd, qs, load = sys.argv[1:]
r = json.load(open(path))
wall, rss = open(timef).read().split()
s = r["simplify"] if cmd == "build" else r
t, q = s["timings"], s["quality"]
b = r.get("bake", {}).get("timings", {}) if cmd == "build" else {}
g = lambda d, k: "" if d.get(k) is None else round(d[k], 4)
row = [rnd, name, cmd, qs.replace(",", " "), load, wall, int(rss) // 1024, r["asset_bytes"],
       g(t, "pass1_s"), g(t, "triangulation_s"), g(t, "tree_s"), g(t, "pass2_s"),
       q["points"], s["clustering"]["points"], g(t, "hash_s"),
       g(b, "layout_s"), g(b, "locator_s"), g(b, "pass2_s"), g(b, "fill_s"),
       g(r, "write_s"), g(r, "total_s"),
       q["mean_distance_cells"], q.get("mean_distance_se_cells", ""), q["max_distance_cells"],
       q["beyond_one_cell"], q["overlap_fraction"]]
print(",".join(str(x) for x in row))
EOF
    tail -1 "$csv"
}

for r in $(seq "$rounds"); do
    run "$r" base "$old" simplify
    run "$r" new "$new" simplify
    run "$r" new "$new" simplify --quality-sample all
    run "$r" base "$old" build
    run "$r" new "$new" build
done

python3 - "$csv" > "$out_dir/summary.md" <<'EOF'
import csv, statistics, sys
rows = list(csv.DictReader(open(sys.argv[1])))
cols = ["quality_s", "quality_points", "write_s", "total_s", "wall_s", "peak_rss_mib", "asset_bytes",
        "pass1_s", "surface_s", "tree_s", "bake_pass_s", "mean_distance_cells", "mean_distance_se_cells",
        "max_distance_cells"]
print("Medians over the rounds (min-max); from runs.csv.\n")
print("| binary | command | quality sample | " + " | ".join(cols) + " |")
print("|" + "---|" * (len(cols) + 3))
keys = []
for r in rows:
    k = (r["binary"], r["command"], r["quality_sample"])
    if k not in keys:
        keys.append(k)
for k in keys:
    mine = [r for r in rows if (r["binary"], r["command"], r["quality_sample"]) == k]
    cells = []
    for c in cols:
        v = [float(r[c]) for r in mine if r[c] != ""]
        cells.append("-" if not v else f"{statistics.median(v):g} ({min(v):g}-{max(v):g})")
    print(f"| {k[0]} | {k[1]} | {k[2]} | " + " | ".join(cells) + " |")
EOF
cat "$out_dir/summary.md"
