"""Cheap screening: does the baseline residual look like a candidate's signature?

Before refitting anything, each candidate's *signature* ``g(u)`` — how its
physics would change the simulated force at the baseline fit — is compared
with the baseline residual ``r`` (whitened, over every sample):

* nested candidates (a law coefficient with null ``c = 0``): ``g = dF/dc`` at
  ``c = 0`` from the solver's sensitivities — for ``nonlinear_extension`` the
  work of the bars' cubic stretch, for ``nonlinear_rotation`` of the hinges';
* ``clamp_compliance``: ``dF/dC`` at compliance ``C = 1/k_clamp = 0``, which
  is ``−F dF/du`` (the machine displacement ``u = v + C F`` shifts the curve
  by ``C F``);
* ``self_contact`` (not nested: any contact stops bars passing through each
  other): ``g = F_contact − F_baseline`` at the candidate's start, with the
  contact distance started at the baseline's bar gap where the residual sets in.

The score statistic is the ``χ²`` reduction of adding ``β g`` to the
linearised baseline (base Jacobian ``J`` projected out):
``S = (g⊥·r⊥)²/(g⊥·g⊥) ~ χ²(1)`` under the baseline (Rao's score test).
``β`` is the implied extra parameter (``c``, ``C``, or the fraction of the start's
contact effect). Nested refits start at the null (the baseline optimum itself);
the clamp refit starts at the implied ``k_clamp = 1/β`` when that is plausible.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from scipy import stats
from scipy.interpolate import CubicSpline

from ..experiments.recordings import DataSet
from ..identification.executors import Executor
from ..identification.parameters import Parameters
from ..modelspec import BASE_PARAMETERS, ModelSpec
from ..physics import start_parameters
from ..physics.spec_base import PhysicsSpec
from .dense import DenseEval, evaluate
from .result import Mismatch, Screening
from .selection import NULLS

SCREEN_STEPS = 50
#: implied clamp stiffnesses (N/mm) taken as a refit start; outside, the signature
#: is aliasing something else and the refit starts near the null, at the upper value
PLAUSIBLE_CLAMP = (3.0, 1000.0)


def score(r: np.ndarray, J: np.ndarray, g: np.ndarray) -> tuple[float, float, float]:
    """``(S, β, ρ)`` of signature ``g`` against residual ``r`` with ``J`` projected out."""
    Q, _ = np.linalg.qr(J) if J.size else (np.zeros((r.size, 0)), None)
    gp = g - Q @ (Q.T @ g)
    rp = r - Q @ (Q.T @ r)
    gg = float(gp @ gp)
    if not (gg > 0 and np.isfinite(gg)):
        return 0.0, 0.0, 0.0
    gr = float(gp @ rp)
    rho = -gr / math.sqrt(gg * max(float(rp @ rp), 1e-300))
    return gr * gr / gg, -gr / gg, rho


def contact_onset_gap(
    base: DenseEval, mismatches: Sequence[Mismatch]
) -> tuple[float | None, list[str]]:
    """Bar gap of the baseline where each experiment's residual sets in, and words.

    Returns the median gap (mm) over experiments with both an onset and a
    closing gap, and one sentence per experiment.
    """
    gaps, words = [], []
    for name, e in base.experiments.items():
        on = [m for m in mismatches if m.experiment == name and m.signal.startswith("onset")]
        if e.min_gap is None:
            continue
        cross = [f for f in e.flags if f.kind == "crossing"]
        xtxt = f"; bars cross from {cross[0].from_mm:.3g} mm" if cross else ""
        if not on:
            continue
        u0 = on[0].from_mm
        ok = np.isfinite(e.min_gap)
        gap = float(np.interp(u0, e.path[ok], e.min_gap[ok])) if ok.any() else math.inf
        if math.isfinite(gap):
            gaps.append(gap)
        words.append(
            f"{name}: residual sets in at {u0:.3g} mm where the closest bars are "
            f"{gap:.3g} mm apart{xtxt}"
        )
    return (float(np.median(gaps)) if gaps else None), words


def _clamp_signature(base: DenseEval) -> np.ndarray:
    """``−F dF/du`` at the recorded displacements (N²·mm⁻¹ per unit compliance)."""
    out = []
    for e in base.experiments.values():
        s = CubicSpline(np.r_[0.0, e.path], np.r_[0.0, e.path_force])
        out.append(-s(e.u) * s(e.u, 1) / e.sigma)
    return np.concatenate(out)


def screen(
    dataset: DataSet,
    base: DenseEval,
    parameters: Parameters,
    spec: ModelSpec,
    mismatches: Sequence[Mismatch],
    executor: Executor,
    sigma: Mapping[str, float],
    steps: int = SCREEN_STEPS,
) -> Screening:
    """Screening evidence of one candidate spec at the baseline fit ``base``."""
    name = getattr(spec, "name", type(spec).__name__)
    bev = base.evaluation
    r = bev.vector()
    J = bev.matrix(parameters.varying) * parameters.chain_factors(bev.params)[None, :]
    extras = [p for p in spec.parameters if p not in BASE_PARAMETERS]
    bp = {k: base.params[k] for k in BASE_PARAMETERS}
    start = (
        dict(start_parameters(spec, bp))
        if isinstance(spec, PhysicsSpec)
        else {**bp, **{k: v[0] for k, v in spec.extra_defaults.items()}}
    )
    evidence: list[str] = []
    nested = [p for p in extras if NULLS.get(p, ("", 0))[0] == "linear" and p not in ("t_c", "k_c")]
    implied: dict[str, float] = {}
    direction_ok = True
    if name == "clamp_compliance" or (extras == ["k_clamp"]):
        g, sig = _clamp_signature(base), "dF/dC at C = 1/k_clamp = 0 (= −F dF/du)"
        S, beta, rho = score(r, J, g)
        lo, hi = spec.extra_defaults["k_clamp"][1:]
        start["k_clamp"] = float(np.clip(PLAUSIBLE_CLAMP[1], lo, hi))  # near the null
        if beta > 0:
            implied["k_clamp"] = 1.0 / beta
            if max(lo, PLAUSIBLE_CLAMP[0]) <= 1.0 / beta <= min(hi, PLAUSIBLE_CLAMP[1]):
                start["k_clamp"] = 1.0 / beta
        else:
            direction_ok = False
            evidence.append("the residual pattern has the sign of a negative compliance")
    elif len(nested) == 1 and len(extras) == 1:
        p = nested[0]
        ev = evaluate(dataset, spec, {**start, p: 0.0}, sigma, executor, names=(p,), steps=steps)
        _raise_failed(ev)
        g = ev.evaluation.matrix((p,))[:, 0]
        sig = f"dF/d{p} at {p} = 0"
        S, beta, rho = score(r, J, g)
        implied[p] = beta
        start[p] = 0.0  # the null: the refit starts exactly at the baseline optimum
    else:
        if "t_c" in extras:  # the gap at the onset is evidence, not a start: a biased
            _, words = contact_onset_gap(base, mismatches)  # baseline moves the onset
            evidence += words
        ev = evaluate(dataset, spec, start, sigma, executor, steps=steps)
        _raise_failed(ev)
        g = np.concatenate(
            [
                (e.simulated - b.simulated) / e.sigma
                for e, b in zip(ev.experiments.values(), base.experiments.values())
            ]
        )
        sig = "F(candidate at its start) − F(baseline)"
        S, beta, rho = score(r, J, g)
        implied["effect_fraction"] = beta
        if beta <= 0 and "k_c" in extras:
            direction_ok = False
            evidence.append("the residual asks for less force where contact would add force")
    p_value = float(stats.chi2.sf(S, 1))
    return Screening(
        name, sig, float(S), p_value, float(rho), implied, start, evidence, direction_ok
    )


def _raise_failed(ev: DenseEval) -> None:
    if not ev.ok:
        raise RuntimeError(
            "; ".join(f"{k}: {v}" for k, v in ev.failures.items())
            or "the signature could not be computed"
        )
