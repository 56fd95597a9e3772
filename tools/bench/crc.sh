#!/usr/bin/env bash
# CRC-32C throughput, the `crc32c` crate against the slice-by-8 code it
# replaced (benches/crc.rs), into a dated run folder: crc.csv (one row per
# implementation and buffer size: mean time, throughput in GB/s = 1e9
# bytes/s, and the crate's speed-up over slice-by-8 on that size) and
# machine.txt (CPU, cores, rustc). Extra arguments go to criterion, e.g.
# `--warm-up-time 1 --measurement-time 2` for a short run.
#
#   tools/bench/crc.sh [OUT_DIR] [CRITERION_ARGS...]
#       default OUT_DIR: docs/bench/runs/$(date -u +%F)-crc
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${1:-docs/bench/runs/$(date -u +%F)-crc}
shift || true
mkdir -p "$out"
cargo bench --bench crc -- "$@"
{
  grep -m1 'model name' /proc/cpuinfo | sed 's/.*: //'
  grep -o -m1 -w 'sse4_2' /proc/cpuinfo || echo "no sse4_2"
  echo "$(nproc) cores"
  rustc --version
  date -u +%FT%TZ
} > "$out/machine.txt"
python3 - "$out/crc.csv" <<'PY'
import json, sys
from pathlib import Path
root = Path("target/criterion/crc32c")
sizes = {"4KiB": 4 << 10, "64KiB": 64 << 10, "1MiB": 1 << 20, "16MiB": 16 << 20}
mean = {}
for impl in ("slice-by-8", "crate"):
    for name in sizes:
        est = json.loads((root / impl / name / "new" / "estimates.json").read_text())
        mean[impl, name] = est["mean"]["point_estimate"]  # nanoseconds
with open(sys.argv[1], "w") as f:
    f.write("implementation,size,bytes,mean_ns,gb_per_s,speedup_over_slice_by_8\n")
    for name, n in sizes.items():
        for impl in ("slice-by-8", "crate"):
            ns = mean[impl, name]
            ratio = mean["slice-by-8", name] / ns
            f.write(f"{impl},{name},{n},{ns:.1f},{n / ns:.3f},{ratio:.2f}\n")
PY
cat "$out/crc.csv"
