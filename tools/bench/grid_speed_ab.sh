#!/usr/bin/env bash
# The paper's speed comparison, alternated in one run: `ivga light` on the
# full-resolution statue scene against the simplified one (grid_sweep.py's
# scenes), ROUNDS times each, at the default 1024 paths a vertex; prints
# each run's grid time (all grids, and the statue's alone) and the ratio
# of the medians. Usage: tools/bench/grid_speed_ab.sh [SWEEP_DIR] [ROUNDS] [SIMPLIFIED.toml]
set -euo pipefail
dir=${1:-target/bench-grid}
rounds=${2:-3}
simplified=${3:-$dir/simplified-5000.toml}
ivga=${IVGA:-target/release/ivga}
run() {
  "$ivga" --json light "$1" -o "$dir/ab-out" --force | python3 -c '
import json, sys
j = json.load(sys.stdin)
s = [g for g in j["grids"] if g["object"] == "statue"][0]
print("%.3f %.3f" % (j["light_s"], s["seconds"]))'
}
full=(); simp=(); full_s=(); simp_s=()
for r in $(seq "$rounds"); do
  read -r a b < <(run "$dir/full.toml"); full+=("$a"); full_s+=("$b")
  read -r c d < <(run "$simplified"); simp+=("$c"); simp_s+=("$d")
  echo "round $r: full $a s (statue $b s), simplified $c s (statue $d s)"
done
python3 - "${full[*]}" "${simp[*]}" "${full_s[*]}" "${simp_s[*]}" <<'PY'
import statistics, sys
f, s, fs, ss = ([float(x) for x in a.split()] for a in sys.argv[1:5])
m = statistics.median
print(f"median: full {m(f):.2f} s, simplified {m(s):.2f} s, ratio {m(f) / m(s):.2f}x; "
      f"statue grid {m(fs):.2f} / {m(ss):.2f} s, ratio {m(fs) / m(ss):.2f}x")
PY
rm -rf "$dir/ab-out"
