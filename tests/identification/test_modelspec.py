"""Identification goes through a ModelSpec: extra parameters are fitted like the base ones."""

from __future__ import annotations

from bipanto.experiments.recordings import DataSet
from bipanto.identification import Parameters, fit
from bipanto.synthetic import synthesize

from ._data import TINY, TRUTH, ScaledSpec, rel_err


def test_extra_parameter_without_sensitivities_is_fitted_by_finite_differences() -> None:
    spec = ScaledSpec()
    truth = {**TRUTH, "scale": 1.1}
    ds = DataSet(
        tuple(
            synthesize(n, k, r, c, truth, u, reinforced=rf, n_samples=300, seed=i, spec=spec)
            for i, (n, k, r, c, rf, u) in enumerate(TINY)
        )
    )
    # the force is homogeneous of degree 1 in (k_e, k_r1, k_r2, ·scale): hold k_e
    res = fit(ds, "least-squares", Parameters.for_spec(spec, {"k_e": 12.0}, ("k_e",)), spec=spec)
    assert res.varied == ["k_r1", "k_r2", "scale"] and res.spec == "scaled"
    assert max(rel_err(res.values, truth).values()) < 1e-4, res.values
    assert res.solves > res.evaluations * len(ds)  # the FD solves for 'scale' happened
