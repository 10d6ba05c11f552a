"""Fixtures of the export tests: a small simulated load path (a 2 × 3 sheet)."""

from __future__ import annotations

import numpy as np
import pytest

import bipanto
from bipanto.experiments import build


@pytest.fixture(scope="session")
def small_path():
    """``(experiment, PathResult)`` of a 2 × 3-cell bias-extension test to 8 mm, 4 states."""
    exp = build("S23", "extension", 2, 3)
    res = bipanto.simulate(exp, bipanto.PAPER_PARAMS, np.linspace(2.0, 8.0, 4))
    assert res.complete and res.n_steps == 4
    return exp, res
