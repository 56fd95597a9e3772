#!/usr/bin/env bash
# The test command of the README: every test of the crate, release-optimised
# dependencies (see Cargo.toml's profiles), on all cores.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --all-targets "$@"
