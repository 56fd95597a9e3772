#!/usr/bin/env bash
# The main job on the embedded default: generates a procedural statue scan
# (2 million points, binary PLY with exact normals, scanner-like noise) and
# runs it through the stages that exist: the streaming ingestion pass
# (`inspect`); the whole build into an .ivga asset (`build`: clustering,
# triangulation, triangle tree, quality pass, then the normal-map bake and a
# pass measuring the baked normals against the exact ones); a look inside
# the asset (`info`, `verify`); and the appearance check (`appearance`: the
# asset and the scan rendered alike, CIE ΔE between them), images in
# target/demo/appearance/.
#
#   tools/demo.sh [POINTS]        default 2000000; output in target/demo/
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-2000000}
cargo build --release --quiet
ivga=target/release/ivga
mkdir -p target/demo
scan=target/demo/statue-$n.ply
[ -f "$scan" ] || $ivga generate --shape statue --points "$n" --seed 1 --noise 0.0005 --float --format ply-binary-le -o "$scan"
$ivga inspect "$scan"
$ivga build "$scan" --triangles 50000 -o target/demo/statue.ivga --measure --force
$ivga info target/demo/statue.ivga
$ivga verify target/demo/statue.ivga
$ivga appearance target/demo/statue.ivga --scan "$scan" --out target/demo/appearance --force
