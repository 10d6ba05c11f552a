"""Fixtures of the robustness tests: a small valid data set on disk to corrupt."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from bipanto.experiments.recordings import DataSet
from bipanto.synthetic import synthesize

TRUTH = {"k_e": 12.0, "k_r1": 18.0, "k_r2": 30.0}


def make_valid() -> DataSet:
    """Two 2×2-cell synthetic recordings (extension, reinforced shear), 40 noisy samples each."""
    return DataSet(
        (
            synthesize("X", "extension", 2, 2, TRUTH, 12.0, n_samples=40, noise_N=0.02, seed=1),
            synthesize(
                "S", "shear", 2, 2, TRUTH, 12.0, reinforced=True, n_samples=40, noise_N=0.02, seed=2
            ),
        )
    )


@pytest.fixture(scope="session")
def valid_dir(tmp_path_factory) -> Path:
    """The valid data set written to disk (read-only for the tests: copy before corrupting)."""
    return make_valid().save(tmp_path_factory.mktemp("valid") / "set")


@pytest.fixture
def work_set(valid_dir: Path, tmp_path: Path) -> Path:
    """A fresh copy of the valid data set to corrupt."""
    return Path(shutil.copytree(valid_dir, tmp_path / "set"))
