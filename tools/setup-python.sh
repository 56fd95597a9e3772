#!/usr/bin/env bash
# Installs what tools/ivga_read.py (the independent .ivga reader) needs, for
# the python3 on PATH: numpy and zstandard. Idempotent: pip does nothing when
# both are already importable, so CI may call this on every run.
set -euo pipefail
if python3 -c 'import numpy, zstandard' 2>/dev/null; then
    exit 0
fi
# A Debian system Python refuses pip installs (PEP 668); CI runs as root on
# a throwaway machine, where installing into it is what we want.
python3 -m pip install --quiet numpy zstandard ||
    python3 -m pip install --quiet --break-system-packages numpy zstandard
python3 -c 'import numpy, zstandard; print("numpy", numpy.__version__, "zstandard", zstandard.__version__)'
