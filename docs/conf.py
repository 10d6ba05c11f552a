"""Sphinx configuration of the bipanto documentation (builds offline).

Build: ``sphinx-build -W -b html docs docs/_build/html``. The API reference is
generated from the package's numpydoc docstrings (autosummary, recursive); the
tutorials in ``docs/tutorials/tutorial_*.py`` become a gallery — with
sphinx-gallery when it is installed (they are then executed), else as plain
literal includes (not executed).
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
SRC = HERE.parent / "src"
if SRC.is_dir() and str(SRC) not in sys.path:  # build from a checkout without installing
    sys.path.insert(0, str(SRC))

import bipanto  # noqa: E402

# tutorials render with pyvista off-screen: select VTK's OSMesa window when headless
from bipanto.plotting.render import configure_offscreen  # noqa: E402

configure_offscreen()

project = "bipanto"
author = "bipanto developers"
copyright = "2026, bipanto developers"
version = release = bipanto.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
]
templates_path = ["_templates"]
exclude_patterns = ["_build", "tutorials", "Thumbs.db", ".DS_Store"]
root_doc = "index"
html_theme = "alabaster"
html_static_path: list[str] = []
html_theme_options = {
    "description": "Discrete spring models of bi-pantographic sheets",
    "fixed_sidebar": True,
}

# -- API reference: numpydoc docstrings through napoleon ------------------------
autosummary_generate = True
autosummary_imported_members = False
# ignore __all__: re-exports (bipanto.SpringNetwork ...) are documented once, where defined
autodoc_default_options = {
    "members": True,
    "show-inheritance": True,
    "member-order": "bysource",
    "ignore-module-all": True,
}
autodoc_typehints = "description"
autodoc_typehints_description_target = "documented"
autodoc_mock_imports: list[str] = []
napoleon_numpy_docstring = True
napoleon_google_docstring = False
napoleon_use_ivar = True  # "Attributes" sections as fields: no duplicates of dataclass fields
napoleon_use_rtype = False
napoleon_preprocess_types = False
suppress_warnings = ["autosummary.import_cycle"]
nitpicky = False

# Docstrings write absolute values as |x| (plain text); in reST that is a
# substitution reference. Escape such bars before docutils parses them.
_ABS = re.compile(r"(?<![\\|`])\|([^|`\s][^|`]*?)\|(?![|_])")
_LITERAL = re.compile(r"(``.+?``|:math:`[^`]*`)")


def _escape_bars(app, what, name, obj, options, lines) -> None:
    for k, line in enumerate(lines):
        if "|" in line and not line.lstrip().startswith(("|", "+", "=")):
            parts = _LITERAL.split(line)  # odd items are literals / math: leave them
            lines[k] = "".join(
                p if i % 2 else _ABS.sub(r"\\|\1\\|", p) for i, p in enumerate(parts)
            )


def setup(app) -> None:
    app.connect("autodoc-process-docstring", _escape_bars)


# -- tutorials gallery -----------------------------------------------------------
TUTORIALS = HERE / "tutorials"
GALLERY = "auto_tutorials"
os.environ.setdefault("MPLBACKEND", "Agg")
# files the tutorials write go to one directory outside the source tree
os.environ.setdefault("BIPANTO_TUTORIAL_OUT", tempfile.mkdtemp(prefix="bipanto_docs_tutorials_"))

try:
    import sphinx_gallery  # noqa: F401
except ImportError:
    sphinx_gallery = None

if sphinx_gallery is not None:
    extensions.append("sphinx_gallery.gen_gallery")
    sphinx_gallery_conf = {
        "examples_dirs": str(TUTORIALS),
        "gallery_dirs": str(HERE / GALLERY),
        "filename_pattern": r"tutorial_",  # execute every tutorial
        # _settings.py is what the tutorials share, not a tutorial
        "ignore_pattern": r"(__init__|conftest|_settings)\.py$",
        "within_subsection_order": "FileNameSortKey",
        "abort_on_example_error": True,
        "download_all_examples": False,
        "image_scrapers": ("matplotlib",),
        "remove_config_comments": True,
        "show_memory": False,
        "show_signature": False,
        "min_reported_time": 1e9,  # keep the pages free of timings
    }
else:  # a small include-only gallery, written before the build reads the sources

    def _write_fallback_gallery() -> None:
        out = HERE / GALLERY
        out.mkdir(exist_ok=True)
        header = (TUTORIALS / "GALLERY_HEADER.rst").read_text(encoding="utf-8")
        pages = []
        for f in sorted(TUTORIALS.glob("tutorial_*.py")):
            text = f.read_text(encoding="utf-8")
            m = re.match(r'\s*"""(.*?)"""', text, re.S)
            doc = m.group(1).strip() if m else f.stem
            rel = os.path.relpath(f, out)
            body = f"{doc}\n\n.. literalinclude:: {rel}\n   :language: python\n"
            (out / f"{f.stem}.rst").write_text(body, encoding="utf-8")
            pages.append(f.stem)
        toc = "\n".join(f"   {p}" for p in pages)
        (out / "index.rst").write_text(
            f"{header}\n.. toctree::\n   :maxdepth: 1\n\n{toc}\n", encoding="utf-8"
        )

    _write_fallback_gallery()

# dataclass attributes of the same name in different classes (e.g. ``chi2``) make
# napoleon's implicit cross-references ambiguous; they are not broken links
suppress_warnings = [*globals().get("suppress_warnings", []), "ref.python"]
