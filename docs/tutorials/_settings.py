"""What the tutorials share: the output directory, the test switch, ``show``.

Not a tutorial itself (the gallery skips it); each tutorial starts with
``from _settings import FAST, OUT, show``. The tutorials are plain scripts:
run on their own or in the documentation gallery they use their full
settings; ``tests/docs/test_tutorials.py`` runs each once with
``BIPANTO_TUTORIAL_FAST=1`` and checks its results.

Environment
-----------
BIPANTO_TUTORIAL_FAST
    ``1``: each tutorial uses the shorter settings it defines for the tests
    (fewer equilibria, fewer experiments).
BIPANTO_TUTORIAL_OUT
    Directory for the files the tutorials write. Default: a new temporary
    directory, kept after the run (its path is printed).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # the tutorials save figures to files; they never open a window
import matplotlib.pyplot as plt  # noqa: E402

FAST = os.environ.get("BIPANTO_TUTORIAL_FAST") == "1"
if os.environ.get("BIPANTO_TUTORIAL_OUT"):
    OUT = Path(os.environ["BIPANTO_TUTORIAL_OUT"])
else:
    OUT = Path(tempfile.mkdtemp(prefix="bipanto_tutorial_"))
    print(f"tutorial output goes to {OUT}")
OUT.mkdir(parents=True, exist_ok=True)


def show(png: str | os.PathLike) -> None:
    """Display a saved PNG as a figure (the documentation gallery shows it).

    Skipped with ``BIPANTO_TUTORIAL_FAST=1``: the tests check the files.
    """
    if FAST:
        return
    img = plt.imread(png)
    fig, ax = plt.subplots(figsize=(img.shape[1] / 150, img.shape[0] / 150), dpi=150)
    ax.imshow(img)
    ax.axis("off")
