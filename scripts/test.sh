#!/usr/bin/env bash
# Set up a fresh virtual environment in .venv and run lint + the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
# headless rendering (pyvista/VTK) needs an off-screen GL library on Debian
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null && ! ldconfig -p | grep -q libOSMesa; then
  apt-get update -qq && apt-get install -y -qq libosmesa6 >/dev/null
fi
python3 -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e ".[all]"
.venv/bin/ruff check src tests benchmarks docs
.venv/bin/python -m pytest -q "$@"
