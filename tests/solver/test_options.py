"""NewtonOptions validation: every bad value raises ValueError naming the option."""

from __future__ import annotations

import dataclasses

import pytest

from bipanto import NewtonOptions


def test_defaults_are_valid():
    o = NewtonOptions()
    assert o.rtol > 0 and o.max_iter >= 1 and o.on_failure == "raise"
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.rtol = 1.0  # type: ignore[misc]


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"rtol": -1e-8}, r"NewtonOptions\.rtol must be a finite number >= 0"),
        ({"rtol": float("nan")}, r"NewtonOptions\.rtol"),
        ({"atol": float("inf")}, r"NewtonOptions\.atol"),
        ({"ctol": "1e-8"}, r"NewtonOptions\.ctol"),
        ({"max_iter": 0}, r"NewtonOptions\.max_iter must be >= 1"),
        ({"max_iter": 2.5}, r"NewtonOptions\.max_iter must be an integer"),
        ({"max_iter": -3}, r"NewtonOptions\.max_iter"),
        ({"max_backtracks": -1}, r"NewtonOptions\.max_backtracks"),
        ({"max_cuts": 1.0}, r"NewtonOptions\.max_cuts"),
        ({"predictor": "linear"}, r"NewtonOptions\.predictor must be one of"),
        ({"on_failure": "ignore"}, r"NewtonOptions\.on_failure must be one of"),
        ({"linear_solver": "umfpack"}, r"NewtonOptions\.linear_solver must be one of"),
    ],
)
def test_bad_values(kw, match):
    with pytest.raises(ValueError, match=match):
        NewtonOptions(**kw)


@pytest.mark.parametrize(
    "kw",
    [
        {"rtol": 0.0, "atol": 0.0},
        {"max_cuts": 0},
        {"max_backtracks": 0},
        {"predictor": "quadratic"},
        {"predictor": "tangent"},
        {"predictor": "secant"},
        {"predictor": "none"},
        {"on_failure": "return"},
        {"linear_solver": "auto"},
        {"linear_solver": "splu"},
        {"linear_solver": "cholmod"},
        {"stability": True},
        {"line_search": False},
    ],
)
def test_good_values(kw):
    o = NewtonOptions(**kw)
    for k, v in kw.items():
        assert getattr(o, k) == v
