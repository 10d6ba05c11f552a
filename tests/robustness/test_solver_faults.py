"""Paths that cannot converge: partial results, messages, exceptions, logs, CLI status.

* A straight two-bar column (bars L = 10 mm, k_e = 100 N/mm, hinge k = 50 N·mm/rad)
  pinned at one end and pushed along its axis at the other: its discrete Euler load
  is reached at u_cr = 4k/(L k_e) = 0.2 mm, and at u = 2L = 20 mm both bars have
  zero length (the straight branch passes through a singular state). Pushed to
  25 mm in 2.5 mm steps, the states up to 17.5 mm converge and the solver must stop
  just below 20 mm, saying where and why.
* Absurd stiffnesses (k_e / k_r = 10¹²): Newton cannot meet the tolerance on the
  very first step; the partial result is empty.
* Soft pins in shear (2×2 cells, k_e = 40, k_r1 = 3, k_r2 = 100): a limit point
  near u = 13 mm; ``bipanto simulate`` prints the partial result, says INCOMPLETE
  and exits 1.

``on_failure="return"`` gives ``complete=False`` with a RuntimeWarning; the
default raises :class:`ConvergenceError` carrying the same partial result. Step
cuts are logged at INFO on ``bipanto.solver.newton``.
"""

from __future__ import annotations

import json
import logging
import re
from pathlib import Path

import numpy as np
import pytest

import bipanto
from bipanto.cli import main
from bipanto.constraints import Fixed, Prescribed
from bipanto.elements import compiled
from bipanto.experiments import Experiment, build
from bipanto.lattice import chain
from bipanto.solver import ConvergenceError, NewtonOptions

LOGGER = "bipanto.solver.newton"
L, K_E, K_R = 10.0, 100.0, 50.0
COLUMN_PATH = np.linspace(2.5, 25.0, 10)
SOFT_PINS = {"k_e": 40.0, "k_r1": 3.0, "k_r2": 100.0}


def _column():
    net = chain(2, length=L)
    exp = Experiment("column", net, (Fixed("first"), Prescribed("last", direction=(-1.0, 0.0))))
    model = bipanto.SpringModel(
        net, {"k_e": K_E, "k_r": K_R}, family_parameters={"bar": "k_e", "bend": "k_r"}
    )
    return exp, model


@pytest.fixture
def numpy_kernels(monkeypatch):
    """The numpy element kernels (the compiled ones raise on zero-length bars, see below)."""
    monkeypatch.setattr(compiled, "AVAILABLE", False)


def _cuts(caplog) -> list[logging.LogRecord]:
    return [r for r in caplog.records if r.name == LOGGER and "step cut at u =" in r.message]


def test_column_far_past_euler_returns_what_converged(numpy_kernels, caplog) -> None:
    exp, model = _column()
    assert 4 * K_R / (L * K_E) == pytest.approx(0.2)  # u_cr: every state is far beyond it
    caplog.set_level(logging.INFO, logger=LOGGER)
    with pytest.warns(RuntimeWarning, match="failed to converge"):
        res = bipanto.simulate(
            exp, model.params, COLUMN_PATH, NewtonOptions(on_failure="return"), model=model
        )
    assert res.complete is False and res.n_steps == 7
    np.testing.assert_allclose(res.displacement, COLUMN_PATH[:7])
    assert res.positions.shape == (7, 3, 2) and np.all(np.isfinite(res.force))
    # straight branch: the middle node sits half way, the bars are shortened by u/2
    np.testing.assert_allclose(res.positions[:, 1, 0], L - COLUMN_PATH[:7] / 2, atol=1e-8)
    msg = res.message
    assert msg.startswith("column: Newton failed to converge beyond u = 19.99"), msg
    assert "attempted u = 20 mm" in msg and "after 10 step cuts" in msg
    # why: zero-length bars give NaN forces, or (guessed a hair off the singular state)
    # forces of ~1e18 N that the load-level guard rejects
    assert "residual nan" in msg or re.search(r"load level [\d.]+e\+1\d N", msg), msg
    cuts = _cuts(caplog)
    assert len(cuts) >= 10 and all(r.levelname == "INFO" for r in cuts)
    assert "u = 20 mm" in cuts[0].message  # the first cut is at the singular state


def test_column_default_raises_with_the_partial_result(numpy_kernels) -> None:
    exp, model = _column()
    with pytest.raises(ConvergenceError, match="failed to converge beyond u = 19.99") as info:
        bipanto.simulate(exp, model.params, COLUMN_PATH, model=model)
    err = info.value
    assert 17.5 < err.displacement < 20.0 and err.attempted == pytest.approx(20.0)
    assert not np.isfinite(err.residual) or re.search(r"load level [\d.]+e\+1\d N", str(err))
    assert err.result is not None and err.result.complete is False
    np.testing.assert_allclose(err.result.displacement, COLUMN_PATH[:7])


@pytest.mark.skipif(not compiled.AVAILABLE, reason="numba not installed")
def test_column_with_compiled_kernels_fails_the_same_way() -> None:
    """Compiled kernels use numba's error_model='numpy': a zero bar length gives
    non-finite values, which the solver turns into step cuts and a clear failure."""
    exp, model = _column()
    res = bipanto.simulate(
        exp, model.params, COLUMN_PATH, NewtonOptions(on_failure="return"), model=model
    )
    assert res.complete is False and res.n_steps == 7


@pytest.mark.parametrize(
    "params", [{"k_e": 1e6, "k_r1": 1e-6, "k_r2": 1e-6}, {"k_e": 1e-9, "k_r1": 1e-9, "k_r2": 1e9}]
)
def test_absurd_parameters_fail_on_the_first_step(params, caplog) -> None:
    exp = build("T", "extension", 2, 2)
    u = np.linspace(2.0, 20.0, 10)
    caplog.set_level(logging.INFO, logger=LOGGER)
    with pytest.warns(RuntimeWarning):
        res = bipanto.simulate(exp, params, u, NewtonOptions(on_failure="return"))
    assert res.complete is False and res.n_steps == 0 and res.force.shape == (0,)
    assert "T: Newton failed to converge beyond u = 0 mm" in res.message
    assert "residual" in res.message and "load level" in res.message
    assert len(_cuts(caplog)) == 11  # max_cuts = 10, then the 11th ends the path
    with pytest.raises(ConvergenceError) as info:
        bipanto.simulate(exp, params, u)
    assert info.value.result.n_steps == 0 and info.value.displacement == 0.0


def test_limit_point_in_shear_with_soft_pins() -> None:
    exp = build("A2", "shear", 2, 2, reinforced=True)
    u = 15.0 * np.arange(1, 21) / 20
    with pytest.raises(ConvergenceError) as info:
        bipanto.simulate(exp, SOFT_PINS, u)
    err = info.value
    part = err.result
    assert 0 < part.n_steps < 20 and part.displacement[-1] <= err.displacement < err.attempted
    assert "smallest tangent eigenvalue" in str(err) or "unstable" in str(err)
    with pytest.warns(RuntimeWarning):
        ret = bipanto.simulate(exp, SOFT_PINS, u, NewtonOptions(on_failure="return"))
    np.testing.assert_array_equal(ret.force, part.force)  # the same partial result
    assert ret.message == str(err)


def test_cli_simulate_prints_the_partial_result_and_exits_1(tmp_path: Path, capsys) -> None:
    out = tmp_path / "sim"
    rc = main(
        [
            "simulate",
            "A2",
            "--rows",
            "2",
            "--cols",
            "2",
            "--k-e",
            "40",
            "--k-r1",
            "3",
            "--k-r2",
            "100",
            "--max-displacement",
            "15",
            "--steps",
            "20",
            "--out",
            str(out),
            "--no-plot",
            "--quiet",
        ]
    )
    cap = capsys.readouterr()
    assert rc == 1, cap.err
    assert "INCOMPLETE" in cap.out and "equilibria" in cap.out
    assert cap.err.count("\n") == 1 and cap.err.startswith("INCOMPLETE: A2: Newton failed")
    d = json.loads((out / "result.json").read_text())
    assert d["complete"] is False and 0 < d["steps"] < 20 and d["message"] in cap.err
    rows = (out / "force.csv").read_text().splitlines()
    assert rows[0] == "displacement_mm,force_N" and len(rows) == 1 + d["steps"]


def test_step_cuts_and_branch_guard_are_logged(caplog) -> None:
    exp = build("T", "extension", 2, 2)
    p = {"k_e": 12.0, "k_r1": 18.0, "k_r2": 30.0}
    caplog.set_level(logging.INFO, logger=LOGGER)
    res = bipanto.simulate(exp, p, [12.0], NewtonOptions(max_iter=4, predictor="none"))
    assert res.complete and res.cuts[0] > 0
    assert len(_cuts(caplog)) == int(res.cuts.sum())  # one record per cut
    caplog.clear()
    res = bipanto.simulate(
        exp, p, np.linspace(2.0, 12.0, 6), NewtonOptions(max_correction=1e-9, max_cuts=3)
    )
    guard = [r for r in caplog.records if "exceeds" in r.message and "predicted" in r.message]
    assert res.complete and len(guard) > 0 and len(_cuts(caplog)) == int(res.cuts.sum())
