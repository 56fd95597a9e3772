#!/usr/bin/env bash
# Simplification benchmark (issue 4), one run, results to
# docs/bench/runs/DATE-HOST/simplify.md:
#
#  (a) mesh inputs (bun_zipper.ply, lucy_vtk.ply from ../shared/data):
#      `ivga simplify --cell` beside Open3D's simplify_vertex_clustering at
#      the voxel size that gives the same triangle count (bisected), both
#      measured by ONE measurer (tools/bench/open3d_simplify.py: Open3D's
#      RaycastingScene distance from every vertex of the ORIGINAL mesh);
#  (b) pass 1 throughput and peak memory on a large point file, beside
#      Open3D's read_point_cloud + voxel_down_sample at the same cell size
#      (tools/bench/open3d_read.py); the 200M-point statue too when it exists and
#      the machine is quiet (1-minute load < 1.5).
#
#   tools/bench/bench-simplify.sh [POINTS_FILE [POINTS]]
#       default: bench-data/statue-20000000-bin.ply 20000000; the file is
#       read in place and generated (binary PLY, float xyz + normals) when
#       missing.
#   OPEN3D_PY   the Python with open3d 0.20 (default .venv-open3d/bin/python,
#               installed by tools/setup/open3d.sh)
#   CELL        cell size for the point files (default 0.005: the 2 m statue
#               gives ~1.8e5 cells)
#
# Every timing is printed beside the load average at its start: the
# machine may be shared.
set -euo pipefail
cd "$(dirname "$0")/../.."
big=${1:-bench-data/statue-20000000-bin.ply}
big_n=${2:-20000000}
big200=$(dirname "$big")/statue-200000000-bin.ply
py=${OPEN3D_PY:-.venv-open3d/bin/python}
cell=${CELL:-0.005}
[ -x "$py" ] || { echo "no Open3D python at $py (run tools/setup/open3d.sh or set OPEN3D_PY)" >&2; exit 1; }
cargo build --release --quiet
ivga=target/release/ivga
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
host=$(hostname -s 2>/dev/null || echo host)
day=$(date -u +%Y-%m-%d)
run=docs/bench/runs/$day-$host
out=$run/simplify.md
mkdir -p "$run"
mem_kb=$(awk '/MemTotal/ {print $2}' /proc/meminfo)
load() { cut -d' ' -f1-3 /proc/loadavg; }
field() { python3 -c "import json,sys; r=json.load(sys.stdin); print($1)"; }

{
echo "# Simplification benchmark, $day"
echo
echo "Machine: $(nproc) cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)), $((mem_kb / 1024 / 1024)) GiB RAM, $(uname -sr); shared with other jobs, so each row gives the load average (1, 5, 15 min) at its start."
echo "Command: \`tools/bench/bench-simplify.sh $*\` ($(git rev-parse --short HEAD), release build). Open3D: $("$py" -c 'import open3d; print(open3d.__version__)')."
echo
echo "## Mesh inputs: ivga vs Open3D vertex clustering at the same triangle count"
echo
echo "ivga: \`ivga --json simplify MESH -o OUT --cell C\`, mesh exported with \`ivga extract OUT --mesh\`."
echo "Open3D: \`simplify_vertex_clustering(voxel, contraction)\` with the voxel bisected to ivga's triangle count."
echo "Error: mean (max) distance from every vertex of the original mesh to the simplified mesh, by Open3D's RaycastingScene for both (tools/bench/open3d_simplify.py); ivga's own pass-2 figure beside it as a check of the measurer."
echo
echo "| mesh | ivga cell | ivga triangles | ivga mean (max) | ivga own mean | Open3D voxel | Open3D triangles | Open3D Average mean (max) | Open3D Quadric mean (max) | ivga / best Open3D | load |"
echo "|---|---|---|---|---|---|---|---|---|---|---|"
} >"$out"

for spec in "bun_zipper.ply 0.002" "bun_zipper.ply 0.005" "lucy_vtk.ply 8" "lucy_vtk.ply 20"; do
    read -r name c <<<"$spec"
    m=../shared/data/scans/meshes/$name
    l=$(load)
    $ivga --json simplify "$m" -o "$tmp/m.ivga" --cell "$c" --force >"$tmp/m.json"
    $ivga --quiet extract "$tmp/m.ivga" --mesh "$tmp/m.ply" --force
    "$py" tools/bench/open3d_simplify.py "$m" "$tmp/m.ply" >"$tmp/o.json"
    python3 - "$tmp/m.json" "$tmp/o.json" "$name" "$c" "$l" >>"$out" <<'EOF'
import json, sys
iv = json.load(open(sys.argv[1])); o = json.load(open(sys.argv[2]))
name, c, l = sys.argv[3:6]
a, q, i = o["open3d_average"], o["open3d_quadric"], o["ivga"]
best = min(a["distance"]["mean"], q["distance"]["mean"])
g = lambda d: "%.3g (%.3g)" % (d["distance"]["mean"], d["distance"]["max"])
print("| %s | %s | %d | %s | %.3g | %.4g | %d | %s | %s | %.2f | %s |" % (
    name, c, i["triangles"], g(i), iv["quality"]["mean_distance_world"], a["voxel"],
    a["triangles"], g(a), g(q), i["distance"]["mean"] / best, l))
EOF
done

{
echo
echo "## Point files: pass 1 throughput and peak memory"
echo
echo "ivga: \`/usr/bin/time -v ivga --json simplify FILE -o OUT --cell $cell --force\`; pass 1 = read + parse + quadric clustering (ParallelClusterer, $(nproc) shards); peak RSS is the whole process (all phases), from \`time -v\`."
echo "Open3D: \`/usr/bin/time -v python tools/bench/open3d_read.py FILE $cell\` = \`read_point_cloud\` + \`voxel_down_sample($cell)\`."
echo "Memory model (issue 4): 256 MiB + cells x bytes_per_cell (cluster::BYTES_PER_CELL, from the report)."
echo "Warm page cache (\`cat FILE > /dev/null\` first)."
echo
echo "| file | points | cells | triangles | ivga pass 1 s | ivga Mpts/s | sample/surface/tree/pass 2/hash s | ivga peak RSS MiB | model MiB | Open3D read+voxel s | Open3D Mpts/s | Open3D RSS MiB | ivga pass 1 / Open3D | load |"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
} >>"$out"

bench_points() {
    local f=$1
    cat "$f" >/dev/null
    local l; l=$(load)
    /usr/bin/time -v -o "$tmp/ivga.time" $ivga --json simplify "$f" -o "$tmp/p.ivga" --cell "$cell" --force >"$tmp/p.json"
    local ivga_rss_kb; ivga_rss_kb=$(awk -F: '/Maximum resident/ {print $2}' "$tmp/ivga.time" | xargs)
    local pts; pts=$(field 'r["clustering"]["points"]' <"$tmp/p.json")
    local o3d="-" o3d_mpts="-" o3d_rss="-" ratio="-"
    if [ $((pts * 105 / 1024)) -lt $((mem_kb * 6 / 10)) ]; then
        /usr/bin/time -v -o "$tmp/o3d.time" "$py" tools/bench/open3d_read.py "$f" "$cell" >"$tmp/o3d.json"
        o3d=$(field '"%.2f" % r["total_seconds"]' <"$tmp/o3d.json")
        o3d_mpts=$(field '"%.2f" % r["total_mpoints_per_s"]' <"$tmp/o3d.json")
        o3d_rss=$(( $(awk -F: '/Maximum resident/ {print $2}' "$tmp/o3d.time" | xargs) / 1024 ))
        ratio=$(python3 -c "import json; r=json.load(open('$tmp/p.json')); print('%.1fx' % ($o3d / r['timings']['pass1_s']))")
    else
        o3d="not run: needs ~$((pts * 105 / 1024 / 1024 / 1024)) GiB"
    fi
    python3 - "$tmp/p.json" "$f" "$ivga_rss_kb" "$o3d" "$o3d_mpts" "$o3d_rss" "$ratio" "$l" >>"$out" <<'EOF'
import json, os, sys
r = json.load(open(sys.argv[1])); t = r["timings"]
f, rss_kb, o3d, o3d_mpts, o3d_rss, ratio, l = sys.argv[2:9]
model = 256 + r["cells"] * r["bytes_per_cell"] / 2**20
print("| %s | %d | %d | %d | %.2f | %.1f | %s/%.2f/%.2f/%.2f/%.2f | %.0f | %.0f | %s | %s | %s | %s | %s |" % (
    os.path.basename(f), r["clustering"]["points"], r["cells"], r["quality"]["triangles"],
    t["pass1_s"], t["pass1_mpoints_per_s"],
    "%.2f" % t["sample_s"] if t["sample_s"] is not None else "-",
    t["triangulation_s"], t["tree_s"], t["pass2_s"], t["hash_s"],
    int(rss_kb) / 1024, model, o3d, o3d_mpts, o3d_rss, ratio, l))
EOF
    python3 - "$tmp/p.json" "$f" >>"$tmp/quality.md" <<'EOF'
import json, os, sys
r = json.load(open(sys.argv[1])); q = r["quality"]
print("| %s | %.4f | %.3f | %.5f%% | %.4f%% | %.5f%% | %d | %d |" % (
    os.path.basename(sys.argv[2]), q["mean_distance_cells"], q["max_distance_cells"],
    100 * q["beyond_one_cell"], 100 * q["normal_disagreement"], 100 * q["overlap_fraction"],
    q["topology"]["boundary_loops"], q["topology"]["non_manifold_edges"]))
EOF
}

if [ ! -f "$big" ]; then
    $ivga --quiet generate --shape statue --points "$big_n" --seed 1 --noise 0.0005 --float -o "$big"
fi
bench_points "$big"
skipped=""
if [ -f "$big200" ]; then
    if python3 -c "import sys; sys.exit(0 if float(open('/proc/loadavg').read().split()[0]) < 1.5 else 1)"; then
        bench_points "$big200"
    else
        skipped="$(basename "$big200") exists but was not run: load $(load) >= 1.5."
    fi
else
    skipped="$(basename "$big200") absent: not run."
fi
{
echo
[ -n "$skipped" ] && echo "$skipped" && echo
echo "Quality of those point builds (ivga pass 2, cells of $cell):"
echo
echo "| file | mean dist (cells) | max dist (cells) | beyond 1 cell | normal disagreement | overlap | boundary loops | non-manifold edges |"
echo "|---|---|---|---|---|---|---|---|"
cat "$tmp/quality.md"
} >>"$out"
echo "wrote $out"
