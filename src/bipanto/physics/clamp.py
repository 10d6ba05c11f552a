"""Compliant clamps: the machine drives the specimen's clamp through a series spring.

The machine records its own cross-head displacement ``u`` and the force ``F``;
with a clamp (grip, slip, load frame) of stiffness ``k_clamp`` in series, the
specimen's driven clamp moves by only ``v``::

    u = v + F(v) / k_clamp,    F = k_clamp (u - v).

This is solved exactly, as one augmented equilibrium problem: two nodes are
appended to the network — the clamp body ``C`` (its coordinate along the
loading direction is the free specimen displacement ``v``) and the machine
point ``P`` (prescribed, ``x_P = X_P + u``) — joined by a linear spring of
stiffness ``k_clamp`` (:class:`MachineSpring`). Every driven dof of the
original experiment is tied to ``C`` by a linear bilateral constraint
``q_i - X_i = d_i v`` (the clamp stays rigid). The solver's reported force
``f · q_u`` is then the machine force ``k_clamp (u - v)``, at the machine
displacement ``u``, and its implicit sensitivities include ``k_clamp``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp

from ..constraints import Bilateral, Fixed, Prescribed
from ..elements.springs import ElementValues
from ..experiments import Experiment


@dataclass(frozen=True)
class MachineSpring:
    """Series spring between the machine point and the clamp body (an extra term).

    Energy ``½ k ((q_P - X_P) - (q_C - X_C))²`` on the x dofs of ``P`` and ``C``.

    Parameters
    ----------
    machine, body
        Node ids of ``P`` and ``C``.
    X_machine, X_body
        Their reference x coordinates, mm.
    k
        Stiffness, N/mm.
    parameter
        Name of the stiffness parameter.
    """

    machine: int
    body: int
    X_machine: float
    X_body: float
    k: float = 1.0
    parameter: str = "k_clamp"

    def with_params(self, params: Mapping[str, float]) -> MachineSpring:
        """A copy with ``k`` read from ``params[parameter]``."""
        k = float(params.get(self.parameter, self.k))
        if not (np.isfinite(k) and k > 0):
            raise ValueError(f"{self.parameter} must be a positive finite stiffness, got {k}")
        return replace(self, k=k)

    def _values(self, q: np.ndarray, k: float, order: int) -> ElementValues:
        P, C = 2 * self.machine, 2 * self.body
        delta = (q[P] - self.X_machine) - (q[C] - self.X_body)
        dofs = np.array([[P, C]])
        force = k * delta * np.array([[1.0, -1.0]])
        tangent = k * np.array([[[1.0, -1.0], [-1.0, 1.0]]]) if order >= 2 else None
        return ElementValues(np.array([0.5 * k * delta * delta]), force, tangent, dofs)

    def evaluate(self, q: np.ndarray, order: int = 2) -> ElementValues:
        """Energy (N·mm), force (N) and tangent (N/mm) of the spring."""
        return self._values(np.asarray(q, dtype=float), self.k, order)

    def parameter_forces(self, q: np.ndarray) -> dict[str, ElementValues]:
        """``∂f/∂k_clamp`` at fixed ``q`` (the energy is linear in ``k``)."""
        return {self.parameter: self._values(np.asarray(q, dtype=float), 1.0, 1)}


@dataclass(frozen=True)
class _Tie:
    """Linear constraints ``q[dofs] - X[dofs] - d (q[v] - X[v]) = 0``."""

    dofs: np.ndarray
    d: np.ndarray
    X: np.ndarray
    v: int
    n_dof: int

    def g(self, q: np.ndarray) -> np.ndarray:
        return q[self.dofs] - self.X[self.dofs] - self.d * (q[self.v] - self.X[self.v])

    def g_q(self, q: np.ndarray) -> sp.csr_matrix:
        k = len(self.dofs)
        rows = np.r_[np.arange(k), np.arange(k)]
        cols = np.r_[self.dofs, np.full(k, self.v)]
        vals = np.r_[np.ones(k), -self.d]
        return sp.csr_matrix((vals, (rows, cols)), shape=(k, self.n_dof))


@dataclass(frozen=True)
class ClampSetup:
    """An experiment augmented with a compliant clamp.

    Attributes
    ----------
    experiment
        The augmented experiment (network with nodes ``C`` and ``P`` appended).
    spring
        The machine spring (add it to the model's extra terms).
    n_nodes
        Number of nodes of the original specimen (strip the rest from results).
    body
        Node id of the clamp body ``C``; ``x_C - X_C`` is the specimen displacement.
    """

    experiment: Experiment
    spring: MachineSpring
    n_nodes: int
    body: int

    def specimen_displacement(self, positions: np.ndarray) -> np.ndarray:
        """Specimen clamp displacement ``v`` ``(n,)`` mm from augmented positions ``(n, nn, 2)``."""
        X = self.experiment.network.X[self.body, 0]
        return np.asarray(positions)[:, self.body, 0] - X


def compliant_clamp(experiment: Experiment, parameter: str = "k_clamp") -> ClampSetup:
    """Augment ``experiment`` so that the machine drives its clamp through a spring.

    Parameters
    ----------
    experiment
        Any experiment whose driven dofs are :class:`~bipanto.constraints.Prescribed`
        (all of them move with the one load parameter ``u``).
    parameter
        Name of the clamp stiffness parameter (N/mm).

    Returns
    -------
    ClampSetup
    """
    net = experiment.network
    n = net.n_nodes
    others, dofs, dirs, driven_nodes = [], [], [], []
    for c in experiment.conditions:
        if not isinstance(c, Prescribed):
            others.append(c)
            continue
        ids = net.nodes(c.nodes)
        comps = np.asarray(c.components, dtype=np.int64)
        d = np.asarray(c.direction, dtype=float)
        dofs.append((2 * ids[:, None] + comps[None, :]).ravel())
        dirs.append(np.broadcast_to(d[comps], (ids.size, comps.size)).ravel())
        driven_nodes.append(ids)
    body, machine = n, n + 1
    xc = net.X[np.concatenate(driven_nodes)].mean(axis=0)
    aug = replace(
        net,
        X=np.vstack([net.X, xc, xc]),
        node_sets={**net.node_sets, "clamp_body": np.array([body]), "machine": np.array([machine])},
        meta={**net.meta, "compliant_clamp": True},
    )
    tie = _Tie(np.concatenate(dofs), np.concatenate(dirs), aug.q0, 2 * body, aug.n_dof)
    conds = (
        *others,
        Fixed([body], (1,)),
        Fixed([machine], (1,)),
        Prescribed([machine], (1.0, 0.0), (0,)),
        Bilateral(tie.g, tie.g_q, name="rigid compliant clamp"),
    )
    exp = Experiment(
        experiment.name,
        aug,
        conds,
        experiment.kind,
        f"{experiment.description}; driven clamp through a series spring {parameter}",
        {**experiment.settings, "compliant_clamp": parameter},
    )
    spring = MachineSpring(machine, body, float(xc[0]), float(xc[0]), 1.0, parameter)
    return ClampSetup(exp, spring, n, body)
