"""Unphysical simulated states along a load path, and where they begin.

A model can fit a force curve with states no specimen can take: bars passing
through each other, bars (centre lines) closer than their thickness, bars
stretched far beyond what the polymer carries, hinges folded back on
themselves. :func:`flag_states` checks every recorded state of a
:class:`~bipanto.solver.result.PathResult` and returns one :class:`StateFlag`
per kind of trouble, with the displacement at which it begins.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..elements.kinematics import bar_length, turn_angle
from ..lattice.network import SpringNetwork
from ..physics.contact import ContactSettings
from ..physics.crossings import crossings
from ..solver.result import PathResult
from .result import StateRecord

KINDS = ("crossing", "near_contact", "strain", "rotation")


@dataclass(frozen=True)
class StateFlag(StateRecord):
    """One kind of unphysical state along a path: a :class:`~.result.StateRecord` and its elements.

    Attributes
    ----------
    elements : numpy.ndarray
        Elements involved at the first flagged state (bar pairs ``(k, 2)``,
        bars or hinges).
    """

    elements: np.ndarray


@dataclass(frozen=True)
class StateMeasures:
    """Per-state extremes along a path, each ``(n_states,)``.

    Attributes
    ----------
    n_crossing : int, min_gap : mm, max_strain : dimensionless,
    max_fold : rad (largest of ``|φ|`` and ``|φ − φ0|`` over hinges)
    """

    n_crossing: np.ndarray
    min_gap: np.ndarray
    max_strain: np.ndarray
    max_fold: np.ndarray


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def _fold(network: SpringNetwork, x: np.ndarray) -> np.ndarray:
    phi = turn_angle(x[network.hinges])
    return np.maximum(np.abs(phi), np.abs(_wrap(phi - network.phi0)))


def state_measures(
    network: SpringNetwork,
    positions: np.ndarray,
    contact: ContactSettings | None = None,
    reach: float = 5.0,
) -> StateMeasures:
    """Crossings, minimum gap, largest strain and fold of each state.

    Parameters
    ----------
    network
        The specimen.
    positions
        Node positions ``(n_states, n_nodes, 2)``, mm (trailing extra nodes ignored).
    contact
        Touch rule for crossings and gaps (default: all pairs not sharing a node).
    reach
        Pairs farther apart are not compared for the gap, mm.
    """
    X = np.asarray(positions, dtype=float)[:, : network.n_nodes]
    n = X.shape[0]
    out = {k: np.zeros(n) for k in ("n_crossing", "min_gap", "max_strain", "max_fold")}
    for s in range(n):  # a few tens of states; each state is vectorised
        rep = crossings(network, X[s], contact, reach)
        out["n_crossing"][s] = rep.n_crossing
        out["min_gap"][s] = rep.min_gap
        out["max_strain"][s] = np.abs(bar_length(X[s][network.bars]) / network.l0 - 1.0).max()
        out["max_fold"][s] = _fold(network, X[s]).max() if len(network.hinges) else 0.0
    return StateMeasures(
        out["n_crossing"].astype(np.int64), out["min_gap"], out["max_strain"], out["max_fold"]
    )


def _span(u: np.ndarray, flag: np.ndarray) -> tuple[float, float, int] | None:
    idx = np.flatnonzero(flag)
    if idx.size == 0:
        return None
    return float(u[idx[0]]), float(u[idx[-1]]), int(idx[0])


def flag_states(
    network: SpringNetwork,
    result: PathResult,
    *,
    contact: ContactSettings | None = None,
    gap_tol: float = 0.05,
    strain_limit: float = 0.15,
    angle_margin: float = 0.35,
    reach: float = 5.0,
    measures: StateMeasures | None = None,
) -> list[StateFlag]:
    """Unphysical states along a path, one flag per kind found.

    Parameters
    ----------
    network
        The specimen the result belongs to.
    result
        A solved path (positions ``(n, n_nodes, 2)``).
    contact
        Touch rule: which bar pairs count for crossings and gaps (e.g. only
        same-layer pairs for a layered print).
    gap_tol
        Gap below which bars count as in contact, mm (typically the bar
        thickness for a model without contact; small for one with contact).
    strain_limit
        Largest admissible ``|l/l0 − 1|``.
    angle_margin
        Flag hinges whose ``|φ|`` or ``|φ − φ0|`` exceeds ``π − angle_margin``, rad.
    reach
        Broad-phase reach for the gap, mm.
    measures
        :func:`state_measures` of ``result`` if already computed (same
        ``contact`` and ``reach``).

    Returns
    -------
    list of StateFlag, ordered by the displacement at which they begin.
    """
    u = np.asarray(result.displacement, dtype=float)
    X = np.asarray(result.positions, dtype=float)[:, : network.n_nodes]
    m = measures if measures is not None else state_measures(network, X, contact, reach)
    name = result.experiment
    flags: list[StateFlag] = []
    span = _span(u, m.n_crossing > 0)
    if span:
        first = crossings(network, X[span[2]], contact, reach).pairs
        flags.append(
            StateFlag(
                name,
                "crossing",
                span[0],
                span[1],
                f"bars pass through each other: up to {m.n_crossing.max()} "
                f"crossing pairs, first at u = {span[0]:.4g} mm",
                float(m.n_crossing.max()),
                0.0,
                first,
            )
        )
    near = (m.min_gap < gap_tol) & (m.n_crossing == 0)
    span = _span(u, near | (m.n_crossing > 0))
    if span and near.any():
        pair = crossings(network, X[span[2]], contact, reach).min_gap_pair
        flags.append(
            StateFlag(
                name,
                "near_contact",
                span[0],
                span[1],
                f"centre-line gap {m.min_gap[near].min():.3g} mm < {gap_tol:g} mm",
                float(m.min_gap[near].min()),
                gap_tol,
                pair[None, :],
            )
        )
    span = _span(u, m.max_strain > strain_limit)
    if span:
        x = X[span[2]]
        bars = np.flatnonzero(np.abs(bar_length(x[network.bars]) / network.l0 - 1) > strain_limit)
        flags.append(
            StateFlag(
                name,
                "strain",
                span[0],
                span[1],
                f"bar strain up to {m.max_strain.max():.3g} > {strain_limit:g}",
                float(m.max_strain.max()),
                strain_limit,
                bars,
            )
        )
    limit = np.pi - angle_margin
    span = _span(u, m.max_fold > limit)
    if span:
        hinges = np.flatnonzero(_fold(network, X[span[2]]) > limit)
        flags.append(
            StateFlag(
                name,
                "rotation",
                span[0],
                span[1],
                f"hinge turned to {m.max_fold.max():.3g} rad, within "
                f"{angle_margin:g} rad of folding back",
                float(m.max_fold.max()),
                limit,
                hinges,
            )
        )
    return sorted(flags, key=lambda f: f.from_mm)


@dataclass(frozen=True)
class StateInspector:
    """Picklable state check run in the solve's worker (``Task.inspect``).

    Returns ``{"flags", "min_gap", "n_crossing"}`` along the path (NaN / −1
    beyond the last converged state); the near-contact gap is the touch
    rule's ``thickness`` (0.05 mm without one).
    """

    contact: ContactSettings | None = field(default=None)

    def __call__(self, experiment, result: PathResult, n_path: int) -> dict:
        net, n = experiment.network, result.n_steps
        m = state_measures(net, result.positions, self.contact)
        gap_tol = self.contact.thickness if self.contact else 0.05
        flags = flag_states(net, result, contact=self.contact, measures=m, gap_tol=gap_tol)
        gap, cross = np.full(n_path, np.nan), np.full(n_path, -1)
        gap[:n], cross[:n] = m.min_gap, m.n_crossing
        return {"flags": flags, "min_gap": gap, "n_crossing": cross}
