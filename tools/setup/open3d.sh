#!/usr/bin/env bash
# Installs Open3D 0.20 (CPU build) in a virtual environment at .venv-open3d,
# for the comparison benchmarks in tools/bench/bench-*.sh. Not needed by the tests.
# Open3D's wheel links libusb-1.0 (for its RealSense support), hence the apt
# package.
set -euo pipefail
cd "$(dirname "$0")/../.."
if ! ldconfig -p | grep -q libusb-1.0; then
    apt-get update -qq && apt-get install -y -qq libusb-1.0-0
fi
[ -x .venv-open3d/bin/python ] || python3 -m venv .venv-open3d
.venv-open3d/bin/python -m pip install --quiet --upgrade pip
.venv-open3d/bin/python -m pip install --quiet "open3d-cpu==0.20.0"
.venv-open3d/bin/python -c 'import open3d; print("open3d", open3d.__version__)'
