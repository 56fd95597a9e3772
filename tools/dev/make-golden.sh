#!/usr/bin/env bash
# Regenerates fixtures/golden/v1.1.ivga (and v1.1-minimal.ivga) from
# ivga::format::example (the ExampleParams::GOLDEN asset, zstd level 19),
# v1.2-compact-mesh.ivga (the same asset's mesh as MSHC, stored raw) and
# v1.3-compact-tiles.ivga (its tile pages as TILC, stored raw).
# Run it only together with a format version change: tests/format_golden.rs
# requires the writer to reproduce the committed bytes of every raw-stored
# chunk and the decoded content of every compressed one. The files of
# earlier versions (v1.0*.ivga) stay: the reader must still read them.
set -euo pipefail
cd "$(dirname "$0")/../.."
IVGA_BLESS=1 cargo test --test format_golden
ls -l fixtures/golden/
