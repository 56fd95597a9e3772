#!/usr/bin/env bash
# A virtual environment with Mitsuba 3 and numpy for the comparison
# scripts: target/venv-mitsuba. Idempotent.
set -euo pipefail
cd "$(dirname "$0")/../.."
venv=target/venv-mitsuba
if ! "$venv/bin/python" -c "import mitsuba, numpy, matplotlib" 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet mitsuba numpy matplotlib
fi
echo "$venv"
