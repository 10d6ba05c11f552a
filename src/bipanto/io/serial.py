"""The one JSON serialiser of result files and checkpoints.

Strict JSON has no NaN or infinity: non-finite floats are written as the
strings ``"nan"``, ``"inf"``, ``"-inf"`` and read back as floats. Every file
carries a ``"format"`` tag (``"bipanto-fit/1"`` ...) checked on reading, and is
written atomically (:func:`~bipanto.io.atomic.write_text`).
"""

from __future__ import annotations

import json
import math
import os
from typing import Any

import numpy as np

from .atomic import write_text

_NON_FINITE = ("nan", "inf", "-inf")


def json_ready(obj: Any) -> Any:
    """A copy for ``json.dumps``: arrays and tuples to lists, numpy scalars to Python,
    non-finite floats to strings, mapping keys to strings."""
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.generic):
        return json_ready(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else repr(obj)
    return obj


def restore(obj: Any) -> Any:
    """Undo :func:`json_ready`'s strings for non-finite floats."""
    if isinstance(obj, str) and obj in _NON_FINITE:
        return float(obj)
    if isinstance(obj, dict):
        return {k: restore(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [restore(v) for v in obj]
    return obj


def round_trip(obj: Any) -> Any:
    """``obj`` as it reads back from a file (JSON-ready, non-finite floats as strings)."""
    return json.loads(json.dumps(json_ready(obj)))


def save_json(path: str | os.PathLike, fmt: str, data: dict) -> None:
    """Write ``{"format": fmt, **data}`` atomically, indented."""
    text = json.dumps({"format": fmt, **json_ready(data)}, indent=1, ensure_ascii=False)
    write_text(path, text + "\n")


def load_json(path: str | os.PathLike, fmt: str, what: str) -> dict:
    """Read a file of :func:`save_json`; ``ValueError`` naming the file if not ``fmt``."""
    with open(path, encoding="utf-8") as fh:
        try:
            d = json.load(fh)
        except json.JSONDecodeError as err:
            raise ValueError(f"{path}, line {err.lineno}: not JSON ({err.msg})") from None
    if not isinstance(d, dict) or d.get("format") != fmt:
        got = d.get("format") if isinstance(d, dict) else None
        raise ValueError(f"{path}: not a bipanto {what} (format {got!r}, expected {fmt!r})")
    return restore(d)
