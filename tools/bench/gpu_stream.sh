#!/usr/bin/env bash
# Tile streaming measured (issue 27): a generated statue whose tiles exceed
# the GPU budget several times over, streamed by examples/gpu_stream.rs
# while the camera holds a close-up until full detail, then orbits.
# Writes the frames (JSON lines), the summary and a PNG plot of resident
# bytes over time to docs/bench/runs/DATE-gpu-stream/ (or $1).
#
#   tools/bench/gpu_stream.sh [OUT_DIR]
#
# Environment: BUDGET_MIB (default 12), PROFILE (release, or dev to reuse
# a debug build), IVGA_ADAPTER (default: the best adapter; lavapipe here),
# CODEC (a --tile-codec for the build, e.g. bc5 or local-oct8; default
# none: format 1.0 OCT16 pages), IVGA_TILE_UPLOAD=decoded (decode every
# page on the CPU instead of uploading it as stored).
# Needs: python3 with venv (matplotlib is installed in target/venv-plot).
# Disk: about 125 MB under target/gpu-stream.
set -euo pipefail
cd "$(dirname "$0")/../.."
out="${1:-docs/bench/runs/$(date -u +%F)-gpu-stream}"
budget="${BUDGET_MIB:-12}"
profile="${PROFILE:-release}"
work=target/gpu-stream
mkdir -p "$out" "$work"
if [ "$profile" = release ]; then
    cargo build --release --quiet --bin ivga --example gpu_stream
    bin=target/release
else
    cargo build --quiet --bin ivga --example gpu_stream
    bin=target/debug
fi
scan="$work/statue-2000000.ply"
codec="${CODEC:-}"
asset="$work/statue-r16${codec:+-$codec}.ivga"
[ -f "$scan" ] || "$bin/ivga" -q generate --shape statue --points 2000000 --seed 1 --normals -o "$scan"
[ -f "$asset" ] || "$bin/ivga" -q build "$scan" --triangles 50000 --tile-res 16 \
    ${codec:+--tile-codec "$codec"} -o "$asset"
"$bin/examples/gpu_stream" "$asset" --gpu-budget "$budget" >"$out/frames.jsonl"
venv=target/venv-plot
if ! "$venv/bin/python" -c 'import matplotlib' 2>/dev/null; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet matplotlib
fi
"$venv/bin/python" tools/bench/plot_stream.py "$out/frames.jsonl" "$out/resident.png"
tail -n 1 "$out/frames.jsonl" >"$out/summary.json"
{ uname -srm; nproc; uptime; } >"$out/machine.txt"
echo "results in $out"
