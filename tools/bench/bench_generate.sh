#!/bin/sh
# Generation and conversion speed of a 20M-point statue (binary
# little-endian, double positions, float normals: 36 bytes per point).
# Usage: tools/bench/bench_generate.sh [POINTS]   (from the repository root)
# Writes into bench-data/ (git-ignored) and deletes the files afterwards.
set -eu
points=${1:-20000000}
cargo build --release
mkdir -p bench-data
/usr/bin/time -v target/release/ivga --json generate --shape statue --points "$points" --seed 1 \
    --noise 0.0005 --format ply-binary-le -o bench-data/statue.ply --force
/usr/bin/time -v target/release/ivga --json convert bench-data/statue.ply -o bench-data/converted.ply --force
rm -f bench-data/statue.ply bench-data/converted.ply
