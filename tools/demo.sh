#!/usr/bin/env bash
# The main job on the embedded default: generates a procedural statue scan
# (2 million points, binary PLY with exact normals, scanner-like noise) and
# runs it through the stages that exist: the streaming ingestion pass
# (`inspect`); the whole build into an .ivga asset (`build`: clustering,
# triangulation, triangle tree, quality pass, then the normal-map bake and a
# pass measuring the baked normals against the exact ones); a look inside
# the asset (`info`, `verify`); and the appearance check (`appearance`: the
# asset and the scan rendered alike, CIE ΔE between them, for the full view
# and four close-ups at one texel per pixel, under studio and grazing
# light), images in target/demo/appearance/VIEW-LIGHTS/; then light: the
# statue stands in the fixture room (fixtures/scenes/, scaled to 3 m, a
# rectangle light under the ceiling), `light` precomputes every object's
# irradiance grid, and `reference --grids` renders target/demo/lit.png with
# direct light traced and indirect light from the grids, and `render` the same
# camera with the wgpu renderer into target/demo/lit-gpu.png.
#
#   tools/demo.sh [POINTS]        default 2000000; output in target/demo/
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-2000000}
cargo build --release --quiet
SECONDS=0
ivga=target/release/ivga
mkdir -p target/demo
scan=target/demo/statue-$n.ply
[ -f "$scan" ] || $ivga generate --shape statue --points "$n" --seed 1 --noise 0.0005 --float --format ply-binary-le -o "$scan"
$ivga inspect "$scan"
$ivga build "$scan" -o target/demo/statue.ivga --measure --force   # the default preset
$ivga info target/demo/statue.ivga
$ivga verify target/demo/statue.ivga
$ivga appearance target/demo/statue.ivga --scan "$scan" --out target/demo/appearance --force

# Light: the statue in the room, its grids, a lit image.
rooms=$(pwd)/fixtures/scenes
scene=target/demo/room-statue.toml
{
  for wall in floor:0.75,0.75,0.75 ceiling:0.75,0.75,0.75 back:0.75,0.75,0.75 front:0.75,0.75,0.75 \
              left:0.63,0.065,0.05 right:0.14,0.45,0.091; do
    printf '[[object]]\nname = "%s"\nmesh = "%s/%s.ply"\nscale = 3\nalbedo = [%s]\n\n' \
      "${wall%%:*}" "$rooms" "${wall%%:*}" "${wall#*:}"
  done
  printf '[[object]]\nname = "statue"\nasset = "%s"\ntranslate = [1.5, 1.5, 0.97]\nalbedo = [0.8, 0.75, 0.7]\n\n' \
    "$(pwd)/target/demo/statue.ivga"
  printf '[[light]]\ntype = "rect"\ncentre = [1.5, 1.5, 2.98]\nedge1 = [0.6, 0, 0]\nedge2 = [0, -0.6, 0]\nradiance = [15, 15, 15]\n\n'
  printf '[[camera]]\nname = "main"\nposition = [1.5, 0.1, 1.2]\ntarget = [1.5, 1.5, 0.9]\nfov = 60\nwidth = 320\nheight = 320\n'
} > "$scene"
$ivga light "$scene" -o target/demo/lit --samples 256 --force
$ivga reference "$scene" --camera main --grids target/demo/lit --samples 16 -o target/demo/lit.png --force
# The same camera with the wgpu renderer: shadow maps, the grids on the GPU.
gpu_png="target/demo/lit-gpu.png"
if ! $ivga render target/demo/lit/scene.toml --camera main -o "$gpu_png" --force; then
  echo "ivga render: no usable GPU adapter (install mesa-vulkan-drivers for lavapipe); skipped" >&2
  gpu_png="(skipped)"
fi
echo "demo outputs: target/demo/statue.ivga, target/demo/appearance/, target/demo/lit/ (grids), target/demo/lit.png (CPU), $gpu_png (GPU)"
echo "demo took $SECONDS s (after the release build)"
