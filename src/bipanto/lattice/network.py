"""The planar spring network: nodes, 2-node bars and 3-node hinges.

Conventions (fixed once for the whole package):

* nodes are numbered ``0 .. n_nodes-1``; the degree of freedom of node ``a``,
  component ``c`` (0 = x, 1 = y) is ``2 a + c``;
* element arrays are vectorised over elements on the *first* axis: bars
  ``(m, 2)`` node ids, hinges ``(r, 3)`` node ids ``(p, s, q)`` with the
  rotational spring sitting at ``s``;
* rest lengths and rest angles are derived from the reference positions, so a
  network is stress-free in its reference configuration by construction.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from ..elements.kinematics import bar_length, turn_angle


class NetworkError(ValueError):
    """A spring network is inconsistent (bad ids, zero-length bars, ...)."""


@dataclass(frozen=True, eq=False)
class SpringNetwork:
    """A planar network of extensional and rotational springs.

    Parameters
    ----------
    X
        Reference node positions, shape ``(n_nodes, 2)``, mm.
    bars
        Node pairs of the extensional springs, shape ``(m, 2)``.
    hinges
        Node triples ``(p, s, q)`` of the rotational springs, shape ``(r, 3)``.
    bar_family
        One label per bar, shape ``(m,)`` (e.g. ``"bar"``); a stiffness is
        attached to each family by the model.
    hinge_family
        One label per hinge, shape ``(r,)`` (e.g. ``"pin"``, ``"bend_cell"``).
    node_sets
        Named sets of node ids (clamps, centre nodes, ...).
    vertex_ids
        Optional ``(N+1, M+1)`` array mapping a cell vertex ``(i, j)`` to its
        node id (``-1`` where there is none).
    l0, phi0
        Rest lengths (mm, ``(m,)``) and rest angles (rad, ``(r,)``). Derived
        from ``X`` when omitted; a given value overrides the derivation (a
        pre-stressed network).
    bar_layer
        Optional integer layer / fibre-family index per bar, used by contact
        models to decide which bars may touch.
    meta
        Free-form description (generator name and arguments).
    """

    X: np.ndarray
    bars: np.ndarray
    hinges: np.ndarray
    bar_family: np.ndarray
    hinge_family: np.ndarray
    node_sets: Mapping[str, np.ndarray] = field(default_factory=dict)
    vertex_ids: np.ndarray | None = None
    l0: np.ndarray | None = None
    phi0: np.ndarray | None = None
    bar_layer: np.ndarray | None = None
    meta: Mapping[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        X = np.ascontiguousarray(self.X, dtype=float)
        if X.ndim != 2 or X.shape[1] != 2:
            raise NetworkError(f"X must have shape (n_nodes, 2), got {X.shape}")
        if not np.all(np.isfinite(X)):
            raise NetworkError("X contains NaN or inf")
        n = X.shape[0]
        bars = np.asarray(self.bars, dtype=np.int64).reshape(-1, 2)
        hinges = np.asarray(self.hinges, dtype=np.int64).reshape(-1, 3)
        for name, conn in (("bars", bars), ("hinges", hinges)):
            if conn.size and (conn.min() < 0 or conn.max() >= n):
                raise NetworkError(f"{name} reference node ids outside 0..{n - 1}")
        bar_family = np.asarray(self.bar_family, dtype=str).reshape(-1)
        hinge_family = np.asarray(self.hinge_family, dtype=str).reshape(-1)
        if bar_family.shape[0] != bars.shape[0]:
            raise NetworkError("bar_family needs one label per bar")
        if hinge_family.shape[0] != hinges.shape[0]:
            raise NetworkError("hinge_family needs one label per hinge")
        xb = X[bars]
        l0 = bar_length(xb) if self.l0 is None else np.asarray(self.l0, float)
        if l0.shape != (bars.shape[0],):
            raise NetworkError("l0 needs one rest length per bar")
        if np.any(bar_length(xb) <= 0.0):
            raise NetworkError("a bar has zero length in the reference configuration")
        phi0 = turn_angle(X[hinges]) if self.phi0 is None else np.asarray(self.phi0, float)
        if phi0.shape != (hinges.shape[0],):
            raise NetworkError("phi0 needs one rest angle per hinge")
        sets = {}
        for key, ids in dict(self.node_sets).items():
            ids = np.asarray(ids, dtype=np.int64).reshape(-1)
            if ids.size and (ids.min() < 0 or ids.max() >= n):
                raise NetworkError(f"node set {key!r} has ids outside 0..{n - 1}")
            sets[key] = ids
        layer = None
        if self.bar_layer is not None:
            layer = np.asarray(self.bar_layer, dtype=np.int64).reshape(-1)
            if layer.shape[0] != bars.shape[0]:
                raise NetworkError("bar_layer needs one entry per bar")
        object.__setattr__(self, "X", X)
        object.__setattr__(self, "bars", bars)
        object.__setattr__(self, "hinges", hinges)
        object.__setattr__(self, "bar_family", bar_family)
        object.__setattr__(self, "hinge_family", hinge_family)
        object.__setattr__(self, "l0", l0)
        object.__setattr__(self, "phi0", phi0)
        object.__setattr__(self, "node_sets", sets)
        object.__setattr__(self, "bar_layer", layer)
        object.__setattr__(self, "meta", dict(self.meta))

    # -- sizes -------------------------------------------------------------
    @property
    def n_nodes(self) -> int:
        """Number of nodes."""
        return self.X.shape[0]

    @property
    def n_dof(self) -> int:
        """Number of generalised coordinates, ``2 n_nodes``."""
        return 2 * self.X.shape[0]

    @property
    def q0(self) -> np.ndarray:
        """Reference generalised coordinates, shape ``(n_dof,)``."""
        return self.X.reshape(-1).copy()

    def families(self) -> list[str]:
        """All spring family labels, bars first."""
        out = list(dict.fromkeys(self.bar_family.tolist()))
        out += [f for f in dict.fromkeys(self.hinge_family.tolist()) if f not in out]
        return out

    def count(self, family: str) -> int:
        """Number of springs with label ``family``."""
        return int(np.sum(self.bar_family == family) + np.sum(self.hinge_family == family))

    # -- node look-up ------------------------------------------------------
    def nodes(self, key: str | np.ndarray | list[int]) -> np.ndarray:
        """Node ids of a named set, or the given ids validated."""
        if isinstance(key, str):
            if key not in self.node_sets:
                known = ", ".join(sorted(self.node_sets)) or "none"
                raise KeyError(f"unknown node set {key!r}; known sets: {known}")
            return self.node_sets[key]
        ids = np.asarray(key, dtype=np.int64).reshape(-1)
        if ids.size and (ids.min() < 0 or ids.max() >= self.n_nodes):
            raise NetworkError(f"node ids outside 0..{self.n_nodes - 1}")
        return ids

    def vertex(self, i: int, j: int) -> int:
        """Node id of cell vertex ``(i, j)`` (row ``i``, column ``j``)."""
        if self.vertex_ids is None:
            raise NetworkError("this network has no cell-vertex map")
        n1, m1 = self.vertex_ids.shape
        if not (0 <= i < n1 and 0 <= j < m1):
            raise IndexError(f"vertex ({i}, {j}) outside 0..{n1 - 1} x 0..{m1 - 1}")
        return int(self.vertex_ids[i, j])

    def with_node_sets(self, **sets: np.ndarray) -> SpringNetwork:
        """A copy with extra (or replaced) named node sets."""
        merged = dict(self.node_sets)
        merged.update(sets)
        return replace(self, node_sets=merged)
