#!/usr/bin/env bash
# Appearance baseline (normal-map issue): mean CIE ΔE 1976 between the
# simplified statue and its full-resolution points, at several cell sizes,
# two views and both light sets, with the mesh shaded by its vertex
# normals (`--no-tiles`) and, where the asset has tiles, by its tiles.
# Prints a Markdown table on stdout; the images of each run stay in
# $work/appearance-*.
#
#   tools/bench/appearance-baseline.sh [POINTS] [CELLS...]
#       default: 2000000 0.01 0.02 0.05
#
# IVGA=path/to/ivga picks the binary (default target/debug/ivga, built
# here); the run is deterministic (the splat does not depend on point
# order), only the times vary.
set -euo pipefail
cd "$(dirname "$0")/../.."
points=${1:-2000000}
shift || true
cells=("${@:-0.01 0.02 0.05}")
read -r -a cells <<<"${cells[*]}"
ivga=${IVGA:-target/debug/ivga}
[ -n "${IVGA:-}" ] || cargo build --quiet
work=${WORK:-/tmp/ivga-appearance}
mkdir -p "$work"
scan=$work/statue-$points.ply
[ -f "$scan" ] || "$ivga" generate --shape statue --points "$points" --seed 1 --float -o "$scan" -q

field() { # json-file key.path
    python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(eval('d'+''.join('[%r]'%k for k in sys.argv[2].split('.'))))" "$1" "$2"
}

echo "| cell | triangles | view | lights | normals | mean ΔE | median | p95 | holes |"
echo "|---|---|---|---|---|---|---|---|---|"
for cell in "${cells[@]}"; do
    asset=$work/statue-$points-$cell.ivga
    [ -f "$asset" ] || "$ivga" simplify "$scan" -o "$asset" --cell "$cell" -q
    for view in 0,1,0 1,1,-0.4; do
        for lights in studio raking; do
            for mode in vertex tiles; do
                flag=()
                [ "$mode" = vertex ] && flag=(--no-tiles)
                out=$work/appearance-$points-$cell-$view-$lights-$mode
                "$ivga" appearance "$asset" --scan "$scan" --out "$out" --force -q \
                    --views full --view "$view" --lighting "$lights" "${flag[@]}"
                j=$out/appearance.json
                if [ "$mode" = tiles ] && [ "$(field "$j" mesh.triangles_with_tiles)" = 0 ]; then
                    continue
                fi
                printf '| %s | %s | %s | %s | %s | %.3f | %.3f | %.3f | %.3f%% |\n' \
                    "$cell" "$(field "$j" mesh.triangles)" "$view" "$lights" "$mode" \
                    "$(field "$j" delta_e.mean)" "$(field "$j" delta_e.median)" \
                    "$(field "$j" delta_e.p95)" \
                    "$(python3 -c "print(100*$(field "$j" delta_e.hole_fraction))")"
            done
        done
    done
done
