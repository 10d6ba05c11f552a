"""Self-contact of bars: a point–edge contact energy and crossing detection.

Model: every bar is a strip of thickness ``t`` around its centre line. For
each pair (node ``p``, bar ``[a, b]``) of bars that may touch, the energy is
``k_c g(d; t)`` with ``d`` the distance of ``p`` to the segment and ``g`` a
contact potential (:mod:`bipanto.physics.potentials`), zero for ``d ≥ t``.
Energy, force and exact tangent per active pair; the active pairs are found
anew on every call, so the term's elements change between calls — the model
assembles them through skfem ``COOData``. The broad phase is a Verlet list
(:meth:`PairRule.near`): the pairs that may touch within a skin beyond the
contact distance, found by a k-d tree on bar midpoints and reused while the
sheet deforms less than the skin.

Which bars may touch (:class:`ContactSettings`): bars sharing a node never
(they meet at a pin); optionally also bars joined by a third bar
(``exclude="adjacent"``); and a layer rule on ``network.bar_layer`` (the
fibre direction class 0..3 of the bi-pantographic generator), optionally
remapped to print layers with ``layers`` (e.g. ``(0, 0, 1, 1)``).

Newton safeguard: a state in which two bars that may touch cross each
other (or a contact distance reaches 0) is not admissible. The term then
returns ``inf`` energy and NaN forces on the crossing bars, which the path
solver's residual line search rejects (it halves the step) — a collision
check on the trial state in lieu of a CCD step limit.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp

from ..elements.springs import ElementValues
from ..lattice.network import SpringNetwork
from .geometry import (
    box_gaps,
    candidate_pairs,
    moved_apart_bound,
    point_edge_sq_distance,
    segments_intersect,
)
from .potentials import POTENTIALS, ContactSettingsError, contact_potential

TOUCH_RULES = ("all", "same_layer", "different_layer")
#: Verlet skin of the broad phase, as a fraction of the median bar length: larger
#: skins rebuild the list less often and prune more pairs on every call
SKIN_FRACTION = 0.5
EXCLUDE_RULES = ("shared_node", "adjacent")


@dataclass(frozen=True)
class ContactSettings:
    """Which bars may touch and how contact is penalised.

    Attributes
    ----------
    thickness
        Contact distance ``t`` (bar thickness), mm: centre lines closer than
        this are in contact.
    touch
        ``"all"``, ``"same_layer"`` or ``"different_layer"`` (on the layer of
        each bar, see ``layers``).
    layers
        Optional map from ``network.bar_layer`` class to print layer, e.g.
        ``(0, 0, 1, 1)`` puts direction classes 0, 1 on layer 0; ``None`` uses
        the classes themselves as layers.
    exclude
        ``"shared_node"`` (bars meeting at a node never touch) or
        ``"adjacent"`` (also bars joined by one other bar).
    potential
        ``"barrier"`` (infinite at ``d = 0``) or ``"penalty"`` (finite).
    reject_crossing
        Report crossing states as inadmissible (NaN forces) to the solver.
    parameter
        Name of the stiffness parameter ``k_c`` (N/mm).
    thickness_parameter
        If set, the thickness is read from this parameter (e.g. ``"t_c"``).
    """

    thickness: float = 1.0
    touch: str = "all"
    layers: tuple[int, ...] | None = None
    exclude: str = "shared_node"
    potential: str = "barrier"
    reject_crossing: bool = True
    parameter: str = "k_c"
    thickness_parameter: str | None = None

    def __post_init__(self) -> None:
        if not (np.isfinite(self.thickness) and self.thickness > 0):
            raise ContactSettingsError(f"thickness must be > 0 mm, got {self.thickness!r}")
        for name, value, allowed in (
            ("touch", self.touch, TOUCH_RULES),
            ("exclude", self.exclude, EXCLUDE_RULES),
            ("potential", self.potential, POTENTIALS),
        ):
            if value not in allowed:
                raise ContactSettingsError(f"{name} must be one of {allowed}, got {value!r}")
        if self.layers is not None:
            object.__setattr__(self, "layers", tuple(int(v) for v in self.layers))


def _bar_layers(network: SpringNetwork, settings: ContactSettings) -> np.ndarray:
    if network.bar_layer is None:
        if settings.touch != "all":
            raise ContactSettingsError(f"touch={settings.touch!r} needs network.bar_layer")
        return np.zeros(len(network.bars), dtype=np.int64)
    layer = network.bar_layer
    if settings.layers is not None:
        if layer.max(initial=0) >= len(settings.layers):
            raise ContactSettingsError(
                f"layers maps {len(settings.layers)} classes, bar_layer has {layer.max() + 1}"
            )
        layer = np.asarray(settings.layers, dtype=np.int64)[layer]
    return layer


def _adjacent_keys(bars: np.ndarray, n_nodes: int) -> np.ndarray:
    """Sorted keys ``i·m + j`` (i < j) of bar pairs within two bars of each other."""
    m = len(bars)
    B = sp.csr_matrix(
        (np.ones(2 * m), (np.repeat(np.arange(m), 2), bars.ravel())), shape=(m, n_nodes)
    )
    S = (B @ B.T).tocsr()
    S2 = (S @ S).tocoo()
    keep = S2.row < S2.col
    return np.unique(S2.row[keep].astype(np.int64) * m + S2.col[keep])


@dataclass(frozen=True)
class PairRule:
    """Precomputed touch rule of a network: which bar pairs may touch.

    Attributes
    ----------
    bars, layer, touch, adjacent
        Bar node ids ``(m, 2)``, print layer per bar ``(m,)``, the layer rule,
        sorted keys of excluded adjacent pairs (or None).
    skin
        Verlet skin of :meth:`near`, mm (≥ 0).
    """

    bars: np.ndarray
    layer: np.ndarray
    touch: str
    adjacent: np.ndarray | None
    skin: float = 0.0
    #: the Verlet list: (positions it was built at, reach it covers, allowed pairs, box gaps)
    _near: list = field(default_factory=list, init=False, repr=False, compare=False)

    @classmethod
    def build(cls, network: SpringNetwork, settings: ContactSettings) -> PairRule:
        """Touch rule of ``network`` under ``settings``."""
        adj = (
            _adjacent_keys(network.bars, network.n_nodes)
            if settings.exclude == "adjacent"
            else None
        )
        x = network.q0.reshape(-1, 2)
        length = np.hypot(*(x[network.bars[:, 1]] - x[network.bars[:, 0]]).T)
        skin = SKIN_FRACTION * float(np.median(length)) if len(length) else 0.0
        return cls(network.bars, _bar_layers(network, settings), settings.touch, adj, skin)

    def near(self, x: np.ndarray, reach: float) -> np.ndarray:
        """Bar pairs ``(k, 2)`` (``i < j``) that may touch and whose boxes come within ``reach``.

        A superset of the allowed pairs closer than ``reach`` (so the same
        point–edge pairs as :func:`~.geometry.candidate_pairs` filtered by
        :meth:`allowed`), found from a Verlet list: the allowed pairs within
        ``reach + skin`` with their box gaps, kept from the positions they were
        found at while no distance can have shrunk by more than the skin since
        (:func:`~.geometry.moved_apart_bound`). Only pairs whose gap then was
        within ``reach`` plus that bound are tested, so the cost follows the
        pairs near contact. The exact distance test is the caller's.

        Parameters
        ----------
        x
            Node positions ``(n_nodes, 2)``, mm.
        reach
            Distance of interest, mm (≥ 0).
        """
        if not np.all(np.isfinite(x)):  # no list from an inadmissible trial state
            pairs = candidate_pairs(x, self.bars, reach)
            return pairs[self.allowed(pairs)]
        entry = self._near[0] if self._near else None
        moved = (
            np.inf if entry is None or entry[0].shape != x.shape else moved_apart_bound(x, entry[0])
        )
        if entry is None or reach + moved > entry[1]:
            cover = reach + self.skin
            pairs = candidate_pairs(x, self.bars, cover)
            pairs = pairs[self.allowed(pairs)]
            entry = (np.array(x, dtype=float), cover, pairs, box_gaps(x, self.bars, pairs))
            self._near[:] = [entry]  # one assignment: threads see the old list or the new
            return entry[2][entry[3] <= reach]  # the gaps are those at x
        _, _, pairs, gaps = entry
        pairs = pairs[gaps <= reach + moved]
        return pairs[box_gaps(x, self.bars, pairs) <= reach]

    def allowed(self, pairs: np.ndarray) -> np.ndarray:
        """Boolean ``(k,)``: may the bar pairs ``(k, 2)`` (``i < j``) touch?"""
        b = self.bars
        i, j = pairs[:, 0], pairs[:, 1]
        share = (
            (b[i, 0] == b[j, 0])
            | (b[i, 0] == b[j, 1])
            | (b[i, 1] == b[j, 0])
            | (b[i, 1] == b[j, 1])
        )
        ok = ~share
        if self.adjacent is not None and len(self.adjacent):
            key = i * len(b) + j
            pos = np.minimum(np.searchsorted(self.adjacent, key), len(self.adjacent) - 1)
            ok &= self.adjacent[pos] != key
        if self.touch == "same_layer":
            ok &= self.layer[i] == self.layer[j]
        elif self.touch == "different_layer":
            ok &= self.layer[i] != self.layer[j]
        return ok


def point_edge_pairs(
    bars: np.ndarray, pairs: np.ndarray, x: np.ndarray | None = None, reach: float = np.inf
) -> np.ndarray:
    """Unique (node, bar) point–edge pairs ``(k, 2)`` of bar pairs ``(n, 2)``.

    Each bar pair contributes its four end-point/other-bar combinations; a
    node shared by several bars gives one pair per other bar, not several.
    With positions ``x`` ``(n_nodes, 2)``, only pairs closer than ``reach``
    (mm) are kept.
    """
    i, j = pairs[:, 0], pairs[:, 1]
    node = np.concatenate([bars[i, 0], bars[i, 1], bars[j, 0], bars[j, 1]])
    edge = np.concatenate([j, j, i, i])
    if x is not None and np.isfinite(reach):
        D, _, _ = point_edge_sq_distance(x[node], x[bars[edge, 0]], x[bars[edge, 1]], 0)
        near = D < reach * reach
        node, edge = node[near], edge[near]
    key = np.unique(node * len(bars) + edge)
    return np.stack([key // len(bars), key % len(bars)], axis=1)


def _invalid(dofs: np.ndarray, order: int) -> ElementValues:
    nd = dofs.shape[1]
    m = dofs.shape[0]
    tangent = np.full((m, nd, nd), np.nan) if order >= 2 else None
    return ElementValues(np.full(m, np.inf), np.full((m, nd), np.nan), tangent, dofs)


@dataclass(frozen=True, eq=False)
class ContactTerm:
    """Point–edge self-contact energy of a network's bars (an ``extra_terms`` entry).

    Parameters
    ----------
    rule
        Which bars may touch (:meth:`PairRule.build`).
    settings
        Contact settings.
    k
        Contact stiffness ``k_c``, N/mm (≥ 0).
    thickness
        Contact distance, mm (default ``settings.thickness``).
    """

    rule: PairRule
    settings: ContactSettings
    k: float
    thickness: float | None = None

    @classmethod
    def build(
        cls,
        network: SpringNetwork,
        settings: ContactSettings,
        params: Mapping[str, float] | None = None,
    ) -> ContactTerm:
        """A contact term on ``network`` with stiffness from ``params`` (default 1)."""
        return cls(PairRule.build(network, settings), settings, 1.0).with_params(params or {})

    @property
    def t(self) -> float:
        """Contact distance in use, mm."""
        return self.settings.thickness if self.thickness is None else self.thickness

    @property
    def parameter(self) -> str:
        """Name of the stiffness parameter."""
        return self.settings.parameter

    def with_params(self, params: Mapping[str, float]) -> ContactTerm:
        """A copy reading ``k_c`` (and the thickness, if a parameter) from ``params``."""
        s = self.settings
        k = float(params.get(s.parameter, self.k))
        t = self.thickness
        if s.thickness_parameter is not None and s.thickness_parameter in params:
            t = float(params[s.thickness_parameter])
        if not (np.isfinite(k) and k >= 0):
            raise ValueError(f"contact stiffness {s.parameter} must be >= 0 N/mm, got {k}")
        if t is not None and not (np.isfinite(t) and t > 0):
            raise ValueError(f"contact thickness must be > 0 mm, got {t}")
        return replace(self, k=k, thickness=t)

    def touching_pairs(self, x: np.ndarray) -> np.ndarray:
        """Bar pairs ``(k, 2)`` that may touch and are within reach of contact at ``x``."""
        return self.rule.near(x, self.t)

    def evaluate(self, q: np.ndarray, order: int = 2) -> ElementValues:
        """Energies ``(k,)`` N·mm, forces ``(k, 6)`` N, tangents ``(k, 6, 6)`` N/mm of active pairs.

        Parameters
        ----------
        q
            Generalised coordinates ``(n_dof,)``, mm.
        order
            0: energy; 1: and force; 2: and tangent.
        """
        return self._evaluate(q, order, self.k)

    def parameter_forces(self, q: np.ndarray) -> dict[str, ElementValues]:
        """``∂f/∂k_c`` at fixed ``q`` as element vectors (the energy is linear in ``k_c``)."""
        return {self.parameter: self._evaluate(q, 1, 1.0)}

    def _evaluate(self, q: np.ndarray, order: int, k: float) -> ElementValues:
        x = np.asarray(q, dtype=float).reshape(-1, 2)
        bars, t = self.rule.bars, self.t
        pairs = self.touching_pairs(x)
        if self.settings.reject_crossing and len(pairs):
            i, j = pairs[:, 0], pairs[:, 1]
            cross = segments_intersect(x[bars[i, 0]], x[bars[i, 1]], x[bars[j, 0]], x[bars[j, 1]])
            if cross.any():
                bad = pairs[cross]
                nodes = np.concatenate([bars[bad[:, 0]], bars[bad[:, 1]]], axis=1)
                return _invalid((2 * nodes[:, :, None] + np.arange(2)).reshape(len(bad), 8), order)
        pe = point_edge_pairs(bars, pairs, x, t) if len(pairs) else np.zeros((0, 2), np.int64)
        nodes = np.concatenate([pe[:, :1], bars[pe[:, 1]]], axis=1)  # (k, 3): p, a, b
        dofs = (2 * nodes[:, :, None] + np.arange(2)).reshape(-1, 6)
        if len(pe) == 0:  # nothing in contact (most calls): no element
            tangent = np.zeros((0, 6, 6)) if order >= 2 else None
            return ElementValues(np.zeros(0), np.zeros((0, 6)), tangent, dofs)
        D, D_x, D_xx = point_edge_sq_distance(
            x[nodes[:, 0]], x[nodes[:, 1]], x[nodes[:, 2]], min(order, 2)
        )
        if self.settings.reject_crossing and np.any(D <= (1e-9 * t) ** 2):
            return _invalid(dofs, order)
        d = np.sqrt(D)
        g, g_d, g_dd = contact_potential(self.settings.potential, d, t)
        energy = k * g
        if order < 1:
            return ElementValues(energy, np.zeros((len(d), 6)), None, dofs)
        d_x = D_x / (2.0 * d[:, None])
        force = (k * g_d)[:, None] * d_x
        tangent = None
        if order >= 2:
            d_xx = (
                D_xx / (2.0 * d[:, None, None])
                - d_x[:, :, None] * d_x[:, None, :] / d[:, None, None]
            )
            tangent = k * (
                g_dd[:, None, None] * d_x[:, :, None] * d_x[:, None, :] + g_d[:, None, None] * d_xx
            )
        return ElementValues(energy, force, tangent, dofs)
