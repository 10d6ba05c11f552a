"""Parallel evaluation gives the same numbers as serial evaluation."""

from __future__ import annotations

import numpy as np
import pytest

from bipanto.identification.evaluator import Evaluator
from bipanto.identification.executors import DaskExecutor, ProcessExecutor, make_executor

from ._data import NAMES

P0 = {"k_e": 14.0, "k_r1": 16.0, "k_r2": 35.0}


def _same(a, b) -> None:
    assert a.names == b.names
    for n in a.names:
        np.testing.assert_array_equal(a.residuals[n], b.residuals[n])
        np.testing.assert_array_equal(a.jacobian[n], b.jacobian[n])


def test_process_pool_matches_serial_bitwise(tiny) -> None:
    serial = Evaluator(tiny).evaluate_many([P0, {**P0, "k_e": 11.0}], NAMES)
    ex = ProcessExecutor(2)
    try:
        par = Evaluator(tiny, executor=ex).evaluate_many([P0, {**P0, "k_e": 11.0}], NAMES)
    finally:
        ex.close()
    for a, b in zip(serial, par):
        _same(a, b)


def test_make_executor_choices() -> None:
    assert make_executor(1).description == "serial"
    assert make_executor(3).description == "3 processes"
    with pytest.raises(ValueError, match="workers"):
        ProcessExecutor(0)


@pytest.mark.slow
def test_dask_cluster_matches_serial(tiny) -> None:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        ex = DaskExecutor(cluster.scheduler_address)
        try:
            par = Evaluator(tiny, executor=ex).evaluate(P0, NAMES)
        finally:
            ex.close()
    _same(Evaluator(tiny).evaluate(P0, NAMES), par)
