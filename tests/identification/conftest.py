"""Fixtures: the synthetic data sets of :mod:`tests.identification._data`."""

from __future__ import annotations

from pathlib import Path

import pytest

from bipanto.experiments.recordings import DataSet

from ._data import NOISE_N, SMALL, TINY, make, with_noise


@pytest.fixture(scope="session")
def clean_small() -> DataSet:
    """3 small specimens, 400-sample noise-free records, vertices at u_max/2 and u_max."""
    return make(SMALL, 400, True)


@pytest.fixture(scope="session")
def noisy_small(clean_small: DataSet) -> DataSet:
    return with_noise(clean_small, NOISE_N, 0.02, seed=7)


@pytest.fixture(scope="session")
def tiny() -> DataSet:
    """3 specimens of 2x2 cells (cheapest solves), 300 noise-free samples each."""
    return make(TINY, 300, False)


@pytest.fixture(scope="session")
def tiny_dir(tiny: DataSet, tmp_path_factory) -> Path:
    return tiny.save(tmp_path_factory.mktemp("tiny") / "set")
