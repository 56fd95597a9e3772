#!/usr/bin/env bash
# Pass 1 (issue 4) over many rounds, for a machine whose speed moves from
# run to run: one run says little on a shared VM, where the same binary
# gives 25 to 45 Mpoints/s at 20M points. Each round runs, in this order
# and each after `cat FILE > /dev/null`:
#
#   Open3D   read_point_cloud + voxel_down_sample(CELL)  (tools/bench/open3d_read.py)
#   ivga     ivga --json simplify FILE --cell CELL        (timings.pass1_s)
#   example  cluster_throughput FILE CELL                 (pass 1 alone)
#
# and prints one row; then the median, lowest and highest of each column,
# and the ratio ivga / Open3D of each round (the issue's "measured in the
# same run") with its median. Markdown on stdout; nothing is written to
# docs/ (paste the table there with the date and machine).
#
#   tools/bench/bench-pass1-runs.sh [FILE [ROUNDS]]
#       FILE     default bench-data/statue-20000000-bin.ply (see
#                tools/bench/bench_generate.sh); ROUNDS default 9
#   CELL         default 0.005
#   OPEN3D_PY    default .venv-open3d/bin/python (tools/setup/open3d.sh);
#                OPEN3D=0 skips Open3D (the 200M file needs ~20 GiB there)
#
# About 40 s a round at 20M points (Open3D 7-9 s, `ivga simplify` with
# its quality pass 25 s, the example 1 s).
set -euo pipefail
cd "$(dirname "$0")/../.."
file=${1:-bench-data/statue-20000000-bin.ply}
rounds=${2:-9}
cell=${CELL:-0.005}
py=${OPEN3D_PY:-.venv-open3d/bin/python}
open3d=${OPEN3D:-1}
[ -f "$file" ] || { echo "$file: no such file (see tools/bench/bench_generate.sh)" >&2; exit 1; }
if [ "$open3d" != 0 ] && [ ! -x "$py" ]; then
  echo "no Open3D python at $py (run tools/setup/open3d.sh, set OPEN3D_PY, or OPEN3D=0)" >&2
  exit 1
fi
cargo build --release --quiet --bin ivga --example cluster_throughput
ivga=target/release/ivga
example=target/release/examples/cluster_throughput
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

echo "Pass 1, $rounds rounds: \`tools/bench/bench-pass1-runs.sh $file $rounds\` ($(git rev-parse --short HEAD), $(date -u '+%Y-%m-%d %H:%M') UTC, $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs))."
echo
echo "| round | load (1 min) | Open3D s | Open3D Mpts/s | ivga simplify pass 1 s | Mpts/s | / Open3D | cluster_throughput Mpts/s | its CPU ns a point | its sys s |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for r in $(seq "$rounds"); do
  load=$(cut -d' ' -f1 /proc/loadavg)
  o3d_s=""
  if [ "$open3d" != 0 ]; then
    cat "$file" >/dev/null
    "$py" tools/bench/open3d_read.py "$file" "$cell" >"$tmp/o3d.json"
    o3d_s=$(python3 -c "import json; print(json.load(open('$tmp/o3d.json'))['total_seconds'])")
  fi
  cat "$file" >/dev/null
  "$ivga" --json simplify "$file" -o "$tmp/p.ivga" --cell "$cell" --force >"$tmp/p.json"
  cat "$file" >/dev/null
  /usr/bin/time -f "%U %S" -o "$tmp/ct.time" "$example" "$file" "$cell" >"$tmp/ct.out"
  python3 - "$tmp/p.json" "$tmp/ct.out" "$tmp/ct.time" "$r" "$load" "$o3d_s" <<'EOF'
import json, re, sys
p, ct, ct_time, r, load, o3d = sys.argv[1:7]
rep = json.load(open(p))
points = rep["clustering"]["points"]
s1 = rep["timings"]["pass1_s"]
line = open(ct).read()
secs = float(re.search(r"in ([0-9.]+) s", line).group(1))
user, sys_s = map(float, open(ct_time).read().split())
cells = [
    r, load,
    "%.2f" % float(o3d) if o3d else "-",
    "%.2f" % (points / 1e6 / float(o3d)) if o3d else "-",
    "%.3f" % s1, "%.1f" % (points / 1e6 / s1),
    "%.1fx" % (float(o3d) / s1) if o3d else "-",
    "%.1f" % (points / 1e6 / secs),
    "%.1f" % ((user + sys_s) / points * 1e9),
    "%.2f" % sys_s,
]
print("| " + " | ".join(cells) + " |", flush=True)
EOF
done | tee "$tmp/rows.md"
python3 - "$tmp/rows.md" <<'EOF'
import statistics, sys
rows = [[c.strip() for c in l.strip().strip("|").split("|")] for l in open(sys.argv[1]) if l.startswith("|")]
# Column, its index in a row, and the issue's goal for it.
cols = [("Open3D Mpts/s", 3, None), ("ivga simplify pass 1 Mpts/s", 5, 30.0),
        ("ivga / Open3D", 6, 10.0), ("cluster_throughput Mpts/s", 7, 30.0)]
print()
print("| column | median | lowest | highest | rounds at 30 Mpts/s or more (10x for the ratio) |")
print("|---|---|---|---|---|")
for name, i, goal in cols:
    v = [float(r[i].rstrip("x")) for r in rows if r[i] != "-"]
    if not v:
        continue
    ok = "-" if goal is None else "%d of %d" % (sum(x >= goal for x in v), len(v))
    print("| %s | %.1f | %.1f | %.1f | %s |" % (name, statistics.median(v), min(v), max(v), ok))
EOF
