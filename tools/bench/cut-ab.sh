#!/usr/bin/env bash
# Issue 23's files cut by concern (simplify/cluster, bake/locate,
# bake/tiles, bake/pass2, scan/write) and vectors as glam: the whole build
# of two binaries, alternated round by round (a shared VM's speed moves
# from minute to minute, so each is measured against the other in the same
# minutes), on a point cloud (the parallel clusterer, triangulation, pass
# 2) and a mesh (the sequential clusterer's face quadrics), then every
# asset compared with `cmp`.
#
#   tools/bench/cut-ab.sh BASE NEW [ROUNDS [POINTS]]
#       BASE, NEW  `ivga` binaries (target/release/ivga of each commit)
#       ROUNDS     default 5; POINTS of the generated statue, default 2000000
#   MESH           a mesh scan, default ../shared/data/scans/meshes/lucy_vtk.ply
#
# Prints one row a run (pass 1, triangulation, pass 2 of the bake, the
# whole build, in seconds, from `--json`), then each column's median per
# binary, and whether NEW's assets are byte-identical to BASE's.
set -euo pipefail
[ $# -ge 2 ] || { sed -n '2,17p' "$0" >&2; exit 2; }
base=$1 new=$2 rounds=${3:-5} points=${4:-2000000}
mesh=${MESH:-../shared/data/scans/meshes/lucy_vtk.ply}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
scan=$tmp/statue-$points.ply
"$base" generate -q --shape statue --points "$points" --seed 1 --noise 0.0005 --float -o "$scan"
printf 'round\tbin\tinput\tpass1_s\ttriangulation_s\tbake_pass2_s\ttotal_s\n'
for r in $(seq "$rounds"); do
    for b in base new; do
        bin=$base; [ $b = new ] && bin=$new
        for input in "$scan" "$mesh"; do
            cat "$input" > /dev/null
            name=$(basename "$input" .ply)
            out=$tmp/$b-$name.ivga
            "$bin" build --json -q "$input" --triangles 50000 -o "$out" --force > "$tmp/run.json"
            python3 - "$tmp/run.json" "$r" "$b" "$name" <<'PY' | tee -a "$tmp/rows.tsv"
import json, sys
d = json.load(open(sys.argv[1]))
s, k = d["simplify"]["timings"], d["bake"]["timings"]
print("\t".join([sys.argv[2], sys.argv[3], sys.argv[4]] + ["%.3f" % x for x in
      (s["pass1_s"], s["triangulation_s"], k["pass2_s"], d["total_s"])]))
PY
        done
    done
done
python3 - "$tmp/rows.tsv" <<'PY'
import statistics, sys
rows = [l.split("\t") for l in open(sys.argv[1]).read().split("\n") if l]
print("\nmedians\tbin\tinput\tpass1_s\ttriangulation_s\tbake_pass2_s\ttotal_s")
for key in sorted({(r[1], r[2]) for r in rows}):
    cols = [[float(r[i]) for r in rows if (r[1], r[2]) == key] for i in range(3, 7)]
    print("\t".join(["", key[0], key[1]] + ["%.3f" % statistics.median(c) for c in cols]))
PY
for input in "$scan" "$mesh"; do
    name=$(basename "$input" .ply)
    if cmp -s "$tmp/base-$name.ivga" "$tmp/new-$name.ivga"; then
        echo "$name: assets byte-identical"
    else
        echo "$name: assets DIFFER"
    fi
done
