#!/usr/bin/env bash
# Where pass 2's time goes, by stage: a build of HEAD with
# tools/dev/pass2-stages.patch applied, whose bucket tasks stop after stage K
# when IVGA_STAGE=K (the production code has no such switch):
#
#   0  points parsed, routed and gathered into buckets, nothing located
#   1  + the bucket's cell order (keys and radix sort)
#   2  + the groups filled (points fetched, normals decoded)
#   3  + the group kernel (triangle, tile coordinates, seam targets)
#   4  + the splat records emitted (into nothing)
#   5  + the splats for other buckets' tiles handed over and applied
#   6  + the bucket's own splats gathered (not applied)
#   -  everything (IVGA_STAGE unset): the own splats sorted and applied
#
# Each stage's CPU-ns a point of pass 2 less the one before is that
# stage's cost. Stages alternate within each round, since on a shared VM
# one binary's speed moves by 10% or more from minute to minute.
#
#   tools/dev/pass2-stages.sh ROUNDS MESH SCAN
#       MESH  the asset to bake (`ivga simplify SCAN --cell 0.005`)
#       SCAN  the scan (e.g. bench-data/statue-20000000-bin.ply)
#
# Builds in a temporary worktree (its own target directory, removed
# afterwards), unless STAGES_BIN names such a build already; the outputs
# of the full stage are the normal bake's.
set -euo pipefail
[ $# -eq 3 ] || { sed -n '2,24p' "$0" >&2; exit 2; }
rounds=$1 mesh=$2 scan=$3
root=$(cd "$(dirname "$0")/../.." && pwd)
tmp=$(mktemp -d)
trap 'git -C "$root" worktree remove --force "$tmp/wt" 2>/dev/null || true; rm -rf "$tmp"' EXIT
if [ -n "${STAGES_BIN:-}" ]; then
    bin=$STAGES_BIN
else
    git -C "$root" worktree add --quiet --detach "$tmp/wt" HEAD
    git -C "$tmp/wt" apply "$root/tools/dev/pass2-stages.patch" || {
        echo "tools/dev/pass2-stages.patch no longer applies to HEAD: see its first lines" >&2
        exit 1
    }
    (cd "$tmp/wt" && CARGO_TARGET_DIR=$tmp/target cargo build --release --quiet)
    bin=$tmp/target/release/ivga
fi
runs=$tmp/runs.tsv
stages=(0 1 2 3 4 5 6 all)
for r in $(seq "$rounds"); do
    for st in "${stages[@]}"; do
        cat "$scan" > /dev/null
        load=$(cut -d' ' -f1 /proc/loadavg)
        if [ "$st" = all ]; then env=(env -u IVGA_STAGE); else env=(env IVGA_STAGE="$st"); fi
        "${env[@]}" "$bin" --json bake "$mesh" --scan "$scan" -o "$tmp/out.ivga" --force \
            > "$tmp/report.json" 2> "$tmp/err" || { cat "$tmp/err" >&2; exit 1; }
        python3 - "$tmp/report.json" "$st" "$load" >> "$runs" <<'EOF'
import json, sys
path, st, load = sys.argv[1:]
b = json.load(open(path))["bake"]
t, n = b["timings"], b["splat"]["points"]
cpu = t.get("pass2_cpu_s") or 0.0
print("\t".join(str(x) for x in [st, round(t["pass2_s"], 3), round(cpu * 1e9 / max(n, 1)), load]))
EOF
        tail -1 "$runs" | awk -F'\t' '{printf "stage %s  pass2 %.2f s  %d CPU-ns/pt  load %s\n", $1, $2, $3, $4}'
    done
done
python3 - "$runs" "${stages[@]}" <<'EOF'
import sys, statistics
rows = [l.rstrip("\n").split("\t") for l in open(sys.argv[1])]
print("\nstage | pass 2 s | CPU-ns/pt | the stage's own")
prev = 0
for st in sys.argv[2:]:
    mine = [r for r in rows if r[0] == st]
    s = [float(r[1]) for r in mine]
    ns = [float(r[2]) for r in mine]
    m = statistics.median(ns)
    print(f"{st} | {statistics.median(s):.2f} ({min(s):.2f}-{max(s):.2f}) | "
          f"{m:.0f} ({min(ns):.0f}-{max(ns):.0f}) | {m - prev:+.0f}")
    prev = m
EOF
