#!/usr/bin/env bash
# The main job on the embedded default: generates a procedural statue scan
# (2 million points, binary PLY with exact normals, scanner-like noise) and
# runs it through the stages that exist: the streaming ingestion pass
# (`inspect`), the out-of-core simplification into an .ivga asset
# (`simplify`: clustering, triangulation, triangle tree, quality pass), and
# a look inside the asset (`info`, `verify`). It grows into the full build.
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
$ivga simplify "$scan" --triangles 50000 -o target/demo/statue.ivga --force
$ivga info target/demo/statue.ivga
$ivga verify target/demo/statue.ivga
