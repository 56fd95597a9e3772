#!/usr/bin/env bash
# The size/appearance curve of issue 24 and the presets' figures of issue 28.
#
# Input: the demo scan (tools/demo.sh's `ivga generate --shape statue --points 2000000
# --seed 1 --noise 0.0005 --float`, 48 MB, made here if missing) and the Stanford bunny's range scans
# (../shared/data/scans/bunny-range/bun.conf). Output, in RUN (default
# docs/bench/runs/2026-12-24-curve): curve.csv (one row per asset),
# presets.csv (`ivga build --preset` on both scans), curve.png, and
# machine.txt (CPU, load before and after). Scratch (scans, assets,
# reports, appearance images) goes to WORK (default target/curve) and is
# removed at the end unless KEEP=1; the largest file there is the 48 MB scan
# plus one asset at a time.
#
# The sweep: for every mesh resolution (STATUE_GRID, BUNNY_GRID), one `ivga simplify`,
# then one `ivga bake --measure` per tile setting (a fixed R or
# `auto`, texels at 0.7 of the point spacing) and tile codec (CODECS, when
# `ivga bake` has --tile-codec), each followed by `ivga appearance --views
# all`; the float mesh once per resolution at FLOAT_TILES for the mesh
# codec's share. Build time = simplify + bake, the --measure pass excluded.
#
#   tools/bench/asset_curve.sh              # the sweep and the presets
#   PHASE=presets tools/bench/asset_curve.sh
#   SCANS=bunny BUNNY_GRID="2800:4" PHASE=sweep tools/bench/asset_curve.sh
#
# Needs a release build (cargo build --release --bin ivga) and a python
# with matplotlib for the plot (tools/setup/python.sh --plot).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
IVGA="${IVGA:-$ROOT/target/release/ivga}"
RUN="${RUN:-$ROOT/docs/bench/runs/2026-12-24-curve}"
WORK="${WORK:-$ROOT/target/curve}"
PHASE="${PHASE:-all}"
# The sweep's table and plot: RUN/CURVE.csv, RUN/CURVE.png.
CURVE="${CURVE:-curve}"
PY="${IVGA_PYTHON:-$ROOT/target/py-venv/bin/python}"
HELPER="$ROOT/tools/bench/asset_curve.py"
BUNNY_CONF="${BUNNY_CONF:-$ROOT/../shared/data/scans/bunny-range/bun.conf}"

SCANS="${SCANS:-statue bunny}"
# TRIANGLES:TILES,... per mesh resolution: the full range of tiles where
# the default is expected, its ends elsewhere (the grid a loaded 2-core
# machine runs in about 40 minutes).
STATUE_GRID="${STATUE_GRID:-50000:2,3,4,5,6,8,auto 25000:2,4,8 100000:2,4,8}"
BUNNY_GRID="${BUNNY_GRID:-2800:2,4,8,auto 10000:2,4}"
FLOAT_TILES="${FLOAT_TILES-4}"
# (grep -q on a pipe would end `ivga bake --help` early: a failed pipeline
# under pipefail.)
if grep -q -- '--tile-codec' <<< "$("$IVGA" bake --help)"; then
    CODECS="${CODECS:-oct16 oct8 local-oct16 local-oct8 bc5}"
    CODEC_TILES="${CODEC_TILES:-3 4}"
else
    CODECS=oct16
    CODEC_TILES=""
fi

[ -x "$IVGA" ] || { echo "asset_curve: $IVGA missing: cargo build --release --bin ivga" >&2; exit 1; }
[ -f "$BUNNY_CONF" ] || { echo "asset_curve: $BUNNY_CONF missing (../shared/data)" >&2; exit 1; }
mkdir -p "$RUN" "$WORK"

# machine.txt: made afresh by the sweep, added to by a presets-only run.
[ "$PHASE" = presets ] || [ "$CURVE" != curve ] || : > "$RUN/machine.txt"
{
    echo "phase $PHASE, date: $(date -u +%FT%TZ)"
    echo "ivga: $("$IVGA" --version) ($(git -C "$ROOT" rev-parse --short HEAD))"
    echo "cpu: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $(nproc) cores"
    echo "load before: $(cut -d' ' -f1-3 /proc/loadavg)"
    echo "grid: statue $STATUE_GRID; bunny $BUNNY_GRID; codecs $CODECS at tiles $CODEC_TILES"
} >> "$RUN/machine.txt"

# The scans and the size of each as a binary PLY (the statue is one; the
# bunny's ASCII range scans are converted, float positions and normals).
statue="$WORK/statue-2000000.ply"
[ -f "$statue" ] || [ "$SCANS" = bunny ] ||
    "$IVGA" -q generate --shape statue --points 2000000 --seed 1 --noise 0.0005 --float \
        --format ply-binary-le -o "$statue"
bunny_bin="$WORK/bunny.ply"
[ -f "$bunny_bin" ] || "$IVGA" -q convert --f32 "$BUNNY_CONF" -o "$bunny_bin"
size() { stat -c %s "$1"; }
declare -A SCAN=([statue]="$statue" [bunny]="$BUNNY_CONF")
declare -A SCAN_BYTES=([bunny]="$(size "$bunny_bin")")
[ ! -f "$statue" ] || SCAN_BYTES[statue]="$(size "$statue")"

# One asset: bake ($1 simplified asset, $2 scan name, $3 tiles, $4 tile
# codec, $5 mesh codec, $6 label), appearance, one CSV row.
measure() {
    local simplified="$1" scan="$2" tiles="$3" codec="$4" mesh="$5" label="$6"
    local a="$WORK/a.ivga" tiles_arg=() codec_arg=()
    [ "$tiles" = auto ] || tiles_arg=(--tile-res "$tiles")
    [ "$CODECS" = oct16 ] || codec_arg=(--tile-codec "$codec")
    "$IVGA" --json bake "$simplified" --scan "${SCAN[$scan]}" -o "$a" --force --measure \
        "${tiles_arg[@]}" "${codec_arg[@]}" --mesh-codec "$mesh" > "$WORK/bake.json"
    "$IVGA" --json appearance "$a" --scan "${SCAN[$scan]}" --out "$WORK/app" --views all \
        --force > "$WORK/app.json"
    "$PY" "$HELPER" row scan="$scan" scan_bytes="${SCAN_BYTES[$scan]}" label="$label" \
        tiles="$tiles" tile_codec="$codec" mesh_codec="$mesh" \
        --simplify "$WORK/simplify.json" --build "$WORK/bake.json" \
        --appearance "$WORK/app.json" >> "$RUN/$CURVE.csv"
    tail -1 "$RUN/$CURVE.csv" >&2
}

if [ "$PHASE" = all ] || [ "$PHASE" = sweep ]; then
    "$PY" "$HELPER" header > "$RUN/$CURVE.csv"
    for scan in $SCANS; do
        if [ "$scan" = statue ]; then grid="$STATUE_GRID"; else grid="$BUNNY_GRID"; fi
        for entry in $grid; do
            t="${entry%%:*}"
            s="$WORK/s.ivga"
            "$IVGA" --json simplify "${SCAN[$scan]}" --triangles "$t" -o "$s" --force \
                > "$WORK/simplify.json"
            for r in $(tr , " " <<< "${entry#*:}"); do
                measure "$s" "$scan" "$r" oct16 compact sweep
            done
            # The tile codecs at the first (the default's) resolution only.
            codec_tiles=""
            [ "$entry" != "${grid%% *}" ] || codec_tiles="$CODEC_TILES"
            for r in $codec_tiles; do
                for c in $CODECS; do
                    [ "$c" = oct16 ] || measure "$s" "$scan" "$r" "$c" compact codec
                done
            done
            for r in $FLOAT_TILES; do
                measure "$s" "$scan" "$r" oct16 float mesh
            done
        done
    done
    "$PY" "$HELPER" plot "$RUN/$CURVE.csv" "$RUN/$CURVE.png"
fi

if [ "$PHASE" = all ] || [ "$PHASE" = presets ]; then
    # Each preset's build exactly as a user runs it, plus --measure (whose
    # pass the build time leaves out, as in the sweep).
    "$PY" "$HELPER" header > "$RUN/presets.csv"
    for scan in $SCANS; do
        for p in draft default high; do
            a="$WORK/p.ivga"
            "$IVGA" --json build "${SCAN[$scan]}" -o "$a" --force --preset "$p" --measure \
                > "$WORK/build.json"
            "$IVGA" --json appearance "$a" --scan "${SCAN[$scan]}" --out "$WORK/app" --views all \
                --force > "$WORK/app.json"
            "$PY" "$HELPER" row scan="$scan" scan_bytes="${SCAN_BYTES[$scan]}" label="$p" \
                tiles=preset tile_codec=preset mesh_codec=preset \
                --build "$WORK/build.json" --appearance "$WORK/app.json" >> "$RUN/presets.csv"
            tail -1 "$RUN/presets.csv" >&2
        done
    done
fi

echo "load after ($PHASE): $(cut -d' ' -f1-3 /proc/loadavg)" >> "$RUN/machine.txt"
[ "${KEEP:-0}" = 1 ] || rm -rf "$WORK"
