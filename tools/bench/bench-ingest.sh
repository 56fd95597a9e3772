#!/usr/bin/env bash
# Whole-program ingestion benchmark (issue 2): `ivga inspect` beside
# `cat FILE > /dev/null` (the physical limit) and Open3D's read_point_cloud,
# on generated statues, warm page cache. Results go to
# docs/bench/runs/DATE-HOST/ingest.md.
#
#   tools/bench/bench-ingest.sh [SIZES...]     default: 20000000 200000000
#
# Needs: a release build (built here), tools/setup/open3d.sh for Open3D
# (skipped with a note if .venv-open3d is missing), and disk space in
# bench-data/ (about 30 bytes per point per binary file, 60 per text file).
# Open3D is only run where its resident memory (about 105 bytes per point,
# measured) fits in 60% of RAM. IVGA_BENCH_NO_GENERATE=1 skips the files
# that are missing instead of generating them.
set -euo pipefail
cd "$(dirname "$0")/../.."
sizes=("${@:-20000000 200000000}")
read -r -a sizes <<<"${sizes[*]}"
cargo build --release --quiet
ivga=target/release/ivga
data=bench-data
mkdir -p "$data"
host=$(hostname -s 2>/dev/null || echo host)
day=$(date -u +%Y-%m-%d)
run=docs/bench/runs/$day-$host
mkdir -p "$run"
out=$run/ingest.md
mem_kb=$(awk '/MemTotal/ {print $2}' /proc/meminfo)

secs() { # runs a command, prints its wall seconds
    local t0 t1
    t0=$(date +%s.%N); "$@" >/dev/null; t1=$(date +%s.%N)
    echo "$t1 - $t0" | bc -l
}

{
echo "# Ingestion benchmark, $day"
echo
echo "Machine: $(nproc) cores ($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)), $((mem_kb / 1024 / 1024)) GiB RAM, $(uname -sr)."
echo "Command: \`tools/bench/bench-ingest.sh ${sizes[*]}\`. Warm page cache (each file is read by \`cat\` first)."
echo "Load average at start: $(cut -d' ' -f1-3 /proc/loadavg) (other jobs on the machine lower every figure below)."
echo "\`ivga\` figures are from \`ivga inspect --json\`; peak memory is the process's VmHWM."
echo
echo "| file | points | bytes | cat GB/s | ivga s | ivga MB/s | ivga Mpts/s | ivga / cat | peak RSS MiB | Open3D Mpts/s | Open3D MB/s | Open3D RSS MiB | ivga / Open3D |"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|"
} >"$out"

for n in "${sizes[@]}"; do
    for fmt in ply-binary-le ply-ascii xyz; do
        case $fmt in
            ply-binary-le) f=$data/statue-$n-bin.ply ;;
            ply-ascii) f=$data/statue-$n-ascii.ply ;;
            xyz) f=$data/statue-$n.xyz ;;
        esac
        if [ ! -f "$f" ] && [ -n "${IVGA_BENCH_NO_GENERATE:-}" ]; then
            echo "| $(basename "$f") | not generated (IVGA_BENCH_NO_GENERATE) |" >>"$out"
            continue
        fi
        if [ ! -f "$f" ]; then
            $ivga --quiet generate --shape statue --points "$n" --seed 1 --noise 0.0005 --float --format "$fmt" -o "$f"
        fi
        bytes=$(stat -c %s "$f")
        cat "$f" >/dev/null
        tcat=$(secs cat "$f")
        json=$($ivga --json inspect "$f")
        read -r secs_ivga pts rss < <(python3 -c 'import json,sys; r=json.load(sys.stdin); print(r["seconds"], r["total"]["points"], r["peak_rss_bytes"])' <<<"$json")
        o3d_mpts="-"; o3d_mbs="-"; o3d_rss="-"; ratio="-"
        if [ -x .venv-open3d/bin/python ] && [ $((n * 105 / 1024)) -lt $((mem_kb * 6 / 10)) ]; then
            oj=$(.venv-open3d/bin/python tools/bench/open3d_read.py "$f")
            read -r o3d_s o3d_rss_b < <(python3 -c 'import json,sys; r=json.loads(sys.stdin.read()); print(r["read_seconds"], r["peak_rss_bytes"])' <<<"$oj")
            o3d_mpts=$(echo "$n / 1000000 / $o3d_s" | bc -l | xargs printf %.2f)
            o3d_mbs=$(echo "$bytes / 1000000 / $o3d_s" | bc -l | xargs printf %.0f)
            o3d_rss=$((o3d_rss_b / 1048576))
            ratio=$(echo "$o3d_s / $secs_ivga" | bc -l | xargs printf %.1fx)
        elif [ -x .venv-open3d/bin/python ]; then
            o3d_mpts="not run: needs ~$((n * 105 / 1024 / 1024 / 1024)) GiB"
        fi
        printf '| %s | %s | %s | %.2f | %.3f | %.0f | %.1f | %.2f | %.0f | %s | %s | %s | %s |\n' \
            "$(basename "$f")" "$pts" "$bytes" \
            "$(echo "$bytes / 1000000000 / $tcat" | bc -l)" "$secs_ivga" \
            "$(echo "$bytes / 1000000 / $secs_ivga" | bc -l)" \
            "$(echo "$pts / 1000000 / $secs_ivga" | bc -l)" \
            "$(echo "$tcat / $secs_ivga" | bc -l)" \
            "$(echo "$rss / 1048576" | bc -l)" \
            "$o3d_mpts" "$o3d_mbs" "$o3d_rss" "$ratio" >>"$out"
    done
done
echo >>"$out"
echo "ivga / cat is the ratio of throughputs (1.0 = reading at the speed of cat)." >>"$out"
cat "$out"
