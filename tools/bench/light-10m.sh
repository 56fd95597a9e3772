#!/usr/bin/env bash
# A scene of 10 million triangles (a height field under a rectangle
# light): load time, trace speed and peak resident memory of
# `ivga reference`. Usage: tools/bench/light-10m.sh [TRIANGLES]
set -euo pipefail
cd "$(dirname "$0")/../.."
n=${1:-10000000}
dir=target/bench-light-10m
mkdir -p "$dir"
py=$(tools/setup/mitsuba.sh)/bin/python
cargo build --release --quiet
[ -f "$dir/grid-$n.ply" ] || "$py" tools/bench/make_grid_mesh.py "$n" "$dir/grid-$n.ply"
cat > "$dir/scene.toml" <<TOML
[[object]]
name = "terrain"
mesh = "grid-$n.ply"
albedo = [0.6, 0.6, 0.6]

[[light]]
type = "rect"
centre = [0, 0, 1]
edge1 = [0.5, 0, 0]
edge2 = [0, -0.5, 0]
radiance = [10, 10, 10]

[[light]]
type = "sky"
radiance = [0.2, 0.3, 0.5]
TOML
"$py" - "$dir/points.csv" <<'PY'
import math, random, sys
# Points on the height field z = 0.02 sin(9x) cos(7y) with its normal.
random.seed(1)
with open(sys.argv[1], "w") as f:
    for _ in range(1000):
        x, y = random.uniform(-0.9, 0.9), random.uniform(-0.9, 0.9)
        z = 0.02 * math.sin(9 * x) * math.cos(7 * y)
        dx, dy = 0.18 * math.cos(9 * x) * math.cos(7 * y), -0.14 * math.sin(9 * x) * math.sin(7 * y)
        f.write(f"{x},{y},{z},{-dx},{-dy},1\n")
PY
/usr/bin/time -v target/release/ivga --json reference "$dir/scene.toml" --points "$dir/points.csv" \
  --samples 64 --quantity total -o "$dir/out.csv" --force > "$dir/summary.json" 2> "$dir/time.txt"
cat "$dir/summary.json"
grep -E "Maximum resident|Elapsed" "$dir/time.txt"
