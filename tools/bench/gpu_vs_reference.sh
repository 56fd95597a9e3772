#!/usr/bin/env bash
# The GPU image of a room with a scanned statue against the path tracer
# (issue 27): `ivga render --light both` of the lit scene, with and
# without the grids' indirect light, against `ivga reference --quantity
# total` of the same scene and camera, as mean CIE ΔE 1976
# (examples/image_delta_e.rs, exposure at the reference's 99th-percentile
# luminance). Writes the three images and the heat map of the GPU image
# with indirect light to docs/render/ (PNG) and prints one JSON line per
# comparison.
#
# Usage: tools/bench/gpu_vs_reference.sh [WORK_DIR]
# Env: POINTS (statue scan points, 100000), TRIANGLES (its asset, 20000),
#   GRID_SAMPLES (ivga light paths a vertex, 256), SAMPLES (reference paths
#   a pixel, 1024), PROFILE (cargo profile, dev), RECONSTRUCTION
#   (harmonics|paper), AREA_SAMPLES (ivga render --area-shadow-samples,
#   its default), SUPERSAMPLE (ivga render --supersample, its default),
#   KEEP=1 (reuse WORK_DIR's scan, asset, lit folder and
#   path-traced image where present: only the GPU images are redone).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
PROFILE=${PROFILE:-dev}
cargo build --quiet --profile "$PROFILE" --bin ivga --example image_delta_e
dir=$( [ "$PROFILE" = dev ] && echo debug || echo "$PROFILE" )
ivga="$root/target/$dir/ivga"
de="$root/target/$dir/examples/image_delta_e"
work=${1:-$(mktemp -d)}
mkdir -p "$work" docs/render
fixtures="$root/fixtures/scenes"
r=${RECONSTRUCTION:-harmonics}

have() { [ -n "${KEEP:-}" ] && [ -e "$1" ]; }
have "$work/statue.ply" || "$ivga" --quiet generate --shape statue --points "${POINTS:-100000}" --seed 1 --float -o "$work/statue.ply" --force
have "$work/statue.ivga" || "$ivga" --quiet build "$work/statue.ply" --triangles "${TRIANGLES:-20000}" -o "$work/statue.ivga" --force

# The fixture room scaled to 3 m, the statue on its floor (docs/scene.md,
# "A room with a scanned statue").
{
  for wall in "floor 0.75,0.75,0.75" "ceiling 0.75,0.75,0.75" "back 0.75,0.75,0.75" \
              "front 0.75,0.75,0.75" "left 0.63,0.065,0.05" "right 0.14,0.45,0.091"; do
    set -- $wall
    printf '[[object]]\nname = "%s"\nmesh = "%s/%s.ply"\nscale = 3\nalbedo = [%s]\n\n' "$1" "$fixtures" "$1" "$2"
  done
  cat <<TOML
[[object]]
name = "statue"
asset = "$work/statue.ivga"
translate = [1.5, 1.5, 0.97]
albedo = [0.8, 0.75, 0.7]

[[light]]
type = "rect"
centre = [1.5, 1.5, 2.98]
edge1 = [0.6, 0, 0]
edge2 = [0, -0.6, 0]
radiance = [15, 15, 15]

[[camera]]
name = "main"
position = [1.5, 0.1, 1.2]
target = [1.5, 1.5, 0.9]
up = [0, 0, 1]
fov = 60
width = 160
height = 160
TOML
} > "$work/scene.toml"

have "$work/lit" || "$ivga" --quiet light "$work/scene.toml" -o "$work/lit" --samples "${GRID_SAMPLES:-256}" --force
have "$work/path-traced.exr" || "$ivga" --quiet reference "$work/scene.toml" --camera main --quantity total \
  --samples "${SAMPLES:-1024}" -o "$work/path-traced.exr" --force
gpu_opts=()
[ -n "${AREA_SAMPLES:-}" ] && gpu_opts+=(--area-shadow-samples "$AREA_SAMPLES")
[ -n "${SUPERSAMPLE:-}" ] && gpu_opts+=(--supersample "$SUPERSAMPLE")
for light in both direct; do
  "$ivga" --quiet render "$work/lit/scene.toml" --camera main --light "$light" \
    --reconstruction "$r" "${gpu_opts[@]}" -o "$work/gpu-$light.exr" --force
done
echo "machine: $(nproc) CPUs, load $(cut -d' ' -f1-3 /proc/loadavg)"
echo -n "GPU with indirect against path traced: "
"$de" "$work/path-traced.exr" "$work/gpu-both.exr" --heat docs/render/statue-delta-e.png --max 10 \
  --previews docs/render/statue-path-traced.png docs/render/statue-gpu-indirect.png
echo -n "GPU without indirect against path traced: "
"$de" "$work/path-traced.exr" "$work/gpu-direct.exr" \
  --previews "$work/unused.png" docs/render/statue-gpu-direct.png
