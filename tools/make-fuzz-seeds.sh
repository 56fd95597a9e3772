#!/usr/bin/env bash
# Writes the fuzz seeds of fuzz/seeds/ivga/: the golden files and two small
# generated assets (raw-stored, compact-only grids), all under 8 KiB, so
# that libFuzzer starts from files that pass every check.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p fuzz/seeds/ivga
cp fixtures/golden/v1.0.ivga fuzz/seeds/ivga/golden.ivga
cp fixtures/golden/v1.0-minimal.ivga fuzz/seeds/ivga/minimal.ivga
IVGA_SEEDS=fuzz/seeds/ivga cargo test --test format_golden write_fuzz_seeds -- --exact
ls -l fuzz/seeds/ivga
