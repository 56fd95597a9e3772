#!/usr/bin/env bash
# Normal-map bake benchmark (issue 5), results to docs/bench/runs/DATE-HOST/bake.md
# (the accuracy curve beside it as bake-curve.svg):
#
#  (a) pass 2 (the bake's streaming pass: locate + splat) throughput and
#      peak memory on large binary PLY files with normals, against the
#      issue's model (tile memory + 256 MiB), the same at every size;
#  (b) the accuracy of the baked normals (angle to the points' exact
#      normals at their projections) against the texel size, with the bake
#      time and asset size of each setting, on one mesh of a statue;
#  (c) the same angles on real scans: the bunny range scans (bun.conf) and
#      lucy_vtk.ply (normals from its own faces), from ../shared/data.
#
#   tools/bench/bench-bake.sh [FILE ...]
#       default: bench-data/statue-20000000-bin.ply and, when present,
#       bench-data/statue-200000000-bin.ply (generate them with
#       `ivga generate --shape statue --points N --seed 1 --noise 0.0005
#       --float -o FILE`).
#   CELL           mesh cell size for (a) (default 0.005: ~390k triangles)
#   SWEEP_FILE     the scan for (b) (default: a 2M-point statue, generated)
#   SWEEP_CELL     mesh cell size for (b) (default 0.02)
#   MEASURE=1      also measure accuracy on the (a) files (one more pass)
#   SWEEP=0        skip (b)
#   IVGA_PYTHON    a Python with numpy for tools/dev/mesh_normals.py (default
#                  python3; tools/setup/python.sh prints one)
#   OUT=FILE       write the results there (default docs/bench/runs/DATE-HOST/bake.md,
#                  replaced)
#
# Every row gives the load average at its start: the machine may be shared.
set -euo pipefail
cd "$(dirname "$0")/../.."
cell=${CELL:-0.005}
sweep_cell=${SWEEP_CELL:-0.02}
files=("$@")
if [ ${#files[@]} -eq 0 ]; then
    files=(bench-data/statue-20000000-bin.ply)
    [ -f bench-data/statue-200000000-bin.ply ] && files+=(bench-data/statue-200000000-bin.ply)
fi
cargo build --release --quiet
ivga=target/release/ivga
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
host=$(hostname -s 2>/dev/null || echo host)
day=$(date -u +%Y-%m-%d)
run=docs/bench/runs/$day-$host
out=${OUT:-$run/bake.md}
mkdir -p "$run"
load() { cut -d' ' -f1-3 /proc/loadavg; }
rss_kb() { awk '/Maximum resident/ {print $6}' "$1"; }

{
echo "# Bake benchmark, $day"
echo
echo "Machine: $(nproc) cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)), $(($(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 1024)) GiB RAM; commit $(git rev-parse --short HEAD), release build."
echo
echo "## Pass 2: throughput and peak memory"
echo
echo "Mesh: \`ivga simplify FILE -o M.ivga --cell $cell\`. Bake: \`/usr/bin/time -v ivga --json bake M.ivga --scan FILE -o OUT --force\` (default texel size), warm page cache. Peak RSS is the whole bake process; the model is the tile memory (20 bytes per texel) + 256 MiB."
echo
echo "| file | points | triangles | texels | tile MiB | pass 2 s | Mpts/s | pass 2 CPU s | CPU ns/point | fill s | write s | peak RSS MiB | model MiB | load |"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
} >"$out"

for f in "${files[@]}"; do
    [ -f "$f" ] || { echo "missing $f" >&2; exit 1; }
    mesh=$tmp/$(basename "$f").ivga
    "$ivga" -q simplify "$f" -o "$mesh" --cell "$cell" --force
    cat "$f" >/dev/null
    l=$(load)
    extra=()
    [ "${MEASURE:-0}" = 1 ] && extra=(--measure)
    /usr/bin/time -v -o "$tmp/time" "$ivga" --json bake "$mesh" --scan "$f" -o "$tmp/b.ivga" --force "${extra[@]}" >"$tmp/r.json"
    rss=$(rss_kb "$tmp/time")
    python3 - "$tmp/r.json" "$f" "$rss" "$l" >>"$out" <<'EOF'
import json, sys
r = json.load(open(sys.argv[1])); b = r["bake"]; t = b["timings"]
rss = int(sys.argv[3]) / 1024
tile = b["tile_bytes"] / 2**20
print(f"| {sys.argv[2].split('/')[-1]} | {b['splat']['points']} | {b['tiles']} | {b['texels']} | {tile:.0f} | "
      f"{t['pass2_s']:.2f} | {t['pass2_mpoints_per_s']:.2f} | {t['pass2_cpu_s']:.2f} | "
      f"{t['pass2_cpu_s'] / b['splat']['points'] * 1e9:.0f} | {t['fill_s']:.2f} | {r['write_s']:.2f} | "
      f"{rss:.0f} | {tile + 256:.0f} | {sys.argv[4]} |")
if r.get("accuracy"):
    a = r["accuracy"]["baked"]
    print(f"|  accuracy: median {a['median_deg']:.2f} deg, p95 {a['p95_deg']:.2f} deg over {a['points']} points |||||||||||||")
EOF
done

if [ "${SWEEP:-1}" = 0 ]; then
    echo "wrote $out"
    exit 0
fi
sweep=${SWEEP_FILE:-}
if [ -z "$sweep" ]; then
    sweep=$tmp/statue-2m.ply
    "$ivga" -q generate --shape statue --points 2000000 --seed 1 --float -o "$sweep"
fi
mesh=$tmp/sweep.ivga
"$ivga" -q simplify "$sweep" -o "$mesh" --cell "$sweep_cell" --force
{
echo
echo "## Accuracy against texel size"
echo
echo "Scan: \`$(basename "$sweep")\` (default: \`ivga generate --shape statue --points 2000000 --seed 1 --float\`, exact normals). Mesh: \`ivga simplify --cell $sweep_cell\`. Each row: \`ivga --json bake M.ivga --scan SCAN -o OUT --measure --texel-size T\` (or \`--tile-res R\`). Angle between the baked normal at each point's projection and the point's normal, over every point. Spacing = sqrt(mesh area / points)."
echo
echo "| setting | R min..max | texels / point | median deg | p95 deg | p99 deg | seam mean deg (1-texel baseline) | asset MB | pass 2 s | fill s | load |"
echo "|---|---|---|---|---|---|---|---|---|---|---|"
} >>"$out"
base=$("$ivga" --json bake "$mesh" --scan "$sweep" -o "$tmp/s.ivga" --force | python3 -c "import json,sys; print(json.load(sys.stdin)['bake']['texel_size'] / 0.7)")
rows=()
for k in 0.35 0.5 0.7 1.0 1.4 2.0; do rows+=("--texel-size $(python3 -c "print($base * $k)") k=$k"); done
for r in 4 8 16 32; do rows+=("--tile-res $r R=$r"); done
: >"$tmp/curve.tsv"
for row in "${rows[@]}"; do
    set -- $row
    l=$(load)
    "$ivga" --json bake "$mesh" --scan "$sweep" -o "$tmp/s.ivga" --force --measure "$1" "$2" >"$tmp/r.json"
    python3 - "$tmp/r.json" "$3" "$l" "$tmp/curve.tsv" >>"$out" <<'EOF'
import json, sys
r = json.load(open(sys.argv[1])); b = r["bake"]; a = r["accuracy"]["baked"]; t = b["timings"]
name = sys.argv[2]
label = ("texel " + name[2:] + " spacings") if name.startswith("k=") else ("tile-res " + name[2:])
pts = b["splat"]["points"]
print(f"| {label} | {b['res_min']}..{b['res_max']} | {b['texels'] / pts:.2f} | {a['median_deg']:.2f} | {a['p95_deg']:.2f} | "
      f"{a['p99_deg']:.2f} | {b['seams']['mean_deg']:.2f} ({b['seams']['baseline_mean_deg']:.2f}) | {r['asset_bytes'] / 1e6:.1f} | "
      f"{t['pass2_s']:.2f} | {t['fill_s']:.2f} | {sys.argv[3]} |")
with open(sys.argv[4], "a") as f:
    f.write(f"{label}\t{b['texels'] / pts}\t{a['median_deg']}\t{a['p95_deg']}\t{r['asset_bytes'] / 1e6}\t{t['pass2_s'] + t['fill_s']}\n")
EOF
done
python3 tools/bench/plot_curve.py "$tmp/curve.tsv" "$run/bake-curve.svg"
echo >>"$out"
echo "Plot: [bake-curve.svg](bake-curve.svg) (error against texels per point; asset size beside)." >>"$out"

# (c) Real scans: the bunny range scans through bun.conf (normals estimated
# from the range grids) and Lucy's vertices with the normals of its own
# faces (tools/dev/mesh_normals.py: the mesh has none), default settings.
data=../shared/data/scans
"${IVGA_PYTHON:-python3}" tools/dev/mesh_normals.py "$data/meshes/lucy_vtk.ply" "$tmp/lucy-n.ply" >/dev/null
{
echo
echo "## Real scans (default texel size)"
echo
echo "\`ivga --json build INPUT -o OUT --cell C --measure\`. Angle between the baked normal at each point's projection and the point's own normal; beside it, the same for the interpolated vertex normals and the flat triangle normals of the same mesh."
echo
echo "| input | cell | triangles | R min..max | baked median / p95 deg | vertex normals median / p95 | flat median / p95 | points measured | asset MB | load |"
echo "|---|---|---|---|---|---|---|---|---|---|"
} >>"$out"
for row in "$data/bunny-range/bun.conf 0.002" "$data/bunny-range/bun.conf 0.004" "$tmp/lucy-n.ply 20" "$tmp/lucy-n.ply 40"; do
    set -- $row
    l=$(load)
    "$ivga" --json build "$1" -o "$tmp/real.ivga" --cell "$2" --measure --force >"$tmp/r.json"
    python3 - "$tmp/r.json" "$1" "$2" "$l" >>"$out" <<'EOF'
import json, sys
r = json.load(open(sys.argv[1])); b = r["bake"]; a = r["accuracy"]
name = sys.argv[2].split("/")[-1].replace("lucy-n.ply", "lucy_vtk.ply (face normals)")
f = lambda s: f"{s['median_deg']:.2f} / {s['p95_deg']:.2f}"
print(f"| {name} | {sys.argv[3]} | {b['tiles']} | {b['res_min']}..{b['res_max']} | {f(a['baked'])} | "
      f"{f(a['vertex_normals'])} | {f(a['flat'])} | {a['baked']['points']} | {r['asset_bytes'] / 1e6:.2f} | {sys.argv[4]} |")
EOF
done
echo "wrote $out"
