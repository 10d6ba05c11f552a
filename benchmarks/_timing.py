"""Timing helper shared by the benchmarks (run them as ``python benchmarks/<name>.py``)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np


def median_time(f: Callable[[], Any], repeats: int) -> tuple[float, Any]:
    """Median wall time of ``f()`` over ``repeats`` calls, s, and the last result.

    Medians, not means: these machines are shared and a single slow call
    should not move the figure.
    """
    ts, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = f()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts)), out
