"""Parameter / Parameters validation and the optimiser's coordinates."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bipanto.identification.parameters import Parameter, Parameters
from bipanto.modelspec import BaseSpec

from ._data import ScaledSpec


def test_parameter_validation() -> None:
    with pytest.raises(ValueError, match="outside its bounds"):
        Parameter("k_e", 5.0, 10.0, 20.0)
    with pytest.raises(ValueError, match="must be a number"):
        Parameter("k_e", float("nan"))
    with pytest.raises(ValueError, match="must be a number"):
        Parameter("k_e", True)
    with pytest.raises(ValueError, match="finite"):
        Parameter("k_e", math.inf, 0, math.inf)
    with pytest.raises(ValueError, match="log space needs min >= 0"):
        Parameter("c", 1.0, -1.0, 2.0, log=True)
    with pytest.raises(ValueError, match="non-empty"):
        Parameter("", 1.0)


def test_log_and_linear_coordinates() -> None:
    p = Parameter("k_e", 20.0, 1.0, 100.0)
    assert p.log and p.to_internal() == pytest.approx(math.log(20.0))
    assert p.from_internal(math.log(7.0)) == pytest.approx(7.0)
    assert p.from_internal(math.log(1000.0)) == 100.0  # clipped into the bounds
    assert p.internal_bounds() == (0.0, pytest.approx(math.log(100.0)))
    assert p.derivative_factor(7.0) == 7.0
    q = Parameter("offset", -0.5, -2.0, 2.0)
    assert not q.log and q.to_internal() == -0.5 and q.derivative_factor(1.0) == 1.0


def test_parameters_for_spec_defaults_and_errors() -> None:
    ps = Parameters.for_spec(BaseSpec(), {"k_e": 15.0}, fixed=("k_r2",))
    assert ps.values == {"k_e": 15.0, "k_r1": 10.0, "k_r2": 50.0}  # paper start for the rest
    assert ps.varying == ["k_e", "k_r1"]
    theta = ps.to_internal()
    np.testing.assert_allclose(theta, np.log([15.0, 10.0]))
    vals = ps.from_internal(np.log([3.0, 4.0]))
    assert vals == {"k_e": pytest.approx(3.0), "k_r1": pytest.approx(4.0), "k_r2": 50.0}
    with pytest.raises(ValueError, match="unknown parameter.*k_x"):
        Parameters.for_spec(BaseSpec(), {"k_x": 1.0})
    with pytest.raises(ValueError, match="duplicate"):
        Parameters([Parameter("a", 1.0), Parameter("a", 2.0)])
    with pytest.raises(KeyError, match="no parameter 'zz'"):
        ps["zz"]


def test_extras_take_the_spec_defaults() -> None:
    ps = Parameters.for_spec(ScaledSpec())
    assert list(ps) == ["k_e", "k_r1", "k_r2", "scale"]
    s = ps["scale"]
    assert (s.value, s.min, s.max) == (1.0, 0.5, 2.0)
