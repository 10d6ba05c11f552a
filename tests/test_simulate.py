"""The scripting entry point ``bipanto.simulate``: inputs, outputs, sensitivities.

Sensitivities dF/dp (implicit differentiation of the equilibrium) are compared with
central finite differences of whole path solves in each stiffness parameter.
"""

from __future__ import annotations

import numpy as np
import pytest

from bipanto import PAPER_PARAMS, NewtonOptions, SpringModel, simulate
from bipanto.elements import Polynomial
from bipanto.experiments import build

TIGHT = NewtonOptions(rtol=1e-11, atol=1e-11)


@pytest.fixture(scope="module")
def small():
    return build("small", "extension", 3, 3)


def test_outputs(small):
    u = np.linspace(1.0, 10.0, 4)
    res = simulate(small, PAPER_PARAMS, u)
    assert res.complete and res.n_steps == 4 and res.experiment == "small"
    np.testing.assert_allclose(res.displacement, u)
    assert res.positions.shape == (4, small.network.n_nodes, 2)
    assert res.rotations.shape == (4, 0)
    assert np.all(res.force > 0) and np.all(np.diff(res.force) > 0)
    assert np.all(res.energy > 0) and np.all(res.iterations >= 1)
    assert res.params == PAPER_PARAMS
    s = res.summary()
    assert s["steps"] == 4 and s["force_N"] == pytest.approx(res.force.tolist())
    assert "4 equilibria" in res.report()


def test_preset_name_equals_experiment_object():
    from bipanto import preset

    a = simulate("A1", PAPER_PARAMS, [5.0])
    b = simulate(preset("A1"), PAPER_PARAMS, [5.0])
    assert a.force[0] == pytest.approx(b.force[0], rel=1e-12)


@pytest.mark.parametrize("kind", ["extension", "point"])
def test_sensitivities_vs_fd(kind):
    """dF/dp and dx/dp from implicit differentiation vs central FD of whole solves
    (also with the pivoted rigid body of the point-force test)."""
    small = build("small", kind, 3, 3)
    u = [4.0, 8.0]
    res = simulate(small, PAPER_PARAMS, u, TIGHT, sensitivities=True)
    assert set(res.force_sensitivity) == {"k_e", "k_r1", "k_r2"}
    for p, v in PAPER_PARAMS.items():
        h = 1e-4 * v
        fp = simulate(small, {**PAPER_PARAMS, p: v + h}, u, TIGHT)
        fm = simulate(small, {**PAPER_PARAMS, p: v - h}, u, TIGHT)
        fd = (fp.force - fm.force) / (2 * h)
        np.testing.assert_allclose(res.force_sensitivity[p], fd, rtol=1e-5)
        dx = (fp.positions - fm.positions) / (2 * h)
        np.testing.assert_allclose(
            res.position_sensitivity[p], dx, rtol=1e-4, atol=1e-6 * np.abs(dx).max()
        )


def test_prepared_model(small):
    """A prepared model (here a nonlinear bar law) is used, with its params replaced."""
    model = SpringModel(
        small.network, {"k_e": 1.0, "k_r1": 1.0, "k_r2": 1.0}, laws={"bar": Polynomial(c2=5.0)}
    )
    lin = simulate(small, PAPER_PARAMS, [6.0])
    non = simulate(small, PAPER_PARAMS, [6.0], model=model)
    assert non.params == PAPER_PARAMS
    assert non.force[0] > lin.force[0]  # stiffening law
    other = build("other", "extension", 3, 3)
    with pytest.raises(ValueError, match="another network"):
        simulate(other, PAPER_PARAMS, [1.0], model=model)


@pytest.mark.parametrize(
    "params, match",
    [
        ({"k_e": 0.0, "k_r1": 1.0, "k_r2": 1.0}, r"params\['k_e'\] must be a positive"),
        ({"k_e": 1.0, "k_r1": -2.0, "k_r2": 1.0}, r"params\['k_r1'\] must be a positive"),
        ({"k_e": 1.0, "k_r1": 1.0, "k_r2": float("nan")}, r"params\['k_r2'\]"),
        ({"k_e": 1.0, "k_r1": 1.0}, r"missing 'k_r2'"),
    ],
)
def test_bad_params(small, params, match):
    with pytest.raises(ValueError, match=match):
        simulate(small, params, [1.0])


@pytest.mark.parametrize(
    "u, match",
    [
        ([1.0, float("nan")], r"displacements\[1\] is nan"),
        ([float("-inf")], r"displacements\[0\] is -inf"),
        ([1.0, 2.0, 1.5], "strictly monotone"),
        ([0.0, 1.0], "strictly monotone"),
    ],
)
def test_bad_displacements(small, u, match):
    with pytest.raises(ValueError, match=match):
        simulate(small, PAPER_PARAMS, u)


def test_bad_experiment():
    with pytest.raises(ValueError, match="unknown experiment preset 'Z9'"):
        simulate("Z9", PAPER_PARAMS, [1.0])
    with pytest.raises(TypeError, match="preset name or an Experiment"):
        simulate(42, PAPER_PARAMS, [1.0])


def test_progress_bar(small, capsys):
    """progress=True shows a tqdm bar named after the experiment on stderr; same result."""
    res = simulate(small, PAPER_PARAMS, [1.0, 2.0], progress=True)
    assert res.complete and res.n_steps == 2
    assert "small" in capsys.readouterr().err
