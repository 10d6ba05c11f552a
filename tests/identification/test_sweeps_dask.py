"""Sweeps on a 2-worker Dask LocalCluster give bit-identical results to serial runs.

One cluster (``make_executor(2, "local")``: 2 processes, 1 thread each) serves
every test of the module; results are compared exactly (``==`` on floats),
apart from wall times and the executor description. Two 2×2-cell synthetic
specimens, 2–4 tasks per sweep.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from bipanto.cli import main
from bipanto.identification import Evaluator, RunOptions, bootstrap, fit, loss_surface, multistart
from bipanto.identification.executors import LocalDaskExecutor, make_executor

from ._data import TINY, TRUTH, make, with_noise

pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def pair():
    return with_noise(make(TINY[:2], 200, False), 0.025, 0.0, seed=3)


@pytest.fixture(scope="module")
def cluster():
    ex = make_executor(2, "local")
    yield ex
    ex.close()


def strip(d):
    if isinstance(d, dict):
        return {k: strip(v) for k, v in d.items() if k not in ("wall_s", "executor", "workers")}
    if isinstance(d, list):
        return [strip(v) for v in d]
    return d


def test_local_cluster_executor(cluster) -> None:
    assert isinstance(cluster, LocalDaskExecutor) and cluster.local
    assert cluster.description == "dask LocalCluster (2 workers)"
    info = cluster._client.scheduler_info()["workers"]
    assert len(info) == 2 and all(w["nthreads"] == 1 for w in info.values())
    got = sorted(cluster.as_completed(abs, [-3, 1, -2]))
    assert got == [(0, 3), (1, 1), (2, 2)] and cluster.map(abs, [-1, -5]) == [1, 5]


def test_multistart_on_dask_equals_serial(pair, cluster, tmp_path: Path) -> None:
    serial = multistart(pair, 3, seed=4)
    dask = multistart(
        pair, 3, seed=4, run=RunOptions(executor=cluster, checkpoint=tmp_path / "cp.jsonl")
    )
    assert dask.executor == cluster.description
    assert strip(dask.to_dict()) == strip(serial.to_dict())
    assert [f.params for f in dask.fits if f] == [f.params for f in serial.fits if f]


def test_bootstrap_on_dask_equals_serial(pair, cluster) -> None:
    serial = bootstrap(pair, TRUTH, 3, seed=1, noise=0.025)
    dask = bootstrap(pair, TRUTH, 3, seed=1, noise=0.025, run=RunOptions(executor=cluster))
    assert strip(dask.to_dict()) == strip(serial.to_dict())
    assert dask.samples == serial.samples and dask.stderr == serial.stderr


def test_loss_surface_and_fit_on_dask_equal_serial(pair, cluster) -> None:
    centre = {"k_e": 12.5, "k_r1": 17.0, "k_r2": 31.0}
    a = loss_surface(Evaluator(pair), centre, 0.2, 2)
    b = loss_surface(Evaluator(pair, executor=cluster), centre, 0.2, 2, batch=8)
    assert a == b  # dataclass equality: every grid value and cost exactly
    fa = fit(pair, "least-squares")
    fb = fit(pair, "least-squares", executor=cluster)
    assert fb.params == fa.params and fb.cost == fa.cost and fb.stderr == fa.stderr
    np.testing.assert_array_equal(fb.correlation, fa.correlation)


def test_cli_dask_local_starts_and_closes_its_own_cluster(pair, tmp_path: Path, capsys) -> None:
    data = pair.save(tmp_path / "set")
    out, ref = tmp_path / "dask", tmp_path / "serial"
    args = [
        "loss-surface",
        str(data),
        "--params",
        "12,18,30",
        "--span",
        "0.2",
        "--n",
        "2",
        "--quiet",
    ]
    assert main([*args, "--out", str(ref)]) == 0
    assert main([*args, "--out", str(out), "--dask", "local", "--workers", "2"]) == 0, (
        capsys.readouterr().err
    )
    assert capsys.readouterr().err == ""  # no cluster chatter on stderr
    assert json.loads((out / "loss_surface.json").read_text()) == json.loads(
        (ref / "loss_surface.json").read_text()
    )
