"""Print defects of one specimen: a stiffness factor per cell and spring family.

A selective-laser-sintered sheet may have pins fused shut in one cell (powder
sintered in the clearance: the pins there are much stiffer), or a weak or
broken bar. :class:`DefectSpec` models such defects as factors on the
stiffness of the springs of one family in one cell of one specimen; every
other spring, and every other specimen, keeps the nominal model, and the base
stiffnesses stay shared.

Parameter names
---------------
``f_<family>@<experiment>[<row>,<col>]``, e.g. ``f_pin@B1[3,4]``: the factor on
the family's stiffness in cell ``(row, col)`` of experiment ``B1`` (row 0 at
the bottom, column 0 at the left clamp, as in ``shapes.csv``); ``f_pin@B1[*]``
scales the family in every cell of the specimen (a specimen-level finding, when
the data cannot say which cell). Families
(:data:`FAMILIES`):

=========  ======================================  ==========  ===========
family     springs                                 stiffness   per cell
=========  ======================================  ==========  ===========
``bar``    extensional springs                     ``k_e``     16
``pin``    pin rotational springs                  ``k_r1``    8
``bend``   fibre bending in the cell and across    ``k_r2``    4 (+ half of
           the vertices                                        the vertex ones)
=========  ======================================  ==========  ===========

A spring belongs to the cell holding the midpoint of each of its arms (a bar
has one arm, a hinge ``(p, s, q)`` two: ``p–s`` and ``s–q``); its stiffness is
``k · (1 + Σ_arms w (f_cell − 1))`` with ``w = 1`` for a bar and ``½`` per arm
of a hinge, so a bending spring across a vertex, whose arms lie in two
diagonally opposite cells, takes the mean of their two factors. Factor 1 is the
nominal spring exactly; ``f ≫ 1`` fused, ``f ≪ 1`` weak or broken.

Sensitivities
-------------
Laws are linear in the stiffness, so for a spring with multiplier ``m`` and
element force ``f_e`` (at its actual stiffness ``m k``), ``∂f_e/∂k = f_e / k``
and ``∂f_e/∂f_c = w_c f_e / m``. :meth:`DefectModel.force_parameter_derivatives`
assembles these for all factors at once (a sparse product of the element forces
with the spring–cell weights; no loop over springs), and the path solver turns
them into ``dF/df`` and ``dx/df`` by the implicit derivative of the equilibria
with the factorised tangent, one multi-column solve per state.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ..experiments import Experiment
from ..lattice.network import SpringNetwork
from .clamp import ClampSetup
from .laws import ParametricLaw
from .model import PhysicsModel
from .spec_base import Bounds, PhysicsSpec

#: defect family -> (network spring families, base stiffness parameter)
FAMILIES: dict[str, tuple[tuple[str, ...], str]] = {
    "bar": (("bar",), "k_e"),
    "pin": (("pin",), "k_r1"),
    "bend": (("bend_cell", "bend_vertex"), "k_r2"),
}
#: default (start, lower, upper) of a factor: 1/100 (nearly broken) to 1000 (fused)
FACTOR_BOUNDS: Bounds = (1.0, 0.01, 1000.0)

_NAME = re.compile(
    r"^f_(?P<family>[a-z]+)@(?P<experiment>.+)\[(?:(?P<row>\d+),(?P<col>\d+)|(?P<all>\*))\]$"
)


class DefectError(ValueError):
    """A defect parameter name or cell that does not fit the specimen."""


def factor_name(family: str, experiment: str, row: int, col: int) -> str:
    """``f_<family>@<experiment>[<row>,<col>]``; ``row = col = -1``: ``[*]`` (every cell)."""
    if family not in FAMILIES:
        raise DefectError(f"defect family must be one of {tuple(FAMILIES)}, got {family!r}")
    if row == col == -1:
        return f"f_{family}@{experiment}[*]"
    return f"f_{family}@{experiment}[{int(row)},{int(col)}]"


def parse_factor_name(name: str) -> tuple[str, str, int, int]:
    """``(family, experiment, row, col)`` of a factor name (``-1, -1`` for ``[*]``).

    Raises :class:`DefectError` if malformed.
    """
    m = _NAME.match(name)
    if m is None or m["family"] not in FAMILIES:
        raise DefectError(
            f"defect parameter {name!r} must read f_<family>@<experiment>[<row>,<col>] "
            f"with family one of {', '.join(FAMILIES)}"
        )
    if m["all"]:
        return m["family"], m["experiment"], -1, -1
    return m["family"], m["experiment"], int(m["row"]), int(m["col"])


def all_factor_names(
    experiment: str, rows: int, cols: int, families: Sequence[str] = tuple(FAMILIES)
) -> list[str]:
    """Every factor of a ``rows × cols`` specimen, family by family, row-major."""
    return [
        factor_name(f, experiment, i, j) for f in families for i in range(rows) for j in range(cols)
    ]


def cell_of_points(network: SpringNetwork, points: np.ndarray) -> np.ndarray:
    """Flat cell id ``row · M + col`` of reference points ``(k, 2)`` (mm), ``(k,)``."""
    if network.vertex_ids is None:
        raise DefectError("defects need a network with a cell-vertex map")
    n1, m1 = network.vertex_ids.shape
    V = network.X[network.vertex_ids.ravel()]
    lo, hi = V.min(axis=0), V.max(axis=0)
    rel = (np.asarray(points, float) - lo) / ((hi - lo) / np.array([m1 - 1, n1 - 1]))
    col = np.clip(np.floor(rel[:, 0]), 0, m1 - 2).astype(np.int64)
    row = np.clip(np.floor(rel[:, 1]), 0, n1 - 2).astype(np.int64)
    return row * (m1 - 1) + col


def cell_weights(
    network: SpringNetwork, kind: str, mask: np.ndarray, family: str, cells: np.ndarray
) -> sp.csr_matrix:
    """Weights ``(n_springs, n_factors)`` of the masked springs of ``kind`` in factor cells.

    Parameters
    ----------
    network
        The specimen.
    kind
        ``"truss"`` (bars) or ``"rotation"`` (hinges).
    mask : (m,) or (r,) bool
        Which of the network's bars / hinges the rows are.
    family
        Defect family of the factors (:data:`FAMILIES`).
    cells : (n_factors,) int
        Flat cell id of each factor (``-1``: a factor of another family or specimen).
    """
    conn = network.bars if kind == "truss" else network.hinges
    labels = network.bar_family if kind == "truss" else network.hinge_family
    conn, labels = conn[mask], labels[mask]
    X = network.X
    arms = [conn[:, [0, 1]]] if kind == "truss" else [conn[:, [0, 1]], conn[:, [1, 2]]]
    w = 1.0 / len(arms)
    of_family = np.isin(labels, FAMILIES[family][0])
    column = np.full(int(cells.max(initial=-1)) + 1 if cells.size else 0, -1, dtype=np.int64)
    ok = cells >= 0
    column[cells[ok]] = np.flatnonzero(ok)
    rows, cols = [], []
    for arm in arms:  # one or two arms per spring, each vectorised over all springs
        c = cell_of_points(network, 0.5 * (X[arm[:, 0]] + X[arm[:, 1]]))
        hit = of_family & (c < column.size)
        col = np.full(c.size, -1, dtype=np.int64)
        col[hit] = column[c[hit]]
        keep = col >= 0
        rows.append(np.flatnonzero(keep))
        cols.append(col[keep])
    r, c = np.concatenate(rows), np.concatenate(cols)
    return sp.csr_matrix((np.full(r.size, w), (r, c)), shape=(conn.shape[0], cells.size))


@dataclass(eq=False)
class DefectModel(PhysicsModel):
    """A :class:`~.model.PhysicsModel` with per-cell stiffness factors.

    Parameters
    ----------
    factors
        Factor parameter names of this specimen (all of one network); their
        values are read from ``params``.
    (others)
        As :class:`~.model.PhysicsModel`.
    """

    factors: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        super().__post_init__()
        net = self.network
        n1, m1 = net.vertex_ids.shape if net.vertex_ids is not None else (0, 0)
        parsed = [parse_factor_name(n) for n in self.factors]
        for name, (_, _, i, j) in zip(self.factors, parsed):
            if not (0 <= i < n1 - 1 and 0 <= j < m1 - 1) and (i, j) != (-1, -1):
                raise DefectError(
                    f"{name}: cell ({i}, {j}) outside the {n1 - 1} × {m1 - 1} cells of the specimen"
                )
        self._parsed = parsed
        self._weights: list[sp.csr_matrix] = []
        values = np.array([float(self.params[n]) for n in self.factors])
        if np.any(~np.isfinite(values) | (values <= 0)):
            raise DefectError(f"defect factors must be finite and > 0, got {values.tolist()}")
        terms = []
        for t in self.terms:
            W = self._term_weights(t.kind, t.name.split("+"))
            self._weights.append(W)
            m = 1.0 + W @ (values - 1.0)
            terms.append(t.with_stiffness(t.k * m) if np.any(m != 1.0) else t)
        self.terms = terms
        self._values = values

    @classmethod
    def extend(
        cls, model: PhysicsModel, factors: tuple[str, ...], values: Mapping[str, float]
    ) -> DefectModel:
        """``model`` (same network, laws and extra terms) with the given factors."""
        return cls(
            model.network,
            {**model.params, **dict(values)},
            model.family_parameters,
            model._base_laws,
            model._base_terms,
            model.parametric_laws,
            tuple(factors),
        )

    def _term_weights(self, kind: str, families: list[str]) -> sp.csr_matrix:
        """Spring–factor weights ``(n_springs, n_factors)`` of a block of springs."""
        net = self.network
        labels = net.bar_family if kind == "truss" else net.hinge_family
        mask = np.isin(labels, families)
        W = sp.csr_matrix((int(mask.sum()), len(self.factors)))
        for fam in FAMILIES:  # three families, each vectorised over all springs and cells
            m1 = net.vertex_ids.shape[1] - 1
            cells = np.array(
                [i * m1 + j if f == fam and i >= 0 else -1 for f, _, i, j in self._parsed],
                dtype=np.int64,
            )
            if np.any(cells >= 0):
                W = W + cell_weights(net, kind, mask, fam, cells)
            whole = [k for k, (f, _, i, _) in enumerate(self._parsed) if f == fam and i < 0]
            if whole:  # a specimen-wide factor: every spring of the family, weight 1
                rows = np.flatnonzero(np.isin(labels[mask], FAMILIES[fam][0]))
                ones = np.ones(rows.size * len(whole))
                cols = np.repeat(whole, rows.size)
                W = W + sp.csr_matrix((ones, (np.tile(rows, len(whole)), cols)), shape=W.shape)
        return W.tocsr()

    def multipliers(self, kind: str) -> np.ndarray:
        """Stiffness multiplier of every bar (``"truss"``) or hinge (``"rotation"``), ``(m,)``."""
        net = self.network
        labels = net.bar_family if kind == "truss" else net.hinge_family
        out = np.ones(labels.size)
        for t, W in zip(self.terms, self._weights):
            if t.kind == kind:
                out[np.isin(labels, t.name.split("+"))] = 1.0 + W @ (self._values - 1.0)
        return out

    def with_params(self, params: Mapping[str, float]) -> DefectModel:
        """Same network, extensions, factors and sparsity pattern with new parameters."""
        new = DefectModel(
            self.network,
            {**self.params, **dict(params)},
            self.family_parameters,
            self._base_laws,
            self._base_terms,
            self.parametric_laws,
            self.factors,
        )
        new._pattern = self._pattern
        return new

    def force_parameter_derivatives(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """``∂f/∂p`` ``(n_dof,)`` at fixed ``q``: base stiffnesses, factors and the extensions'."""
        q = np.asarray(q, dtype=float)
        out = super().force_parameter_derivatives(q)
        n = self.n_dof
        D = sp.csr_matrix((n, len(self.factors)))
        for t, W in zip(self.terms, self._weights):
            if t.parameter is None:
                continue
            v = t.evaluate(q, order=1)
            labels = t.parameter_labels()
            base = np.array([float(self.params[str(p)]) for p in labels])
            m = t.k / base
            for p in map(str, np.unique(labels)):
                # SpringModel took f_e / (m k) per unit k; the base stiffness scales m k
                sel = labels == p
                scale = (m[sel] - 1.0) / (m[sel] * base[sel])
                unit = v.force[sel] * scale[:, None]
                if np.any(unit):
                    out[p] = out[p] + _assemble(v.dofs[sel], unit, n)
            if W.nnz:
                # ∂f_e/∂f_c = w_c f_e / m: element forces scattered to dofs, times the weights
                mi, nd = v.force.shape
                U = sp.csr_matrix(
                    (
                        (v.force / m[:, None]).ravel(),
                        (v.dofs.ravel(), np.repeat(np.arange(mi), nd)),
                    ),
                    shape=(n, mi),
                )
                D = D + U @ W
        D = D.toarray()  # (n_dof, n_factors): the solver stacks the columns anyway
        for k, name in enumerate(self.factors):
            out[name] = D[:, k]
        return out

    def _family_terms(self, family: str):
        """Hookean terms of ``family`` at their defect stiffness (for law coefficients)."""
        net = self.network
        out = []
        for t in super()._family_terms(family):
            mult = self.multipliers(t.kind)
            labels = net.bar_family if t.kind == "truss" else net.hinge_family
            out.append(t.with_stiffness(t.k * mult[labels == family]))
        return out


def _assemble(dofs: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    return np.bincount(dofs.ravel(), weights=values.ravel(), minlength=n)


@dataclass(frozen=True)
class DefectSpec(PhysicsSpec):
    """Stiffness factors of some cells of some specimens on top of a base model.

    Attributes
    ----------
    factors
        Factor names (``f_pin@B1[3,4]``, see the module docstring); a specimen
        named in none of them is simulated with the base model.
    base
        The model the defects sit on (default the paper's model); its laws,
        extra terms and clamp augmentation are used as they are.
    bounds
        ``(start, lower, upper)`` of every factor.
    """

    name: str = "local_defect"
    factors: tuple[str, ...] = ()
    base: PhysicsSpec = field(default_factory=PhysicsSpec)
    bounds: Bounds = FACTOR_BOUNDS

    def __post_init__(self) -> None:
        object.__setattr__(self, "factors", tuple(self.factors))
        for n in self.factors:
            parse_factor_name(n)
        if len(set(self.factors)) != len(self.factors):
            raise DefectError("a defect factor is listed twice")
        clash = set(self.factors) & set(self.base.extra_defaults)
        if clash:
            raise DefectError(f"factor names clash with the base model's parameters: {clash}")

    @property
    def extra_defaults(self) -> dict[str, Bounds]:
        return {**self.base.extra_defaults, **{n: tuple(self.bounds) for n in self.factors}}

    def parametric_laws(self, experiment: Experiment) -> dict[str, ParametricLaw]:
        return self.base.parametric_laws(experiment)

    def extra_terms(self, experiment: Experiment) -> list:
        return self.base.extra_terms(experiment)

    def augment(self, experiment: Experiment) -> ClampSetup | None:
        return self.base.augment(experiment)

    def of(self, experiment: str) -> tuple[str, ...]:
        """The factors of one specimen."""
        return tuple(n for n in self.factors if parse_factor_name(n)[1] == experiment)

    def prepare(self, experiment, params):
        """As :meth:`PhysicsSpec.prepare`, with the factors of this specimen in the model."""
        p = self.resolve(params)
        sim, model, setup = self.base.prepare(experiment, p)
        own = self.of(sim.name)
        if not own:
            return sim, model, setup
        if type(model) is not PhysicsModel:
            raise DefectError(
                f"{self.name}: the base model {self.base.name!r} builds a "
                f"{type(model).__name__}; defects sit on a PhysicsModel (laws, extra terms, "
                "a compliant clamp)"
            )
        return sim, DefectModel.extend(model, own, {n: p[n] for n in own}), setup
