#!/usr/bin/env bash
# The test command of the README: every test binary of the crate, even
# after one fails (--no-fail-fast), release-optimised dependencies (see
# Cargo.toml's profiles), on all cores. Sets up what the tests need first:
# the Python venv of tests/format_python.rs (tools/setup/python.sh), whose
# interpreter the test finds through IVGA_PYTHON.
set -euo pipefail
cd "$(dirname "$0")/.."
IVGA_PYTHON="$(tools/setup/python.sh)"
export IVGA_PYTHON
cargo test --all-targets --no-fail-fast "$@"
