#!/usr/bin/env bash
# Makes the Python that tests/format_python.rs runs the independent .ivga
# reader (tools/ivga_read.py) with: a virtual environment under target/
# holding numpy and zstandard. Prints nothing but the python's path on
# stdout, so that tools/test.sh can export it as IVGA_PYTHON.
#
# Idempotent: a venv that already imports both is reused. A venv, never
# `pip --break-system-packages`: the system Python is not ours to change.
# Debian splits `python3 -m venv` into the python3-venv package; as root
# (CI on a clean machine) it is installed with apt-get when missing,
# otherwise the script stops and says what to install.
#
# IVGA_PYTHON set to a python that already imports numpy and zstandard is
# used as it is (offline machines).
#
# `--plot` adds matplotlib, which only the benchmark plots need
# (tools/bench/asset_curve.py): the tests' venv stays small without it.
set -euo pipefail
cd "$(dirname "$0")/../.."
mods="numpy, zstandard"
pkgs="numpy zstandard"
if [ "${1:-}" = --plot ]; then
    mods="$mods, matplotlib"
    pkgs="$pkgs matplotlib"
fi

if [ -n "${IVGA_PYTHON:-}" ]; then
    if "$IVGA_PYTHON" -c "import $mods" 2>/dev/null; then
        echo "$IVGA_PYTHON"
        exit 0
    fi
    echo "setup-python: IVGA_PYTHON=$IVGA_PYTHON cannot import $mods" >&2
    exit 1
fi

venv=target/py-venv
py="$PWD/$venv/bin/python"
if [ -x "$py" ] && "$py" -c "import $mods" 2>/dev/null; then
    echo "$py"
    exit 0
fi
# A venv that has the tests' modules gets matplotlib added, not remade.
if [ -x "$py" ] && "$py" -c 'import numpy, zstandard' 2>/dev/null; then
    "$py" -m pip install --quiet --disable-pip-version-check $pkgs >&2
    "$py" -c "import $mods" >&2
    echo "$py"
    exit 0
fi

if ! command -v python3 >/dev/null; then
    echo "setup-python: python3 is needed by tests/format_python.rs (Debian: apt-get install python3 python3-venv)" >&2
    exit 1
fi

# Debian's python3 without python3-venv fails `-m venv` ("ensurepip is not
# available"); try it, and only then install the package or say so.
mkdir -p target
rm -rf "$venv"
if ! python3 -m venv "$venv" >&2; then
    rm -rf "$venv"
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
        echo "setup-python: installing python3-venv with apt-get" >&2
        apt-get update -qq >&2
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv >&2
        python3 -m venv "$venv" >&2
    else
        echo "setup-python: python3 cannot make a virtual environment;" \
            "install Debian's python3-venv package (sudo apt-get install python3-venv)," \
            "or set IVGA_PYTHON to a python that imports numpy and zstandard" >&2
        exit 1
    fi
fi
if ! "$py" -m pip install --quiet --disable-pip-version-check $pkgs >&2; then
    echo "setup-python: pip could not install $pkgs into $venv" \
        "(PyPI unreachable?); set IVGA_PYTHON to a python that has them" >&2
    exit 1
fi
"$py" -c "import $mods" >&2
echo "$py"
