"""Experiments: a specimen (spring network) plus boundary conditions.

Load cases are composed from the condition objects of
:mod:`bipanto.constraints`; :func:`extension`, :func:`shear` and
:func:`point_force` build the three test kinds with the conventions of
``docs/model.rst`` as defaults.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..constraints import Condition, Fixed, PivotedRigidBody, Prescribed, Reduction
from ..lattice.bipantographic import bipantographic
from ..lattice.network import SpringNetwork

KINDS = ("extension", "shear", "point")
#: pivot of the point-force test relative to vertex (0, 0), mm (paper)
PAPER_PIVOT = (-5.1, -4.35)


@dataclass(frozen=True, eq=False)
class Experiment:
    """A test set-up: specimen, boundary conditions and what force is reported.

    Attributes
    ----------
    name
        Label, e.g. ``"A1"``.
    network
        The specimen.
    conditions
        Boundary conditions; exactly the :class:`Prescribed` ones are driven by
        the load parameter ``u`` (mm).
    kind
        ``"extension"``, ``"shear"``, ``"point"`` or ``"custom"``.
    description
        One line for reports, naming the constrained node sets.
    """

    name: str
    network: SpringNetwork
    conditions: tuple[Condition, ...]
    kind: str = "custom"
    description: str = ""
    settings: dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not any(isinstance(c, Prescribed) for c in self.conditions):
            raise ValueError(f"experiment {self.name!r} has no Prescribed (driven) condition")
        object.__setattr__(self, "conditions", tuple(self.conditions))

    def reduction(self) -> Reduction:
        """The eliminated constraints of this experiment."""
        return Reduction(self.network, self.conditions)


def _clamp_sets(reinforced: bool) -> tuple[list[str], list[str]]:
    left, right = ["left"], ["right"]
    if reinforced:
        left.append("centre_left")
        right.append("centre_right")
    return left, right


def extension(
    network: SpringNetwork, reinforced: bool = False, name: str = "extension"
) -> Experiment:
    """Bias extension: left clamp fixed, right clamp moved by ``(u, 0)``.

    Clamps are the boundary vertices of column 0 / M; ``reinforced`` adds the
    centre node of every cell in the boundary columns to each clamp.
    """
    left, right = _clamp_sets(reinforced)
    conds = [Fixed(s) for s in left] + [Prescribed(s, (1.0, 0.0)) for s in right]
    desc = f"fixed {'+'.join(left)}, {'+'.join(right)} displaced by (u, 0)"
    return Experiment(name, network, tuple(conds), "extension", desc, {"reinforced": reinforced})


def shear(network: SpringNetwork, reinforced: bool = False, name: str = "shear") -> Experiment:
    """Shear: left clamp fixed, right clamp moved by ``(0, u)`` with x held."""
    left, right = _clamp_sets(reinforced)
    conds = [Fixed(s) for s in left] + [Prescribed(s, (0.0, 1.0)) for s in right]
    desc = f"fixed {'+'.join(left)}, {'+'.join(right)} displaced by (0, u)"
    return Experiment(name, network, tuple(conds), "shear", desc, {"reinforced": reinforced})


def point_force(
    network: SpringNetwork,
    pivot: Sequence[float] = PAPER_PIVOT,
    load_vertex: tuple[int, int] | None = None,
    name: str = "point",
    reinforced: bool = False,
) -> Experiment:
    """Point force: left side on a rigid body rotating about a pivot; one vertex driven.

    Parameters
    ----------
    network
        A sheet with a vertex map.
    pivot
        Pivot relative to vertex (0, 0), mm (paper: (-5.1, -4.35)).
    load_vertex
        ``(i, j)`` of the driven vertex; default the top-right vertex ``(N, M)``.
        Its x is held and its y displaced by ``+u``; the reported force is the
        vertical reaction there.
    reinforced
        Also attach the centre nodes of the left column to the rigid body.
    """
    if network.vertex_ids is None:
        raise ValueError("point_force needs a network with a vertex map")
    n1, m1 = network.vertex_ids.shape
    i, j = load_vertex if load_vertex is not None else (n1 - 1, m1 - 1)
    node = network.vertex(i, j)
    p = network.X[network.vertex(0, 0)] + np.asarray(pivot, dtype=float)
    if not np.all(np.isfinite(p)):
        raise ValueError(f"pivot must be two finite numbers (mm), got {pivot!r}")
    body = network.nodes("left")
    if reinforced:
        body = np.concatenate([body, network.nodes("centre_left")])
    if node in set(body.tolist()):
        raise ValueError(f"load vertex {(i, j)} is on the rigid body")
    conds = (PivotedRigidBody(body, tuple(p)), Prescribed([node], (0.0, 1.0)))
    desc = (
        f"left vertices on a rigid body rotating about ({p[0]:.4g}, {p[1]:.4g}) mm, "
        f"vertex ({i}, {j}) displaced by (0, u)"
    )
    return Experiment(
        name,
        network,
        conds,
        "point",
        desc,
        {"pivot_mm": list(map(float, pivot)), "load_vertex": [i, j], "reinforced": reinforced},
    )


def build(
    name: str,
    kind: str,
    rows: int,
    cols: int,
    eps: float = 17.0 / math.sqrt(2.0),
    beta: float = math.pi / 6.0,
    reinforced: bool = False,
    pivot: Sequence[float] = PAPER_PIVOT,
    load_vertex: tuple[int, int] | None = None,
) -> Experiment:
    """Build an experiment on a bi-pantographic sheet from a test description."""
    if kind not in KINDS:
        raise ValueError(f"unknown test kind {kind!r}; expected one of {', '.join(KINDS)}")
    net = bipantographic(rows, cols, eps, beta)
    if kind == "extension":
        return extension(net, reinforced, name)
    if kind == "shear":
        return shear(net, reinforced, name)
    return point_force(net, pivot, load_vertex, name, reinforced)
