#!/usr/bin/env bash
# Path-tracer speed and accuracy against Mitsuba 3 on the room fixture, in
# one run: paths and rays per second on this machine's cores, relative RMS
# of irradiance at surface points, and the equal-error-per-second ratio.
# Usage: tools/bench/light-speed.sh [OUT_DIR]   (default target/bench-light)
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${1:-target/bench-light}
mkdir -p "$out"
tools/setup/mitsuba.sh >/dev/null
py=target/venv-mitsuba/bin/python
cargo build --release --quiet
for q in indirect direct; do
  for bounces in 5; do
    spp=16384; mspp=16384
    if [ "$q" = direct ]; then mspp=131072; fi
    "$py" tools/bench/mitsuba_compare.py fixtures/scenes/room.toml --points 40 \
      --spp "$spp" --mitsuba-spp "$mspp" --mitsuba-runs 4 --quantity "$q" \
      --max-bounces "$bounces" --out "$out/$q-$bounces" > /dev/null
    echo "== $q, $bounces bounces"; cat "$out/$q-$bounces/summary.json"; echo
  done
done
