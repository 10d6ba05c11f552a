#!/usr/bin/env bash
# Set up a fresh virtual environment in .venv and run lint + the whole test suite.
#
# Needs only python3 (>= 3.11, with venv). Two optional parts need system packages that pip
# cannot bring: an off-screen OpenGL for the pyvista render tests (libosmesa6) and the CHOLMOD
# solver (scikit-sparse builds from source: SuiteSparse headers, a C compiler, Python headers).
# As root with apt-get they are installed; otherwise, or if an install or build fails, they are
# skipped, named in one line here and in pytest's summary, and the suite tests the default
# (pure-wheel) solver path.
set -euo pipefail
cd "$(dirname "$0")/.."
say() { echo "test.sh: $*"; }

if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  need=()
  ldconfig -p | grep -q libOSMesa || need+=(libosmesa6)
  [ -e /usr/include/suitesparse/cholmod.h ] || need+=(libsuitesparse-dev)
  command -v cc >/dev/null || need+=(gcc)
  python3 -c 'import sysconfig, os, sys; sys.exit(not os.path.exists(os.path.join(sysconfig.get_paths()["include"], "Python.h")))' \
    || need+=(python3-dev)
  if [ ${#need[@]} -gt 0 ]; then
    say "installing system packages: ${need[*]}"
    if ! { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}" >/dev/null; }; then
      say "apt-get install failed; continuing without: ${need[*]}"
    fi
  fi
else
  say "not root or no apt-get: system packages not installed (off-screen GL: libosmesa6; CHOLMOD: libsuitesparse-dev, a C compiler, Python headers); tests needing them are skipped"
fi

python3 -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e ".[all]"

# CHOLMOD: only where SuiteSparse's headers, a compiler and Python's headers are all present.
why=""
[ -e /usr/include/suitesparse/cholmod.h ] || why="no SuiteSparse headers (libsuitesparse-dev)"
command -v cc >/dev/null || why="${why:+$why, }no C compiler"
.venv/bin/python -c 'import sysconfig, os, sys; sys.exit(not os.path.exists(os.path.join(sysconfig.get_paths()["include"], "Python.h")))' \
  || why="${why:+$why, }no Python headers"
if [ -z "$why" ]; then
  .venv/bin/python -m pip install -q -e ".[cholmod]" >/dev/null 2>&1 || why="scikit-sparse failed to build"
fi
if [ -n "$why" ]; then
  say "CHOLMOD skipped ($why): the suite tests the default solver path only"
else
  say "CHOLMOD installed: tested beside the default solver path"
fi

.venv/bin/ruff check src tests benchmarks docs scripts
.venv/bin/ruff format --check src tests benchmarks docs scripts
# Two test processes (BIPANTO_TEST_WORKERS; 0 runs in this process): most tests use one core,
# and the diagnosis tests' own two workers leave the second one idle in their serial parts
# (the serial suite took 28 min on a 2-vCPU AMD EPYC VM). The work units are modules, split by
# their module-scoped fixtures' parameters (tests/conftest.py), long ones first: a module's
# shared fixture (one diagnosis of a data set) is computed once.
.venv/bin/python -m pytest -q -n "${BIPANTO_TEST_WORKERS:-2}" --dist loadgroup --no-loadscope-reorder "$@"
