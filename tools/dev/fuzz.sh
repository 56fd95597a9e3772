#!/usr/bin/env bash
# Builds every cargo-fuzz target and runs each in turn for a given time.
#
#   tools/dev/fuzz.sh [SECONDS_PER_TARGET] [TARGET...]
#
# Defaults: 240 s each, targets ivga_reader, ply, xyz. Each target starts
# from its committed seeds (fuzz/seeds/NAME, written by
# tools/dev/make-fuzz-seeds.sh) and grows a scratch corpus in fuzz/corpus/NAME
# (ignored by git); crashes land in fuzz/artifacts/NAME. Inputs are capped
# at 64 KiB and the process at 2 GiB of RSS, so that an allocation from an
# unchecked count shows up as an OOM. One target runs at a time (libFuzzer
# on one core); this is a script for long runs, not a CI step.
#
# Only the stable toolchain is assumed: RUSTC_BOOTSTRAP=1 lets cargo-fuzz
# pass its -Z flags (sanitizer, coverage instrumentation) to it.
set -euo pipefail
cd "$(dirname "$0")/../.."
secs="${1:-240}"
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
    targets=(ivga_reader ply xyz)
fi
export RUSTC_BOOTSTRAP=1
for t in "${targets[@]}"; do
    cargo fuzz build "$t"
done
status=0
for t in "${targets[@]}"; do
    seeds="fuzz/seeds/${t%_reader}"
    mkdir -p "fuzz/corpus/$t"
    echo "== $t: ${secs}s from $seeds"
    cargo fuzz run "$t" "fuzz/corpus/$t" "$seeds" -- \
        -max_total_time="$secs" -rss_limit_mb=2048 -max_len=65536 \
        -print_final_stats=1 || status=$?
done
exit "$status"
