"""Which optional system-level parts this machine has, probed once per test session.

The suite always tests the default (pure-wheel) paths. Two parts need system libraries that a
plain ``pip install`` cannot bring, and are tested only where present:

* CHOLMOD (scikit-sparse: SuiteSparse headers and a C compiler to build it);
* an off-screen OpenGL for pyvista renders (Debian: ``libosmesa6``). A render without one kills
  the interpreter, so the probe renders in a subprocess.

``tests/conftest.py`` prints the result as one line of the pytest header.
"""

from __future__ import annotations

import functools
import os
import subprocess
import sys

import pytest

from bipanto.solver.linear import cholmod_available

_PROBE = """
from bipanto.plotting.render import configure_offscreen
configure_offscreen()
import pyvista
p = pyvista.Plotter(off_screen=True, window_size=(32, 32))
p.add_mesh(pyvista.Line())
img = p.screenshot(return_img=True)
assert img.shape[:2] == (32, 32)
"""


def offscreen_env() -> dict[str, str]:
    """The environment a render subprocess needs (OSMesa window when there is no display)."""
    env = dict(os.environ)
    if not env.get("DISPLAY"):
        env.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkOSOpenGLRenderWindow")
    return env


@functools.cache
def offscreen_gl() -> tuple[bool, str]:
    """``(available, why)``: can pyvista render off-screen here? Probed in a subprocess."""
    try:
        import pyvista  # noqa: F401
    except ImportError:
        return False, "pyvista not installed (pip install 'bipanto[render]')"
    try:
        p = subprocess.run(
            [sys.executable, "-c", _PROBE],
            env=offscreen_env(),
            capture_output=True,
            text=True,
            timeout=120,
        )
    except subprocess.TimeoutExpired:
        return False, "off-screen render probe timed out"
    if p.returncode == 0:
        return True, "off-screen OpenGL works"
    return False, (
        f"no off-screen OpenGL (probe exited {p.returncode}; Debian: apt-get install libosmesa6)"
    )


def cholmod() -> tuple[bool, str]:
    """``(available, why)`` for the optional CHOLMOD solver path."""
    if cholmod_available():
        return True, "CHOLMOD (scikit-sparse) installed"
    return False, (
        "CHOLMOD not installed (needs libsuitesparse-dev, a C compiler and "
        "pip install 'scikit-sparse<0.5')"
    )


def summary() -> str:
    """One line: which optional parts are tested on this machine and which are skipped."""
    parts = []
    for name, (ok, why) in (("CHOLMOD", cholmod()), ("off-screen GL", offscreen_gl())):
        parts.append(f"{name}: tested" if ok else f"{name}: SKIPPED — {why}")
    return "bipanto optional system parts: " + "; ".join(parts)


def needs_offscreen_gl(func):
    """Skip a test (with the reason) where pyvista cannot render off-screen."""
    ok, why = offscreen_gl()
    return pytest.mark.skipif(not ok, reason=why)(func)
