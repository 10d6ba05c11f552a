"""Compliant clamps: the machine drives the specimen's clamp through a series spring.

The machine records its own cross-head displacement ``u`` and the force ``F``;
with a clamp (grip, slip, load frame) of stiffness ``k_clamp`` in series, the
specimen's driven clamp moves by only ``v``::

    u = v + F(v) / k_clamp,    F = k_clamp (u - v).

This is solved exactly, as one augmented equilibrium problem: two nodes are
appended to the network — the clamp body ``C`` and the machine point ``P``
(prescribed, ``x_P = X_P + u d``) — joined by a linear spring of stiffness
``k_clamp`` along the loading direction ``d`` (:class:`MachineSpring`). The
driven nodes of the original experiment and ``C`` form one rigid
:class:`~bipanto.constraints.Translating` set, ``x_a = X_a + v d``: ``v`` is
one reduced coordinate, eliminated like every other clamp, so the reduced
tangent stays symmetric positive definite at stable equilibria (Cholesky, no
saddle point). The solver's reported force ``f · q_u`` is then the machine force
``k_clamp (u - v)``, at the machine displacement ``u``, and its implicit
sensitivities include ``k_clamp``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from ..constraints import Fixed, Prescribed, Translating
from ..elements.springs import ElementValues
from ..experiments import Experiment


@dataclass(frozen=True)
class MachineSpring:
    """Series spring between the machine point and the clamp body (an extra term).

    Energy ``½ k δ²`` with the elongation ``δ = ((q_P - X_P) - (q_C - X_C)) / d``
    read on one component of ``P`` and ``C`` (the amplitudes ``u - v`` of two
    nodes moving along the same direction, of component ``d`` there).

    Parameters
    ----------
    machine, body
        Node ids of ``P`` and ``C``.
    X_machine, X_body
        Their reference coordinates on ``component``, mm.
    k
        Stiffness, N/mm.
    parameter
        Name of the stiffness parameter.
    component
        Which coordinate (0: x, 1: y) the elongation is read on.
    d
        The loading direction's component there (non-zero).
    """

    machine: int
    body: int
    X_machine: float
    X_body: float
    k: float = 1.0
    parameter: str = "k_clamp"
    component: int = 0
    d: float = 1.0

    def with_params(self, params: Mapping[str, float]) -> MachineSpring:
        """A copy with ``k`` read from ``params[parameter]``."""
        k = float(params.get(self.parameter, self.k))
        if not (np.isfinite(k) and k > 0):
            raise ValueError(f"{self.parameter} must be a positive finite stiffness, got {k}")
        return replace(self, k=k)

    def _values(self, q: np.ndarray, k: float, order: int) -> ElementValues:
        P, C = 2 * self.machine + self.component, 2 * self.body + self.component
        delta = ((q[P] - self.X_machine) - (q[C] - self.X_body)) / self.d
        dofs = np.array([[P, C]])
        force = (k * delta / self.d) * np.array([[1.0, -1.0]])
        tangent = None
        if order >= 2:
            tangent = (k / self.d**2) * np.array([[[1.0, -1.0], [-1.0, 1.0]]])
        return ElementValues(np.array([0.5 * k * delta * delta]), force, tangent, dofs)

    def evaluate(self, q: np.ndarray, order: int = 2) -> ElementValues:
        """Energy (N·mm), force (N) and tangent (N/mm) of the spring."""
        return self._values(np.asarray(q, dtype=float), self.k, order)

    def parameter_forces(self, q: np.ndarray) -> dict[str, ElementValues]:
        """``∂f/∂k_clamp`` at fixed ``q`` (the energy is linear in ``k``)."""
        return {self.parameter: self._values(np.asarray(q, dtype=float), 1.0, 1)}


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
        Node id of the clamp body ``C``; its displacement on the spring's
        component over ``d`` is the specimen displacement ``v``.
    """

    experiment: Experiment
    spring: MachineSpring
    n_nodes: int
    body: int

    def specimen_displacement(self, positions: np.ndarray) -> np.ndarray:
        """Specimen clamp displacement ``v`` ``(n,)`` mm from augmented positions ``(n, nn, 2)``."""
        c = self.spring.component
        X = self.experiment.network.X[self.body, c]
        return (np.asarray(positions)[:, self.body, c] - X) / self.spring.d


def _driven(experiment: Experiment) -> tuple[list, np.ndarray, np.ndarray, tuple[int, ...]]:
    """Other conditions, driven node ids, the direction and components of the drive."""
    net = experiment.network
    others, nodes, drives = [], [], set()
    for c in experiment.conditions:
        if isinstance(c, Prescribed):
            nodes.append(net.nodes(c.nodes))
            drives.add((tuple(map(float, c.direction)), tuple(map(int, c.components))))
        else:
            others.append(c)
    if len(drives) != 1:
        raise ValueError(
            f"compliant_clamp: experiment {experiment.name!r} drives its nodes in "
            f"{len(drives)} different ways (directions/components {sorted(drives)}); "
            "one rigid clamp needs one direction and one set of components"
        )
    ((direction, components),) = drives
    return others, np.concatenate(nodes), np.asarray(direction), components


def compliant_clamp(experiment: Experiment, parameter: str = "k_clamp") -> ClampSetup:
    """Augment ``experiment`` so that the machine drives its clamp through a spring.

    Parameters
    ----------
    experiment
        Any experiment whose driven dofs are :class:`~bipanto.constraints.Prescribed`
        with one direction and one set of components (all of them move with the
        one load parameter ``u``).
    parameter
        Name of the clamp stiffness parameter (N/mm).

    Returns
    -------
    ClampSetup
    """
    net = experiment.network
    n = net.n_nodes
    others, driven, d, comps = _driven(experiment)
    body, machine = n, n + 1
    xc = net.X[driven].mean(axis=0)
    aug = replace(
        net,
        X=np.vstack([net.X, xc, xc]),
        node_sets={**net.node_sets, "clamp_body": np.array([body]), "machine": np.array([machine])},
        meta={**net.meta, "compliant_clamp": True},
    )
    # the spring reads the amplitudes on the drive's largest component
    comp = max(comps, key=lambda c: abs(d[c]))
    held = tuple(c for c in (0, 1) if c not in comps)
    conds = (
        *others,
        Translating(np.r_[driven, body], tuple(d), comps),
        *([Fixed([body], held)] if held else []),
        Prescribed([machine], tuple(d), (comp,)),
        Fixed([machine], (1 - comp,)),
    )
    exp = Experiment(
        experiment.name,
        aug,
        conds,
        experiment.kind,
        f"{experiment.description}; driven clamp through a series spring {parameter}",
        {**experiment.settings, "compliant_clamp": parameter},
    )
    X = float(xc[comp])
    spring = MachineSpring(machine, body, X, X, 1.0, parameter, comp, float(d[comp]))
    return ClampSetup(exp, spring, n, body)
