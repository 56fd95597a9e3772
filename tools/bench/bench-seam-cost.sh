#!/usr/bin/env bash
# What the seam splats cost pass 2, and what they buy: HEAD against a
# scratch build of HEAD whose seam slack is zero (`SEAM_SLACK = 0.0` in
# src/bake/locate/seam.rs), so that no point is splatted into a neighbouring
# tile (the production code has no such switch; the issue asks for seam
# splats). The slack also widens the kernel's reading of each cell's list,
# so the difference is the whole cost of the seam targets: the wider
# search, their rows, and their splats (emitted, handed over, applied).
#
#   tools/bench/bench-seam-cost.sh ROUNDS MESH SCAN
#       MESH  the asset to bake (`ivga simplify SCAN --cell 0.005`)
#       SCAN  the scan (e.g. bench-data/statue-20000000-bin.ply)
#
# Prints tools/bench/bench-pass2-ab.sh's table for the two builds, then the
# accuracy and seam figures of both (`ivga --json bake --measure`) on a
# 2M-point statue (`ivga generate --shape statue --points 2000000 --seed 1
# --float`, mesh `ivga simplify --cell 0.02`: the sweep of
# tools/bench/bench-bake.sh). Builds in a temporary worktree with its own target
# directory, removed afterwards.
set -euo pipefail
[ $# -eq 3 ] || { sed -n '2,19p' "$0" >&2; exit 2; }
rounds=$1 mesh=$2 scan=$3
root=$(cd "$(dirname "$0")/../.." && pwd)
tmp=$(mktemp -d)
trap 'git -C "$root" worktree remove --force "$tmp/wt" 2>/dev/null || true; rm -rf "$tmp"' EXIT
(cd "$root" && cargo build --release --quiet)
cp "$root/target/release/ivga" "$tmp/ivga-head"
git -C "$root" worktree add --quiet --detach "$tmp/wt" HEAD
sed -i 's/^pub(super) const SEAM_SLACK: f32 = .*;$/pub(super) const SEAM_SLACK: f32 = 0.0;/' "$tmp/wt/src/bake/locate/seam.rs"
grep -q '^pub(super) const SEAM_SLACK: f32 = 0.0;$' "$tmp/wt/src/bake/locate/seam.rs" || {
    echo "src/bake/locate/seam.rs no longer defines SEAM_SLACK as this script expects" >&2
    exit 1
}
(cd "$tmp/wt" && CARGO_TARGET_DIR=$tmp/target cargo build --release --quiet)
cp "$tmp/target/release/ivga" "$tmp/ivga-noseam"
"$root/tools/bench/bench-pass2-ab.sh" "$rounds" "$mesh" "$scan" "$tmp/ivga-head" "$tmp/ivga-noseam"

"$tmp/ivga-head" -q generate --shape statue --points 2000000 --seed 1 --float -o "$tmp/s2m.ply"
"$tmp/ivga-head" -q simplify "$tmp/s2m.ply" -o "$tmp/s2m-mesh.ivga" --cell 0.02
echo
echo "build | median deg | p95 deg | seams mean deg | seams baseline deg | seam splats"
for b in head noseam; do
    "$tmp/ivga-$b" --json bake "$tmp/s2m-mesh.ivga" --scan "$tmp/s2m.ply" -o "$tmp/s2m-$b.ivga" \
        --force --measure > "$tmp/s2m-$b.json"
    python3 - "$tmp/s2m-$b.json" "$b" <<'EOF'
import json, sys
d = json.load(open(sys.argv[1]))
a, s = d["accuracy"]["baked"], d["bake"]["seams"]
print(f"{sys.argv[2]} | {a['median_deg']} | {a['p95_deg']} | {s['mean_deg']:.3f} | "
      f"{s['baseline_mean_deg']:.3f} | {d['bake']['splat']['seam_splats']}")
EOF
done
