#!/usr/bin/env bash
# The main job on the embedded default: generates a procedural statue scan
# (2 million points, binary PLY with exact normals, scanner-like noise) and
# runs it through ivga. Until the later stages land the job is `inspect`
# (the streaming ingestion pass); it grows into the full build.
#
#   tools/demo.sh [POINTS]        default 2000000; output in target/demo/
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-2000000}
cargo build --release --quiet
ivga=target/release/ivga
mkdir -p target/demo
scan=target/demo/statue-$n.ply
[ -f "$scan" ] || $ivga generate --shape statue --points "$n" --seed 1 --noise 0.0005 --format ply-binary-le -o "$scan"
$ivga inspect "$scan"
