"""Run one tutorial script and save its results (a job of ``test_tutorials.py``).

Usage: ``python run_tutorial.py TUTORIAL.py RESULTS.pickle``. The tutorial runs
top to bottom as ``__main__``, exactly as ``python TUTORIAL.py`` would run it
(its directory first on ``sys.path``, so ``_settings`` is found). Then every
global that can be pickled — arrays, results, data sets — is written to
``RESULTS.pickle`` as one ``{name: value}`` dict; modules, functions, classes
and matplotlib objects are left out.

The test runs this in a subprocess: the tutorials render off-screen with
pyvista, and a GL crash must fail one test, not end the test run.
"""

from __future__ import annotations

import pickle
import runpy
import sys
import types
from pathlib import Path

_SKIP_TYPES = (types.ModuleType, types.FunctionType, types.BuiltinFunctionType, type)


def picklable_globals(namespace: dict) -> dict:
    """The entries of a script's globals worth returning to the test."""
    out = {}
    for name, value in namespace.items():
        if name.startswith("__") or isinstance(value, _SKIP_TYPES):
            continue
        if type(value).__module__.split(".")[0] == "matplotlib":
            continue
        try:
            pickle.dumps(value)
        except Exception:  # anything that does not pickle is simply not returned
            continue
        out[name] = value
    return out


def main(script: Path, results: Path) -> None:
    sys.path.insert(0, str(script.parent))
    sys.argv = [str(script)]
    namespace = runpy.run_path(str(script), run_name="__main__")
    with open(results, "wb") as fh:
        pickle.dump(picklable_globals(namespace), fh)


if __name__ == "__main__":
    main(Path(sys.argv[1]).resolve(), Path(sys.argv[2]))
