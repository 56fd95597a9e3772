#!/usr/bin/env bash
# Proof at scale (issue 28): for each size, generate the statue (streaming,
# binary PLY with float positions and normals, 24 bytes a point), build it
# at the given settings, light it in a room, then the same file through
# Open3D (read + voxel down-sample) under a memory and a time limit; the
# scan is deleted after its run.
#
#   tools/bench/scale.sh [POINTS...]      (default: 2M 20M 200M 1000M)
#
#   SCALE_DATA   where the scans go (default bench-data/scale, git-ignored);
#                a scan already there is reused (its generation not timed)
#   KEEP=1       keep the scans
#   IVGA         the binary to run (default: target/release/ivga, built first)
#   BUILD_ARGS   `ivga build` settings (default: --cell 0.005, the cell size
#                of the other benchmarks: ~1.8e5 cells on the 2 m statue)
#   LIGHT=0      skip the lighting run; LIGHT_ARGS its options (default none)
#   OPEN3D=0     skip Open3D; OPEN3D_PY its Python (tools/setup/open3d.sh)
#   O3D_VMEM_GIB, O3D_TIMEOUT_S   Open3D's `ulimit -v` and `timeout`
#                (default 12 GiB, half this machine's memory, and 1200 s)
#
# Results (SCALE_RUN, default docs/bench/runs/DATE-scale/): sizes.csv and
# stages.csv (a size's rows are replaced when it is run again) and
# table.md made from them. Per pass,
# the stage lines `ivga build` prints on a non-terminal stderr (see
# src/cli/progress.rs) give wall time, throughput, peak resident so far
# and bytes read from storage (/proc/self/io read_bytes: 0 when the scan
# is in the page cache); the in-memory phases come from `--json`.
set -euo pipefail
cd "$(dirname "$0")/../.."
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(2000000 20000000 200000000 1000000000)
data=${SCALE_DATA:-bench-data/scale}
build_args=${BUILD_ARGS:---cell 0.005}
py=${OPEN3D_PY:-.venv-open3d/bin/python}
o3d_vmem_gib=${O3D_VMEM_GIB:-12}
o3d_timeout=${O3D_TIMEOUT_S:-1200}
cell=$(sed -n 's/.*--cell \([0-9.e-]*\).*/\1/p' <<<"$build_args")
cell=${cell:-0.005}
run=${SCALE_RUN:-docs/bench/runs/$(date -u +%Y-%m-%d)-scale}
mkdir -p "$data" "$run"
if [ -n "${IVGA:-}" ]; then
    ivga=$(realpath "$IVGA")
else
    cargo build --release --quiet --bin ivga
    ivga=$PWD/target/release/ivga
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
load() { cut -d' ' -f1-3 /proc/loadavg | tr ' ' '/'; }
# `/usr/bin/time -v` field: time_field FILE "Maximum resident set size (kbytes)"
time_field() { awk -F': ' -v k="$2" '$1 ~ k {print $2}' "$1" | tail -1; }
secs() { python3 -c "import sys; h=sys.argv[1].split(':'); print(sum(float(x)*60**i for i,x in enumerate(reversed(h))))" "$1"; }

[ -f "$run/sizes.csv" ] || echo "points,file_bytes,generate_s,generate_rss_mib,build_s,build_cpu_s,s_per_mpoint,peak_rss_mib,tile_budget_mib,asset_bytes,triangles,light_s,light_rss_mib,open3d,open3d_s,open3d_rss_mib,load_before,load_after,commit" >"$run/sizes.csv"
[ -f "$run/stages.csv" ] || echo "points,stage,wall_s,mpoints_per_s,mb_per_s,peak_rss_so_far_mib,storage_read_mb" >"$run/stages.csv"

# The room of fixtures/scenes/room.toml without its box, and the statue
# (2 m tall, centred on the origin, bounds about +-0.35 x +-0.32 x +-0.97)
# scaled to 0.8 m standing on the floor (docs/scene.md).
scene() {
    local s=$PWD/fixtures/scenes
    cat <<TOML
units = "m"
[[object]]
name = "floor"
mesh = "$s/floor.ply"
albedo = [0.75, 0.75, 0.75]
[[object]]
name = "ceiling"
mesh = "$s/ceiling.ply"
albedo = [0.75, 0.75, 0.75]
[[object]]
name = "back"
mesh = "$s/back.ply"
albedo = [0.75, 0.75, 0.75]
[[object]]
name = "front"
mesh = "$s/front.ply"
albedo = [0.75, 0.75, 0.75]
[[object]]
name = "left"
mesh = "$s/left.ply"
albedo = [0.63, 0.065, 0.05]
[[object]]
name = "right"
mesh = "$s/right.ply"
albedo = [0.14, 0.45, 0.091]
[[object]]
name = "statue"
asset = "$1"
scale = 0.4
translate = [0.5, 0.55, 0.4]
albedo = [0.8, 0.75, 0.7]
[[light]]
type = "rect"
centre = [0.5, 0.5, 0.99]
edge1 = [0.25, 0, 0]
edge2 = [0, -0.25, 0]
radiance = [20, 20, 20]
TOML
}

for n in "${sizes[@]}"; do
    scan=$data/statue-$n-float.ply
    need=$((n * 24 * 13 / 10))
    free=$(df --output=avail -B1 "$data" | tail -1)
    if [ ! -f "$scan" ] && [ "$free" -lt "$need" ]; then
        echo "scale.sh: $n points need $((need >> 30)) GiB free in $data (24 bytes a point + 30%), only $((free >> 30)) GiB: skipped" >&2
        continue
    fi
    before=$(load)
    gen_s=reused gen_rss=-
    if [ ! -f "$scan" ]; then
        echo "scale.sh: generating $n points ($(load))" >&2
        /usr/bin/time -v -o "$tmp/gen.time" "$ivga" --quiet generate --shape statue --points "$n" \
            --seed 1 --noise 0.0005 --float -o "$scan"
        gen_s=$(secs "$(time_field "$tmp/gen.time" "Elapsed")")
        gen_rss=$(( $(time_field "$tmp/gen.time" "Maximum resident") / 1024 ))
    fi
    echo "scale.sh: building $n points ($(load))" >&2
    # shellcheck disable=SC2086
    /usr/bin/time -v -o "$tmp/build.time" "$ivga" --json build "$scan" -o "$tmp/statue.ivga" \
        $build_args --force >"$tmp/build.json" 2>"$tmp/build.err"
    build_cpu=$(python3 -c "print('%.2f' % ($(time_field "$tmp/build.time" "User time") + $(time_field "$tmp/build.time" "System time")))")
    light_s=- light_rss=-
    if [ "${LIGHT:-1}" != 0 ]; then
        echo "scale.sh: lighting ($(load))" >&2
        scene "$tmp/statue.ivga" >"$tmp/scene.toml"
        # shellcheck disable=SC2086
        /usr/bin/time -v -o "$tmp/light.time" "$ivga" --json light "$tmp/scene.toml" -o "$tmp/lit" \
            ${LIGHT_ARGS:-} --force >"$tmp/light.json" 2>"$tmp/light.err"
        light_s=$(secs "$(time_field "$tmp/light.time" "Elapsed")")
        light_rss=$(( $(time_field "$tmp/light.time" "Maximum resident") / 1024 ))
        rm -rf "$tmp/lit"
    fi
    o3d=- o3d_s=- o3d_rss=-
    if [ "${OPEN3D:-1}" != 0 ] && [ -x "$py" ]; then
        echo "scale.sh: Open3D ($(load))" >&2
        set +e
        (ulimit -v $((o3d_vmem_gib << 20)); exec /usr/bin/time -v -o "$tmp/o3d.time" \
            timeout "$o3d_timeout" "$py" tools/bench/open3d_read.py "$scan" "$cell") \
            >"$tmp/o3d.json" 2>"$tmp/o3d.err"
        rc=$?
        set -e
        o3d_s=$(secs "$(time_field "$tmp/o3d.time" "Elapsed")")
        o3d_rss=$(( $(time_field "$tmp/o3d.time" "Maximum resident") / 1024 ))
        if [ $rc = 0 ]; then
            o3d=ok
        elif [ $rc = 124 ]; then
            o3d="timeout after ${o3d_timeout} s"
        elif grep -qiE "bad_alloc|MemoryError|memory" "$tmp/o3d.err"; then
            o3d="out of memory at ${o3d_vmem_gib} GiB (exit $rc)"
        else
            o3d="failed (exit $rc: $(tail -1 "$tmp/o3d.err" | tr ',' ';' | cut -c1-80))"
        fi
    elif [ "${OPEN3D:-1}" != 0 ]; then
        o3d="not run: no Open3D at $py"
    fi
    after=$(load)
    python3 - "$run" "$n" "$scan" "$tmp" "$gen_s" "$gen_rss" "$build_cpu" "$light_s" "$light_rss" \
        "$o3d" "$o3d_s" "$o3d_rss" "$before" "$after" "$(git rev-parse --short HEAD)" <<'EOF'
import csv, json, os, re, sys
run, n, scan, tmp, gen_s, gen_rss, cpu, light_s, light_rss, o3d, o3d_s, o3d_rss, before, after, commit = sys.argv[1:]
r = json.load(open(os.path.join(tmp, "build.json")))
s, b = r["simplify"], r["bake"]
rss = r["peak_rss_bytes"] / 2**20
# The tile budget: the build's --memory-budget (default 2G: BakeArgs in
# src/cli/build.rs, and bake::Params::new), in MiB.
m = re.search(r"--memory-budget[ =](\d+(?:\.\d+)?)([KMG]?)", os.environ.get("BUILD_ARGS", ""))
budget = 2048 if m is None else float(m.group(1)) * {"": 2**-20, "K": 2**-10, "M": 1, "G": 1024}[m.group(2)]
with open(os.path.join(tmp, "build.err")) as f:
    err = f.read()
if o3d_s != "-" and o3d == "ok":
    o = json.load(open(os.path.join(tmp, "o3d.json")))
    o3d = "ok: %d voxels" % o["voxel_points"]
row = [n, os.path.getsize(scan), gen_s, gen_rss, "%.2f" % r["total_s"], cpu,
       "%.3f" % (r["total_s"] / (int(n) / 1e6)), "%.0f" % rss, "%.0f" % budget, r["asset_bytes"],
       s["quality"]["triangles"], light_s, light_rss, o3d, o3d_s, o3d_rss, before, after, commit]
# Stage lines of src/cli/progress.rs on a non-terminal stderr.
line = re.compile(r"\[(\d+)/(\d+)\] (.+?): ([\d.]+) MB, ([\d.]+) Mpoints in ([\d.]+) s \(([\d.]+) MB/s, "
                  r"([\d.]+) Mpoints/s\); peak resident ([\d.]+) MiB; ([\d.]+) MB read from storage")
stages = []
for m in line.finditer(err):
    stages.append([n, m.group(3), m.group(6), m.group(8), m.group(7), m.group(9), m.group(10)])
t, bt = s["timings"], b["timings"]
for name, v in [("triangulation", t["triangulation_s"]), ("tree", t["tree_s"]), ("hash", t["hash_s"]),
                ("bake layout", bt["layout_s"]), ("bake locator and tiles", bt["locator_s"]),
                ("bake fill", bt["fill_s"]), ("write", r["write_s"])]:
    stages.append([n, name, "%.3f" % v, "-", "-", "-", "-"])
def replace(path, rows):
    with open(path) as f:
        old = list(csv.reader(f))
    keep = [old[0]] + [x for x in old[1:] if x[0] != n]
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows(keep + rows)
replace(os.path.join(run, "sizes.csv"), [row])
replace(os.path.join(run, "stages.csv"), stages)
EOF
    [ "${KEEP:-0}" = 1 ] || rm -f "$scan"
    rm -f "$tmp/statue.ivga"
    echo "scale.sh: $n done ($(load))" >&2
done

python3 - "$run" <<'EOF'
import csv, os, sys
run = sys.argv[1]
sizes = list(csv.DictReader(open(os.path.join(run, "sizes.csv"))))
stages = list(csv.DictReader(open(os.path.join(run, "stages.csv"))))
out = ["# Scale runs (tools/bench/scale.sh)", "",
       "Machine: %d cores (%s), %d GiB RAM, shared with other jobs: load averages (1/5/15 min) before and after each size." % (
           os.cpu_count(), next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "?"),
           int(next(l.split()[1] for l in open("/proc/meminfo") if l.startswith("MemTotal"))) >> 20), "",
       "| points | file GB | generate s | build s | s per Mpoint | CPU s per Mpoint | peak RSS MiB | tile budget + 256 MiB | triangles | light s | Open3D read + voxel | Open3D s | Open3D RSS MiB | load before | load after |",
       "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|---|---|"]
for r in sorted(sizes, key=lambda r: int(r["points"])):
    out.append("| %s | %.2f | %s | %s | %s | %.3f | %s | %d | %s | %s | %s | %s | %s | %s | %s |" % (
        r["points"], int(r["file_bytes"]) / 1e9, r["generate_s"], r["build_s"], r["s_per_mpoint"],
        float(r["build_cpu_s"]) / (int(r["points"]) / 1e6),
        r["peak_rss_mib"], float(r["tile_budget_mib"]) + 256, r["triangles"], r["light_s"], r["open3d"],
        r["open3d_s"], r["open3d_rss_mib"], r["load_before"], r["load_after"]))
out += ["", "Per stage (passes: peak resident so far at the pass's end, bytes read from storage during it):", "",
        "| points | stage | wall s | Mpoints/s | MB/s | peak RSS so far MiB | read from storage MB |",
        "|---:|---|---:|---:|---:|---:|---:|"]
for r in sorted(stages, key=lambda r: int(r["points"])):
    out.append("| %s | %s | %s | %s | %s | %s | %s |" % tuple(r[k] for k in (
        "points", "stage", "wall_s", "mpoints_per_s", "mb_per_s", "peak_rss_so_far_mib", "storage_read_mb")))
open(os.path.join(run, "table.md"), "w").write("\n".join(out) + "\n")
print("wrote " + os.path.join(run, "table.md"))
EOF
