"""Grip slack and load-cell offset of a test (``bipanto.physics.instrument``).

References: the module's definition G(u) = F_sim(u - u_slack) + f_offset
(u > u_slack), f_offset in the toe; on an analytic record F = a v + b v³
(dF/da = v, dF/db = v³) every derivative is compared with central differences
of the response and with the analytic slope a + 3 b v² + (T/3) sech²(v/3) (a term
that no cubic spline reproduces exactly, for F = a v + b v³ + T tanh(v/3)); on a simulated record
the response at the path's own displacements is the simulated force exactly,
and ∂G/∂u_slack matches central differences of re-simulated paths (the spline
slope against the true path slope).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from bipanto import PAPER_PARAMS, simulate
from bipanto.experiments import build
from bipanto.experiments.presets import EPS
from bipanto.physics import Instrument, InstrumentError
from tests._helpers import assert_close

A, B, T = 1.7, 0.004, 0.8


def _force(v, a=A, b=B):
    return a * v + b * v**3 + T * np.tanh(v / 3)


def _slope(v):
    return A + 3 * B * v**2 + T / 3 / np.cosh(v / 3) ** 2


def _record(a=A, b=B, v=None):
    v = np.linspace(0.25, 20.0, 80) if v is None else v
    return SimpleNamespace(
        displacement=v, force=_force(v, a, b), force_sensitivity={"a": v, "b": v**3}
    )


U = np.linspace(0.0, 18.0, 37)


def test_toe_and_engaged_force_on_an_analytic_record():
    inst = Instrument(u_slack=1.3, f_offset=-0.07)
    g = inst.response(U, _record())
    toe = U <= 1.3
    np.testing.assert_array_equal(g.engaged, ~toe)
    np.testing.assert_array_equal(g.force[toe], -0.07)
    v = U[~toe] - 1.3
    assert_close(g.force[~toe], _force(v) - 0.07, rtol=1e-6, what="engaged force")
    assert_close(g.slope[~toe], _slope(v), rtol=1e-4, what="spline slope")
    np.testing.assert_array_equal(g.force_u_slack[toe], 0.0)
    np.testing.assert_array_equal(g.force_f_offset, 1.0)
    assert set(g.sensitivities()) == {"a", "b", "u_slack", "f_offset"}


@pytest.mark.parametrize("u_slack", [0.0, 0.9, 2.45])
def test_derivatives_match_central_differences(u_slack):
    f_off, h = 0.03, 1e-6
    g = Instrument(u_slack, f_off).response(U, _record())
    away = np.abs(U - u_slack) > 1e-3  # the toe's kink
    for name, fd in (
        (
            "u_slack",
            (
                Instrument(u_slack + h, f_off).response(U, _record()).force
                - Instrument(max(u_slack - h, 0.0), f_off).response(U, _record()).force
            )
            / (h + min(h, u_slack)),
        ),
        (
            "f_offset",
            (
                Instrument(u_slack, f_off + h).response(U, _record()).force
                - Instrument(u_slack, f_off - h).response(U, _record()).force
            )
            / (2 * h),
        ),
        (
            "a",
            (
                Instrument(u_slack, f_off).response(U, _record(a=A + h)).force
                - Instrument(u_slack, f_off).response(U, _record(a=A - h)).force
            )
            / (2 * h),
        ),
        (
            "b",
            (
                Instrument(u_slack, f_off).response(U, _record(b=B + h)).force
                - Instrument(u_slack, f_off).response(U, _record(b=B - h)).force
            )
            / (2 * h),
        ),
    ):
        got = g.sensitivities()[name]
        assert_close(got[away], fd[away], rtol=1e-6, atol_frac=1e-7, what=name)


def test_simulated_record_exact_at_its_nodes_and_slack_derivative():
    exp = build("X", "extension", 3, 3, EPS, math.pi / 6, False)
    u = np.linspace(0.0, 12.0, 41)

    def resp(inst, sens=False):
        path = simulate(exp, PAPER_PARAMS, inst.simulation_path(u), sensitivities=sens)
        return inst.response(u, path), path

    inst = Instrument(u_slack=0.8, f_offset=0.02)
    g, path = resp(inst, sens=True)
    on = g.engaged
    np.testing.assert_allclose(g.force[on] - 0.02, path.force, rtol=1e-12, atol=1e-12)
    for p in ("k_e", "k_r1", "k_r2"):
        np.testing.assert_allclose(g.force_params[p][on], path.force_sensitivity[p], rtol=1e-12)
    h = 1e-3
    fd = (resp(Instrument(0.8 + h, 0.02))[0].force - resp(Instrument(0.8 - h, 0.02))[0].force) / (
        2 * h
    )
    away = np.abs(u - 0.8) > 2 * h
    assert_close(g.force_u_slack[away], fd[away], rtol=5e-3, atol_frac=2e-3, what="dG/du_slack")


def test_bad_input_is_named():
    with pytest.raises(InstrumentError, match="u_slack must be >= 0"):
        Instrument(u_slack=-0.1)
    with pytest.raises(InstrumentError, match="f_offset must be a finite"):
        Instrument(f_offset=float("nan"))
    with pytest.raises(InstrumentError, match="reaches"):
        Instrument(0.5).response([0.0, 30.0], _record())
    with pytest.raises(InstrumentError, match="nothing to simulate"):
        Instrument(5.0).simulation_path([1.0, 4.0])
    with pytest.raises(InstrumentError, match="increase"):
        Instrument().response([1.0], SimpleNamespace(displacement=[0.0, 1.0], force=[0.0, 1.0]))
    assert Instrument.from_params({"u_slack": 0.4}) == Instrument(0.4, 0.0)


def test_exact_path_slope_is_used_when_the_record_carries_it():
    """With extras["force_slope"], the slope at the record's nodes is that exact slope."""
    v = np.linspace(0.5, 20.0, 12)  # coarse: the plain spline slope would be off
    rec = _record(v=v)
    rec.extras = {"force_slope": _slope(v)}
    inst = Instrument(u_slack=0.5)
    g = inst.response(v + 0.5, rec)
    np.testing.assert_allclose(g.force, rec.force, rtol=1e-13)
    np.testing.assert_allclose(g.slope, _slope(v), rtol=1e-13)
    plain = inst.response(v + 0.5, _record(v=v))
    assert np.abs(plain.slope / g.slope - 1).max() > 1e-4
    rec.extras = {"force_slope": np.ones(3)}
    with pytest.raises(InstrumentError, match="force_slope"):
        inst.response(v, rec)


def _slack_offset_set():
    """A1 of ``data/openworld-slack-offset`` (generated with a smooth toe of its own,
    scripts/make_openworld.py — not this module's kinked map)."""
    from pathlib import Path

    from bipanto.experiments.recordings import load_dataset
    from bipanto.identification.stats import estimate_noise

    root = Path(__file__).resolve().parents[2] / "data" / "openworld-slack-offset"
    ds = load_dataset(root).subset(["A1"])
    return ds, {r.name: estimate_noise(*r.loading_curve()) for r in ds}


@pytest.mark.parametrize("kind", ["dense", "paper"])
def test_instrument_spec_jacobian_matches_central_differences(kind):
    from bipanto.identification.cost import CostSettings, DenseSettings
    from bipanto.identification.evaluator import Evaluator
    from bipanto.modelspec import BaseSpec
    from bipanto.physics.instrument import InstrumentSpec

    ds, sigma = _slack_offset_set()
    spec = InstrumentSpec(BaseSpec(), ("A1",))
    assert spec.parameters[3:] == ("u_slack[A1]", "f_offset[A1]")
    settings = DenseSettings(sigma, 40) if kind == "dense" else CostSettings()
    ev = Evaluator(ds, spec, settings)
    p = {**PAPER_PARAMS, "u_slack[A1]": 0.9, "f_offset[A1]": 0.12}
    e = ev.evaluate(p, list(p))
    # the instrument is mapped, never solved: one solve (with sensitivities) per test
    assert ev.solves == 1
    J = e.matrix(list(p))
    for i, n in enumerate(p):
        h = 1e-6 * max(abs(p[n]), 1.0)
        fd = ev.evaluate({**p, n: p[n] + h}).vector() - ev.evaluate({**p, n: p[n] - h}).vector()
        assert_close(J[:, i], fd / (2 * h), rtol=1e-4, atol_frac=1e-5, what=n)
    # G = F_sim(u - 0.9) + 0.12: the offset column is 1/σ (dense) or constant (paper)
    col = J[:, list(p).index("f_offset[A1]")]
    assert np.ptp(col) < 1e-12 * abs(col).max() if kind == "dense" else col.any()


def test_instrument_spec_reduces_to_the_physics_at_zero():
    from bipanto.identification.cost import DenseSettings
    from bipanto.identification.evaluator import Evaluator
    from bipanto.modelspec import BaseSpec
    from bipanto.physics.instrument import InstrumentSpec

    ds, sigma = _slack_offset_set()
    zero = {**PAPER_PARAMS, "u_slack[A1]": 0.0, "f_offset[A1]": 0.0}
    a = Evaluator(ds, InstrumentSpec(BaseSpec(), ("A1",)), DenseSettings(sigma, 40)).evaluate(zero)
    b = Evaluator(ds, BaseSpec(), DenseSettings(sigma, 40)).evaluate(PAPER_PARAMS)
    assert_close(a.vector(), b.vector(), rtol=1e-12, atol_frac=1e-12)
    # a negative fitted slack is clipped (the toe cannot be negative)
    neg = InstrumentSpec(BaseSpec(), ("A1",)).instrument("A1", {"u_slack[A1]": -0.01})
    assert neg.u_slack == 0.0
    with pytest.raises(InstrumentError, match="unknown instrument kind"):
        InstrumentSpec(BaseSpec(), ("A1",), ("backlash",))
