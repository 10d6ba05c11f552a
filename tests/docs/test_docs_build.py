"""The documentation builds with ``sphinx-build -W`` (warnings are errors), offline.

The docs tree is copied to a temporary directory first: autosummary and
sphinx-gallery write generated sources next to the sources, and the work tree
must stay clean. The build runs in a subprocess, with the gallery's execution off
(``-D plot_gallery=0``): ``test_tutorials.py`` runs every tutorial and checks its
physics, and a second, full-length run of them here took 6 of the suite's 36 minutes
on a 2-vCPU machine. The pages are built from the scripts all the same.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("sphinx")
ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"


@pytest.mark.slow
def test_sphinx_build_without_warnings(tmp_path):
    before = sorted(p.relative_to(DOCS) for p in DOCS.rglob("*") if "__pycache__" not in p.parts)
    src = tmp_path / "docs"
    shutil.copytree(
        DOCS,
        src,
        ignore=shutil.ignore_patterns(
            "_build", "auto_tutorials", "generated", "sg_execution_times.rst", "__pycache__"
        ),
    )
    out = tmp_path / "html"
    env = dict(os.environ, MPLBACKEND="Agg", BIPANTO_TUTORIAL_OUT=str(tmp_path / "tut"))
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "sphinx",
            "-W",
            "--keep-going",
            "-b",
            "html",
            "-q",
            "-D",
            "plot_gallery=0",
            str(src),
            str(out),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
        cwd=tmp_path,
    )
    assert p.returncode == 0, (p.stdout + p.stderr)[-4000:]
    assert (out / "index.html").is_file()
    api = (out / "api" / "generated" / "bipanto.io.mesh.html").read_text(encoding="utf-8")
    assert 'id="bipanto.io.mesh.write_path"' in api  # generated from the docstrings
    assert "bipanto.lattice.network.SpringNetwork" in (
        out / "api" / "generated" / "bipanto.lattice.network.html"
    ).read_text(encoding="utf-8")
    tutorials = sorted(p.name for p in (out / "auto_tutorials").glob("tutorial_*.html"))
    assert {
        "tutorial_01_bias_extension.html",
        "tutorial_02_paraview_overlay.html",
        "tutorial_03_custom_lattice.html",
    } <= set(tutorials)
    index = (out / "index.html").read_text(encoding="utf-8")
    assert "Units and conventions" in index and "N·mm/rad" in index
    after = sorted(p.relative_to(DOCS) for p in DOCS.rglob("*") if "__pycache__" not in p.parts)
    assert after == before  # the build wrote nothing into the source tree
