#!/usr/bin/env bash
# Tile pages per codec (issue 27): the generated statue of gpu_stream.sh
# built three times, its tiles stored as oct16, local-oct8 and bc5, each
# read and uploaded as stored (and bc5 also decoded on the CPU) by
# examples/gpu_tile_upload.rs, the variants alternating round by round.
# Writes runs.jsonl (one line a run, then one summary a variant) and the
# machine to docs/bench/runs/DATE-gpu-tile-upload/ (or $1).
#
#   tools/bench/gpu_tile_upload.sh [OUT_DIR]
#
# Environment: ROUNDS (default 7), PROFILE (release, or dev to reuse a
# debug build), IVGA_ADAPTER (default: the best adapter).
# Disk: about 125 MB under target/gpu-stream (shared with gpu_stream.sh).
set -euo pipefail
cd "$(dirname "$0")/../.."
out="${1:-docs/bench/runs/$(date -u +%F)-gpu-tile-upload}"
rounds="${ROUNDS:-7}"
profile="${PROFILE:-release}"
work=target/gpu-stream
mkdir -p "$out" "$work"
if [ "$profile" = release ]; then
    cargo build --release --quiet --bin ivga --example gpu_tile_upload
    bin=target/release
else
    cargo build --quiet --bin ivga --example gpu_tile_upload
    bin=target/debug
fi
scan="$work/statue-2000000.ply"
[ -f "$scan" ] || "$bin/ivga" -q generate --shape statue --points 2000000 --seed 1 --normals -o "$scan"
for c in oct16 local-oct8 bc5; do
    a="$work/statue-r16-$c.ivga"
    [ -f "$a" ] || "$bin/ivga" -q build "$scan" --triangles 50000 --tile-res 16 --tile-codec "$c" -o "$a"
done
"$bin/examples/gpu_tile_upload" --rounds "$rounds" \
    "$work/statue-r16-oct16.ivga" "$work/statue-r16-local-oct8.ivga" \
    "$work/statue-r16-bc5.ivga" "$work/statue-r16-bc5.ivga@decoded" >"$out/runs.jsonl"
{ uname -srm; nproc; uptime; } >"$out/machine.txt"
grep summary "$out/runs.jsonl"
echo "results in $out"
