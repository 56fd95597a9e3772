#!/usr/bin/env bash
# Regenerates fixtures/golden/v1.0.ivga from ivga::format::example (the
# ExampleParams::GOLDEN asset, zstd level 19). Run it only together with a
# format version change: tests/format_golden.rs requires the writer to
# reproduce the committed bytes.
set -euo pipefail
cd "$(dirname "$0")/.."
IVGA_BLESS=1 cargo test --test format_golden
ls -l fixtures/golden/
