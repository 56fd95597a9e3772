#!/usr/bin/env bash
# The statue-in-a-room scene of tools/bench/gpu_vs_reference.sh, rendered
# by `ivga render --light both` at each area-light shadow count and each
# supersampling factor, against the path-traced image that script left in
# WORK_DIR (run it first, with the same PROFILE): mean ΔE 1976 of each
# (examples/image_delta_e.rs) and its time (the --json report's shadow_s +
# render_s: drawing the shadow maps, the frame and its readback). The
# configurations alternate within each round (A/B/C..., ROUNDS times), so
# a load that changes over the run weighs on all of them alike; times are
# medians over the rounds, ratios against the first configuration. Prints
# one Markdown table row per configuration.
#
# Usage: tools/bench/gpu_area_sweep.sh WORK_DIR
# Env: PROFILE (cargo profile, dev), ROUNDS (5), SAMPLES ("1 4 9 16 25"),
#   FACTORS ("1 2 3 4"), each axis with the other held at DEF_SAMPLES (9)
#   or DEF_FACTOR (2), ivga render's defaults.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
work=${1:?usage: gpu_area_sweep.sh WORK_DIR (from gpu_vs_reference.sh)}
[ -e "$work/path-traced.exr" ] || { echo "$work/path-traced.exr: run tools/bench/gpu_vs_reference.sh $work first" >&2; exit 1; }
PROFILE=${PROFILE:-dev}
cargo build --quiet --profile "$PROFILE" --bin ivga --example image_delta_e
dir=$( [ "$PROFILE" = dev ] && echo debug || echo "$PROFILE" )
ivga="$root/target/$dir/ivga"
de="$root/target/$dir/examples/image_delta_e"
configs=()
for s in ${SAMPLES:-1 4 9 16 25}; do configs+=("--area-shadow-samples $s --supersample ${DEF_FACTOR:-2}"); done
for k in ${FACTORS:-1 2 3 4}; do
  [ "$k" = "${DEF_FACTOR:-2}" ] || configs+=("--area-shadow-samples ${DEF_SAMPLES:-9} --supersample $k")
done
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
echo "machine: $(nproc) CPUs, load $(cut -d' ' -f1-3 /proc/loadavg), $(date -u +%FT%TZ)"
for round in $(seq "${ROUNDS:-5}"); do
  for i in "${!configs[@]}"; do
    # shellcheck disable=SC2086
    "$ivga" --json render "$work/lit/scene.toml" --camera main --light both ${configs[$i]} \
      -o "$out/$i.exr" --force 2>/dev/null \
      | python3 -c 'import json,sys; r=json.load(sys.stdin); print(r["shadow_s"]+r["render_s"], r["shadow_layers"], r["shadow_size"], r["area_shadow_samples"])' \
      >> "$out/$i.times"
  done
done
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "| options | area samples | shadow maps | mean ΔE | p95 | time (median of ${ROUNDS:-5}) | ratio |"
echo "|---|---|---|---|---|---|---|"
base=""
for i in "${!configs[@]}"; do
  stats=$("$de" "$work/path-traced.exr" "$out/$i.exr")
  row=$(python3 - "$out/$i.times" "$stats" "$base" <<'PY'
import json, statistics, sys
rows = [l.split() for l in open(sys.argv[1])]
t = statistics.median(float(r[0]) for r in rows)
s = json.loads(sys.argv[2])
base = float(sys.argv[3]) if sys.argv[3] else t
_, layers, size, got = rows[0]
print(f"{t}|{got}|{layers} x {size}^2 ({int(layers) * int(size) ** 2 * 4 / 2 ** 20:.0f} MiB)|{s['mean_delta_e']:.2f}|{s['p95_delta_e']:.2f}|{t * 1e3:.0f} ms|{t / base:.2f}")
PY
)
  [ -z "$base" ] && base=${row%%|*}
  echo "| \`${configs[$i]}\` | ${row#*|} |"
done
