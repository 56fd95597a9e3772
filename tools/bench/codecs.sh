#!/usr/bin/env bash
# Candidate tile texel codecs and mesh codecs (issue 24) measured on two
# assets: the demo statue (tools/demo.sh's build: 2M generated points,
# --triangles 50000) and the Stanford bunny range scans from ../shared/data
# (--cell 0.002). Runs examples/tile_codecs.rs and examples/mesh_codecs.rs
# and writes their JSON lines to docs/bench/runs/DATE-codecs/ (or $1).
#
#   tools/bench/codecs.sh [OUT_DIR]
#
# Needs: a release build (done here), ../shared/data. Takes about 3 minutes.
set -euo pipefail
cd "$(dirname "$0")/../.."
out="${1:-docs/bench/runs/$(date -u +%F)-codecs}"
work=target/codecs
mkdir -p "$out" "$work"
cargo build --release --quiet --bin ivga --example tile_codecs --example mesh_codecs
ivga=target/release/ivga
scan="$work/statue-2000000.ply"
[ -f "$scan" ] || "$ivga" -q generate --shape statue --points 2000000 --seed 1 --noise 0.0005 --float --format ply-binary-le -o "$scan"
# Each build's JSON report gives the cell it used (the demo's is chosen
# from --triangles); the mesh codec's quantisation step is relative to it.
"$ivga" --json build "$scan" --triangles 50000 -o "$work/statue.ivga" --force >"$work/statue.json"
"$ivga" --json build ../shared/data/scans/bunny-range/bun.conf --cell 0.002 -o "$work/bunny.ivga" --force >"$work/bunny.json"
for a in statue bunny; do
    cell=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["simplify"]["cell"])' "$work/$a.json")
    target/release/examples/tile_codecs "$work/$a.ivga" 3 19 >"$out/tiles-$a.jsonl"
    target/release/examples/mesh_codecs "$work/$a.ivga" "$cell" 0.0625 0.015625 0.00390625 >"$out/mesh-$a.jsonl"
done
echo "results in $out"
