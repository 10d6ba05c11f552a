"""Crossing bars and minimum gaps in a deformed state (for diagnosis).

:func:`crossings` answers, for one state: which bar pairs cross each other
(interiors intersect), and which pair is closest with what centre-line gap.
Bars sharing a node are never compared (they meet at a pin); the touch rule
(:class:`~bipanto.physics.contact.ContactSettings`) may restrict the pairs
further, e.g. to bars of one print layer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..lattice.network import SpringNetwork
from .contact import ContactSettings, PairRule
from .geometry import candidate_pairs, segment_distance, segments_intersect


@dataclass(frozen=True)
class CrossingReport:
    """Crossings and gaps of one state.

    Attributes
    ----------
    pairs : (k, 2) int
        Bar index pairs that cross (``i < j``).
    min_gap : float
        Smallest centre-line distance among the compared pairs that do not
        cross, mm (``inf`` if none is within ``reach``).
    min_gap_pair : (2,) int
        Bars attaining ``min_gap`` (``(-1, -1)`` if none).
    n_compared : int
        Number of bar pairs within ``reach`` that were compared.
    """

    pairs: np.ndarray
    min_gap: float
    min_gap_pair: np.ndarray
    n_compared: int

    @property
    def n_crossing(self) -> int:
        """Number of crossing bar pairs."""
        return int(self.pairs.shape[0])


def crossings(
    network: SpringNetwork,
    positions: np.ndarray,
    settings: ContactSettings | None = None,
    reach: float = 5.0,
) -> CrossingReport:
    """Crossing bar pairs and the minimum gap of a state.

    Parameters
    ----------
    network
        The specimen.
    positions
        Node positions ``(n_nodes, 2)``, mm (extra trailing nodes, e.g. of an
        augmented clamp model, are ignored).
    settings
        Touch rule (default: all pairs not sharing a node).
    reach
        Pairs farther apart than this are not compared, mm.

    Returns
    -------
    CrossingReport
    """
    x = np.asarray(positions, dtype=float)
    if x.ndim != 2 or x.shape[1] != 2 or x.shape[0] < network.n_nodes:
        raise ValueError(f"positions must have shape ({network.n_nodes}, 2), got {x.shape}")
    x = x[: network.n_nodes]
    rule = PairRule.build(network, settings or ContactSettings())
    bars = network.bars
    pairs = candidate_pairs(x, bars, reach)
    pairs = pairs[rule.allowed(pairs)]
    i, j = pairs[:, 0], pairs[:, 1]
    cross = segments_intersect(x[bars[i, 0]], x[bars[i, 1]], x[bars[j, 0]], x[bars[j, 1]])
    rest = pairs[~cross]
    gap, gap_pair = np.inf, np.array([-1, -1])
    if len(rest):
        d = segment_distance(x, bars, rest[:, 0], rest[:, 1])
        k = int(np.argmin(d))
        if d[k] <= reach:
            gap, gap_pair = float(d[k]), rest[k].copy()
    return CrossingReport(pairs[cross].copy(), gap, gap_pair, int(len(pairs)))
