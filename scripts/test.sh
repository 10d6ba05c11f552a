#!/usr/bin/env bash
# Set up a fresh virtual environment in .venv and run lint + the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
# System libraries (Debian, as root): an off-screen GL library for headless
# pyvista/VTK renders, and SuiteSparse so the optional CHOLMOD solver builds.
EXTRAS="all"
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  if ! ldconfig -p | grep -q libOSMesa || ! [ -e /usr/include/suitesparse/cholmod.h ]; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libosmesa6 libsuitesparse-dev >/dev/null
  fi
fi
[ -e /usr/include/suitesparse/cholmod.h ] && EXTRAS="all,cholmod"
python3 -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e ".[$EXTRAS]"
.venv/bin/ruff check src tests benchmarks docs scripts
.venv/bin/ruff format --check src tests benchmarks docs scripts
.venv/bin/python -m pytest -q "$@"
