#!/usr/bin/env bash
# Frame time of the forward pass with and without the grids' indirect
# light at 1920x1080, as ratios in one run: examples/gpu_frame.rs
# alternates the two pipelines (with indirect.wgsl, with
# indirect_none.wgsl) over one uploaded scene, so that the machine's load
# falls on both alike, and times each frame drawn alone and drawn and read
# back (issue 27).
#
# Usage: tools/bench/gpu_frame.sh [LIT_DIR] [PAIRS]
#   LIT_DIR: a lit folder (`ivga light`'s output); default: the room
#   fixture lit at 16 paths a vertex into a temporary folder.
#   PAIRS: alternations (default 10).
# Env: PROFILE (cargo profile of the example, default dev), WIDTH/HEIGHT
#   (default 1920x1080), AREA (sub-patches of each area light's shadow,
#   default ivga render's), RECONSTRUCTION (harmonics, 7 fetches a
#   fragment, or paper, 12), IVGA_ADAPTER (the adapter).
set -euo pipefail
cd "$(dirname "$0")/../.."
PROFILE=${PROFILE:-dev}
W=${WIDTH:-1920}
H=${HEIGHT:-1080}
PAIRS=${2:-10}
cargo build --quiet --profile "$PROFILE" --bin ivga --example gpu_frame
dir=$( [ "$PROFILE" = dev ] && echo debug || echo "$PROFILE" )
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
if [ -n "${1:-}" ]; then
  lit=$1
else
  lit=$tmp/lit
  "target/$dir/ivga" --quiet light fixtures/scenes/room.toml -o "$lit" --samples 16
fi
"target/$dir/examples/gpu_frame" "$lit/scene.toml" "$W" "$H" "$PAIRS" "${AREA:-9}" "${RECONSTRUCTION:-harmonics}"
