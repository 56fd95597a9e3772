#!/usr/bin/env bash
# Instruction counts of pass 1 and pass 2 under cachegrind: a measure of
# the code's work that, unlike the wall clock, does not move with the
# machine's load (on a shared VM the same binary's pass-1 time varies by
# 40% from run to run). It says nothing of cache misses or stalls, so a
# change that cuts instructions is still timed (tools/bench/bench-simplify.sh,
# tools/bench/bench-bake.sh) before a speed is claimed.
#
#   tools/dev/instructions.sh [BIN_DIR]
#       BIN_DIR: where `ivga` and `examples/cluster_throughput` are
#       (default target/release, built here first).
#   SCAN1   pass-1 input (default bench-data/statue-20000000-bin.ply)
#   SCAN2   pass-2 input (default: a 1M-point statue with float positions
#           and normals, generated into a temporary directory)
#
# Prints, per run, the total instructions and the top functions. Needs
# valgrind (`apt-get install valgrind`). Pass 1 runs on one thread, so
# that its count does not depend on scheduling: about 12 s at 20M points,
# and the whole script about 25 s.
set -euo pipefail
cd "$(dirname "$0")/../.."
command -v valgrind >/dev/null || { echo "valgrind not found (apt-get install valgrind)" >&2; exit 1; }
bin=${1:-}
if [ -z "$bin" ]; then
  cargo build --release --bin ivga --example cluster_throughput >&2
  bin=target/release
fi
scan1=${SCAN1:-bench-data/statue-20000000-bin.ply}
[ -f "$scan1" ] || { echo "$scan1: no such file (see tools/bench/bench_generate.sh)" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# The top functions (`sed -n`, not `head`: reading to the end spares the
# writer a SIGPIPE, which `pipefail` would take for a failure).
top() {
  cg_annotate --auto=no --show-percs=no "$1" 2>/dev/null |
    grep -E '^ *[0-9,]+ +/' | sed -n "1,${2:-6}p" | sed 's/^/    /' | cut -c1-160
}

echo "pass 1: cluster_throughput $scan1 0.005 1"
valgrind --tool=cachegrind --cache-sim=no --cachegrind-out-file="$tmp/p1.out" \
  "$bin/examples/cluster_throughput" "$scan1" 0.005 1 2>&1 | grep -E 'digest|I +refs'
top "$tmp/p1.out"

scan2=${SCAN2:-}
if [ -z "$scan2" ]; then
  scan2=$tmp/statue-1m.ply
  "$bin/ivga" -q generate --points 1000000 --normals --float --noise 0.0005 -o "$scan2"
fi
"$bin/ivga" -q simplify "$scan2" -o "$tmp/mesh.ivga" --cell 0.02
echo "pass 2 (whole bake, 8 x 8 tiles): ivga bake MESH --scan $scan2 --tile-res 8"
valgrind --tool=cachegrind --cache-sim=no --cachegrind-out-file="$tmp/p2.out" \
  "$bin/ivga" -q bake "$tmp/mesh.ivga" --scan "$scan2" -o "$tmp/baked.ivga" --tile-res 8 2>&1 |
  grep -E 'I +refs'
top "$tmp/p2.out" 10
