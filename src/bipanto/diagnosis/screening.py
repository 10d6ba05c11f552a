"""Cheap screening: does the current residual look like a candidate's signature?

Before refitting anything, each candidate's *signature* ``g(u)`` — how its
physics would change the simulated force at the current fit (the baseline, or
the joint model of the forward selection so far) — is compared with the
current residual ``r`` (whitened, over every sample):

* nested candidates (a law coefficient with null ``c = 0``): ``g = dF/dc`` at
  ``c = 0`` from the solver's sensitivities — for ``nonlinear_extension`` the
  work of the bars' cubic stretch, for ``nonlinear_rotation`` of the hinges';
* ``clamp_compliance``: ``dF/dC`` at compliance ``C = 1/k_clamp = 0``, which
  is ``−F dF/du`` (the machine displacement ``u = v + C F`` shifts the curve
  by ``C F``);
* ``self_contact`` (not nested: any contact stops bars passing through each
  other): ``g = F_contact − F_baseline`` at the candidate's start, with the
  contact distance started at the baseline's bar gap where the residual sets in;
* ``slack`` and ``force_offset`` (one value per test): one column per
  experiment, ``−dF/du`` and ``1`` (``∂G/∂u_slack``, ``∂G/∂f_offset`` at 0).

The score statistic is the ``χ²`` reduction of adding ``β g`` to the
linearised baseline (base Jacobian ``J`` projected out):
``S = (g⊥·r⊥)²/(g⊥·g⊥) ~ χ²(1)`` under the current model (Rao's score test;
``χ²(q)`` for ``q`` columns).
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
from ..modelspec import ModelSpec
from .dense import DenseEval, evaluate
from .result import Mismatch, Screening
from .selection import NULLS

SCREEN_STEPS = 50
#: implied clamp stiffnesses (N/mm) taken as a refit start; outside, the signature
#: is aliasing something else and the refit starts near the null, at the upper value
PLAUSIBLE_CLAMP = (3.0, 1000.0)


def score(r: np.ndarray, J: np.ndarray, g: np.ndarray) -> tuple[float, np.ndarray, float]:
    """``(S, β, ρ)`` of signature column(s) ``g`` against ``r`` with ``J`` projected out.

    ``g`` is ``(n,)`` or ``(n, q)``; ``S = r⊥ᵀ G⊥ (G⊥ᵀG⊥)⁺ G⊥ᵀ r⊥ ~ χ²(q)``, ``β``
    the implied values ``(q,)`` and ``ρ`` the partial correlation of the fitted
    signature with the residual.
    """
    G = g.reshape(g.shape[0], -1)
    Q, _ = np.linalg.qr(J) if J.size else (np.zeros((r.size, 0)), None)
    gp, rp = G - Q @ (Q.T @ G), r - Q @ (Q.T @ r)
    if not (np.all(np.isfinite(gp)) and np.any(gp)):
        return 0.0, np.zeros(G.shape[1]), 0.0
    beta = -np.linalg.lstsq(gp, rp, rcond=None)[0]
    fit = -gp @ beta
    S = float(fit @ fit)
    rho = math.sqrt(S / max(float(rp @ rp), 1e-300)) * (np.sign(beta[0]) if beta.size == 1 else 1)
    return S, beta, float(rho)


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


def _path_slope(e) -> tuple[np.ndarray, np.ndarray]:
    """``(F, dF/du)`` of the specimen's simulated path at the recorded displacements."""
    sp = CubicSpline(np.r_[0.0, e.path], np.r_[0.0, e.path_force])
    return sp(e.u), sp(e.u, 1)


def _per_experiment(base: DenseEval, column) -> np.ndarray:
    """One signature column per experiment, zero outside it ``(n, n_experiments)``."""
    cols = [
        np.concatenate(
            [column(e) / e.sigma if e is x else 0.0 * e.u for e in base.experiments.values()]
        )
        for x in base.experiments.values()
    ]
    return np.stack(cols, axis=1)


def screen(
    dataset: DataSet,
    base: DenseEval,
    parameters: Parameters,
    spec: ModelSpec,
    mismatches: Sequence[Mismatch],
    executor: Executor,
    sigma: Mapping[str, float],
    steps: int = SCREEN_STEPS,
    name: str | None = None,
) -> Screening:
    """Screening evidence for extending the current model ``base`` to ``spec``.

    ``base`` is the current model's dense evaluation (with its Jacobian over
    ``parameters.varying``); ``spec`` the current model plus one candidate,
    whose new parameters are the ones ``parameters`` lacks.
    """
    name = name or getattr(spec, "name", type(spec).__name__)
    bev = base.evaluation
    r = bev.vector()
    J = bev.matrix(parameters.varying) * parameters.chain_factors(bev.params)[None, :]
    new = [p for p in spec.parameters if p not in parameters]
    start = {**parameters.values, **{k: spec.extra_defaults[k][0] for k in new}}
    evidence: list[str] = []
    implied: dict[str, float] = {}
    direction_ok = True
    kinds = {p.split("[")[0] for p in new}
    if kinds <= {"u_slack", "f_offset"} and len(kinds) == 1:
        if kinds == {"u_slack"}:  # dG/du_slack at 0: minus the path's slope
            g, sig = _per_experiment(base, lambda e: -_path_slope(e)[1]), "dG/du_slack = −dF/du"
        else:
            g, sig = _per_experiment(base, lambda e: np.ones_like(e.u)), "dG/df_offset = 1"
        S, beta, rho = score(r, J, g)
        implied = {p: float(b) for p, b in zip(new, beta)}
        if kinds == {"u_slack"} and not np.any(beta > 0):
            direction_ok = False
            evidence.append("the residual asks for a negative slack in every test")
    elif new == ["k_clamp"]:
        g = np.concatenate(
            [-np.prod(_path_slope(e), axis=0) / e.sigma for e in base.experiments.values()]
        )
        sig = "dF/dC at C = 1/k_clamp = 0 (= −F dF/du)"
        S, beta, rho = score(r, J, g)
        lo, hi = spec.extra_defaults["k_clamp"][1:]
        start["k_clamp"] = float(np.clip(PLAUSIBLE_CLAMP[1], lo, hi))  # near the null
        if beta[0] > 0:
            implied["k_clamp"] = 1.0 / beta[0]
            if max(lo, PLAUSIBLE_CLAMP[0]) <= 1.0 / beta[0] <= min(hi, PLAUSIBLE_CLAMP[1]):
                start["k_clamp"] = 1.0 / beta[0]
        else:
            direction_ok = False
            evidence.append("the residual pattern has the sign of a negative compliance")
    elif len(new) == 1 and NULLS.get(new[0], ("", 1.0)) == ("linear", 0.0) and new[0] != "k_c":
        p = new[0]
        ev = evaluate(dataset, spec, {**start, p: 0.0}, sigma, executor, names=(p,), steps=steps)
        _raise_failed(ev)
        g, sig = ev.evaluation.matrix((p,))[:, 0], f"dF/d{p} at {p} = 0"
        S, beta, rho = score(r, J, g)
        implied[p] = float(beta[0])
        start[p] = 0.0  # the null: the refit starts exactly at the current optimum
    else:
        if "t_c" in new:  # the gap at the onset is evidence, not a start: a biased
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
        sig = "F(candidate at its start) − F(current)"
        S, beta, rho = score(r, J, g)
        implied["effect_fraction"] = float(beta[0])
        if beta[0] <= 0 and "k_c" in new:
            direction_ok = False
            evidence.append("the residual asks for less force where contact would add force")
    p_value = float(stats.chi2.sf(S, max(len(new), 1)))
    return Screening(
        name, sig, float(S), p_value, float(rho), implied, start, evidence, direction_ok
    )


def _raise_failed(ev: DenseEval) -> None:
    if not ev.ok:
        raise RuntimeError(
            "; ".join(f"{k}: {v}" for k, v in ev.failures.items())
            or "the signature could not be computed"
        )
