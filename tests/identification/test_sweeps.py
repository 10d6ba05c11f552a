"""Multi-start fits and the parametric bootstrap (serial; Dask in test_sweeps_dask.py).

Small problems: two 2×2-cell specimens (extension, reinforced shear) generated at
β = (12, 18, 30), 200 samples with 0.025 N of load-cell noise; 3–4 fits per sweep.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from bipanto.identification import (
    BootstrapResult,
    MultiStartResult,
    bootstrap,
    multistart,
)
from bipanto.identification.checkpoint import CheckpointMismatch, ResultCheckpoint
from bipanto.identification.cost import CostSettings
from bipanto.identification.executors import SerialExecutor
from bipanto.identification.parameters import Parameters
from bipanto.identification.stats import estimate_noise
from bipanto.identification.sweeps import (
    FitOptions,
    FitTask,
    RunOptions,
    distinct_minima,
    draw_starts,
    model_curves,
    replicate,
    run_fit_task,
    run_tasks,
)
from bipanto.modelspec import BaseSpec

from ._data import NAMES, TINY, TRUTH, make, rel_err, with_noise


@pytest.fixture(scope="module")
def clean_pair():
    return make(TINY[:2], 200, False)


@pytest.fixture(scope="module")
def pair(clean_pair):
    return with_noise(clean_pair, 0.025, 0.0, seed=3)


def strip(d):
    """A JSON result without wall times and the executor description."""
    if isinstance(d, dict):
        return {k: strip(v) for k, v in d.items() if k not in ("wall_s", "executor")}
    if isinstance(d, list):
        return [strip(v) for v in d]
    return d


# -- start points --------------------------------------------------------------------------
def test_starts_are_log_uniform_in_the_box_seeded_per_start() -> None:
    p = Parameters.for_spec(BaseSpec(), {"k_e": 20.0, "k_r1": 10.0, "k_r2": 50.0}, ("k_r2",))
    s = draw_starts(p, 400, seed=3, box=4.0)
    for n, c in (("k_e", 20.0), ("k_r1", 10.0)):
        r = np.log([x[n] / c for x in s])
        assert r.min() >= -math.log(4) and r.max() <= math.log(4)
        assert abs(r.mean()) < 0.1 and r.std() == pytest.approx(math.log(4) / math.sqrt(3), rel=0.1)
    assert all(x["k_r2"] == 50.0 for x in s)  # fixed: not drawn
    assert draw_starts(p, 5, 3, 4.0) == s[:5]  # start k depends on (seed, k) only
    assert draw_starts(p, 5, 4, 4.0) != s[:5]
    bounded = Parameters.for_spec(BaseSpec(), {"k_e": 20.0}, bounds={"k_e": (15.0, 25.0)})
    assert all(15.0 <= x["k_e"] <= 25.0 for x in draw_starts(bounded, 50, 0, 4.0))
    with pytest.raises(ValueError, match="box"):
        draw_starts(p, 3, 0, 1.0)


def test_distinct_minima_groups_end_points_best_first() -> None:
    f = [
        SimpleNamespace(values={"a": 1.0}, cost=0.5),
        None,
        SimpleNamespace(values={"a": 2.0}, cost=0.1),
        SimpleNamespace(values={"a": 1.0000001}, cost=0.4),
        SimpleNamespace(values={"a": 3.0}, cost=math.inf),
    ]
    m = distinct_minima(f, ["a"])
    assert [g["starts"] for g in m] == [[2], [0, 3]]
    assert m[1]["cost"] == 0.4 and m[1]["params"] == {"a": 1.0000001}


# -- the task runner -------------------------------------------------------------------------
class Reversed(SerialExecutor):
    """Finishes tasks in reverse order (results must not depend on it)."""

    def __init__(self) -> None:
        self.seen: list = []

    def as_completed(self, fn, tasks):
        self.seen = list(tasks)
        for i in reversed(range(len(tasks))):
            yield i, fn(tasks[i])


def _square(x: float) -> dict:
    return {"x": x, "y": x * x / 3}


def test_run_tasks_order_replay_and_partial_checkpoint(tmp_path: Path) -> None:
    keys, tasks = [f"t{k}" for k in range(5)], [0.1 * k for k in range(5)]
    ref, n0 = run_tasks(keys, tasks, _square, SerialExecutor())
    rev, _ = run_tasks(keys, tasks, _square, Reversed())
    assert ref == rev and n0 == 0 and [r["x"] for r in ref] == tasks
    cp = ResultCheckpoint(tmp_path / "cp.jsonl", {"what": "squares"})
    for k in (0, 3):
        cp.add(keys[k], _square(tasks[k]))
    ex = Reversed()
    got, replayed = run_tasks(
        keys, tasks, _square, ex, ResultCheckpoint(tmp_path / "cp.jsonl", {"what": "squares"})
    )
    assert got == ref and replayed == 2 and ex.seen == [tasks[1], tasks[2], tasks[4]]
    assert len(ResultCheckpoint(tmp_path / "cp.jsonl", {"what": "squares"})) == 5
    with pytest.raises(CheckpointMismatch, match="different sweep"):
        ResultCheckpoint(tmp_path / "cp.jsonl", {"what": "cubes"})
    with pytest.raises(ValueError, match="unique"):
        run_tasks(["a", "a"], [1, 2], _square, SerialExecutor())


def test_a_fit_that_cannot_start_is_a_result_not_an_exception(pair) -> None:
    params = Parameters.for_spec(BaseSpec(), {"k_e": 40.0, "k_r1": 3.0, "k_r2": 100.0})
    rec = run_fit_task(
        FitTask(pair, params, FitOptions("least-squares", BaseSpec(), CostSettings()))
    )
    assert rec["fit"] is None and "cannot be evaluated at the start" in rec["error"]


# -- multi-start -----------------------------------------------------------------------------
def test_multistart_finds_the_generating_parameters(pair, tmp_path: Path) -> None:
    res = multistart(pair, 3, seed=1, box=3.0)
    assert isinstance(res, MultiStartResult) and res.n_starts == 3 and len(res.fits) == 3
    best = res.best_fit
    assert best is not None and best.success and max(rel_err(best.values).values()) < 0.02
    assert res.best == min((f.cost, k) for k, f in enumerate(res.fits) if f)[1]
    assert res.minima and res.best in res.minima[0]["starts"]
    for s, f in zip(res.starts, res.fits):
        assert f is None or f.start == s
    res.save(tmp_path / "ms.json")
    d = json.loads((tmp_path / "ms.json").read_text())
    assert d["format"] == "bipanto-multistart/1" and len(d["starts"]) == 3
    assert d["best_params"] == best.values and d["best_fit"]["params"] == best.values
    res.to_csv(tmp_path / "ms.csv")
    rows = (tmp_path / "ms.csv").read_text().splitlines()
    assert rows[0].startswith("index,start_k_e,start_k_r1,start_k_r2,k_e,") and len(rows) == 4
    assert "multi-start (least-squares, 3 starts, seed 1" in res.report()


def test_multistart_checkpoint_resumes_to_the_same_result(pair, tmp_path: Path) -> None:
    cp = tmp_path / "ms.checkpoint.jsonl"
    a = multistart(pair, 2, seed=5, run=RunOptions(checkpoint=cp))
    assert len(cp.read_text().splitlines()) == 3  # header + one line per fit
    assert sorted(p.name for p in (tmp_path / "ms.checkpoint.jsonl.d").iterdir()) == [
        "start_000.jsonl",
        "start_001.jsonl",
    ]
    b = multistart(pair, 2, seed=5, run=RunOptions(checkpoint=cp))
    assert strip(b.to_dict()) == strip(a.to_dict())
    more = multistart(pair, 3, seed=5, run=RunOptions(checkpoint=cp))  # two replayed, one new
    assert strip(more.to_dict()["starts"][:2]) == strip(a.to_dict()["starts"])
    with pytest.raises(CheckpointMismatch, match="multi-start sweep"):
        multistart(
            pair, 2, seed=5, options=FitOptions("nelder-mead"), run=RunOptions(checkpoint=cp)
        )


# -- bootstrap -----------------------------------------------------------------------------
def test_model_curves_reproduce_the_noise_free_records(clean_pair) -> None:
    curves = model_curves(clean_pair, TRUTH, BaseSpec(), CostSettings(), SerialExecutor())
    for r in clean_pair:
        np.testing.assert_allclose(curves[r.name], r.force, rtol=1e-12, atol=1e-12)


def test_replicates_add_seeded_noise_of_the_given_level(clean_pair) -> None:
    curves = {r.name: r.force for r in clean_pair}
    sig = {"X": 0.05, "S": 0.2}
    a = replicate(clean_pair, curves, sig, 7, 0)
    assert (
        replicate(clean_pair, curves, sig, 7, 0).recordings[0].force.tolist()
        == a.recordings[0].force.tolist()
    )
    assert not np.array_equal(
        replicate(clean_pair, curves, sig, 7, 1).recordings[0].force, a.recordings[0].force
    )
    for r, c in zip(a, clean_pair):
        e = r.force - c.force
        assert e.std() == pytest.approx(sig[r.name], rel=0.2)
        assert r.shapes is None and r.provenance["synthetic"] is True
        np.testing.assert_array_equal(r.displacement, c.displacement)


def test_sweeps_take_fixed_flags_and_bounds_from_parameters(pair) -> None:
    held = Parameters.for_spec(BaseSpec(), TRUTH, fixed=("k_r2",))
    res = bootstrap(pair, held, 2, seed=2, noise=0.025)
    assert res.varied == ["k_e", "k_r1"] and all(set(s) == {"k_e", "k_r1"} for s in res.samples)
    box = Parameters.for_spec(BaseSpec(), TRUTH, bounds={"k_e": (11.0, 13.0)})
    ms = multistart(pair, 2, seed=0, params=box, box=3.0)
    assert all(11.0 <= s["k_e"] <= 13.0 for s in ms.starts)  # starts clipped into the bounds
    assert all(11.0 <= f.values["k_e"] <= 13.0 for f in ms.fits if f is not None)


def test_bootstrap_spread_matches_the_jacobian_errors(pair, tmp_path: Path) -> None:
    res = bootstrap(pair, TRUTH, 6, seed=2, noise=0.025)
    assert isinstance(res, BootstrapResult) and len(res.used) == 6 and not any(res.errors)
    for n in NAMES:
        assert res.std[n] > 0 and res.stderr[n] > 0
        assert 0.3 < res.ratio[n] < 3.0, res.report()  # 6 replicates: a loose check
        q = [res.percentiles[k][n] for k in ("2.5", "16", "50", "84", "97.5")]
        assert q == sorted(q) and abs(res.mean[n] / TRUTH[n] - 1) < 0.01
    assert res.noise == "sigma" and res.noise_N == {"X": 0.025, "S": 0.025}
    res.save(tmp_path / "b.json")
    d = json.loads((tmp_path / "b.json").read_text())
    assert d["format"] == "bipanto-bootstrap/1" and len(d["replicates"]) == 6
    assert d["stderr_jacobian"] == res.stderr and d["ratio_std_to_stderr"] == res.ratio
    res.to_csv(tmp_path / "b.csv")
    assert len((tmp_path / "b.csv").read_text().splitlines()) == 7
    assert "Jacobian stderr" in res.report()


def test_bootstrap_estimated_noise_and_argument_errors(pair) -> None:
    res = bootstrap(pair, TRUTH, 1, seed=0)
    assert res.noise == "estimated"
    assert res.noise_N == {r.name: estimate_noise(r.displacement, r.force) for r in pair}
    with pytest.raises(ValueError, match="noise"):
        bootstrap(pair, TRUTH, 2, noise="bogus")
    with pytest.raises(ValueError, match="noise"):
        bootstrap(pair, TRUTH, 2, noise=-1.0)
    with pytest.raises(ValueError, match="shape_weight"):
        bootstrap(pair, TRUTH, 2, options=FitOptions(settings=CostSettings(shape_weight=1.0)))
    with pytest.raises(ValueError, match="lacks k_r2"):
        bootstrap(pair, {"k_e": 12.0, "k_r1": 18.0}, 2)
    with pytest.raises(ValueError, match="seed"):
        bootstrap(pair, TRUTH, 2, seed=-1)
    with pytest.raises(ValueError, match="number of tasks"):
        multistart(pair, 0)


def _die(x: int) -> int:
    import os

    os._exit(3)


def test_a_dead_worker_is_a_worker_error_and_the_pool_recovers() -> None:
    from bipanto.identification.executors import ProcessExecutor, WorkerError

    ex = ProcessExecutor(1)
    try:
        with pytest.raises(WorkerError, match="worker of the 1 processes died.*rerun"):
            list(ex.as_completed(_die, [1, 2]))
        with pytest.raises(WorkerError):
            ex.map(_die, [1])
        assert ex.map(abs, [-2, 3]) == [2, 3]  # a fresh pool
    finally:
        ex.close()
