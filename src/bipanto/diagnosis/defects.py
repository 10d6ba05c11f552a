"""Print defects located to the cell: a sparse search over per-cell stiffness factors.

:func:`find_defects` takes a fitted model and looks, specimen by specimen, for
cells whose springs of one family are stiffer or softer than nominal
(:mod:`bipanto.physics.defects`):

1. **Residuals, whitened**: every recorded force sample ``(F_sim − F)/σ_F``
   and every DIC vertex coordinate ``(x_sim − x)/σ_x`` (:class:`FieldSettings`).
2. **Sensitivities** of all of them to every per-cell factor (rows × columns ×
   families columns, 243 on a 9×9 sheet) and to the base stiffnesses, from one
   solve of the path: the implicit derivative with the factorised tangent, not a
   refit per cell.
3. **Sparse estimate** by greedy forward selection (orthogonal matching pursuit)
   on the linearised model ``r + J Δθ`` in ``θ = ln f``; the base stiffnesses are
   always in; a cell enters while it lowers ``χ²`` by more than the extended BIC
   penalty ``ln n + 2 ln p`` for ``p`` candidate columns (Chen & Chen,
   *Biometrika* 95 (2008) 759–771), which the largest of ``p`` pure-noise gains
   exceeds with small probability: the data, not a tuning constant, set how
   many cells are flagged.
4. **Refit** of the flagged factors jointly with the shared base stiffnesses on
   the whole data set by :func:`~bipanto.identification.fit` (bounded
   Levenberg–Marquardt), against the baseline refitted on the same residuals;
   **acceptance** beyond noise by :func:`~.selection.compare`.

Without ``shapes.csv`` a specimen's force curve alone cannot say *which* cell
(many cells move the force alike); the search then returns a specimen-level
:class:`Finding` saying so.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import ClassVar

import numpy as np
from scipy import stats

from ..experiments.recordings import DataSet, Recording
from ..identification.cost import DenseSettings, DenseTarget
from ..identification.evaluator import Evaluator
from ..identification.executors import Executor
from ..identification.optimize import LMOptions, fit
from ..identification.parameters import Parameter, Parameters
from ..identification.result import FitResult
from ..identification.stats import MAD_TO_SD
from ..modelspec import BaseSpec, ModelSpec
from ..physics.defects import (
    FAMILIES,
    DefectSpec,
    all_factor_names,
    factor_name,
    parse_factor_name,
)
from ..physics.instrument import InstrumentSpec, instrument_name
from ..physics.spec_base import PhysicsSpec
from ..solver.options import NewtonOptions
from .selection import Comparison, compare

#: at most this many cells flagged per specimen and search
MAX_CELLS = 4
#: path increments of the search and refit solves; forces are splined between states
#: (on the blind A1/B1 sets the whitened residuals differ from 80 increments by < 0.003
#: at 20, < 2e-4 at 40)
STEPS = 20
#: a defect changes its cell's stiffness at least by this factor, up or down: smaller
#: factors, however significant, are what an imperfect global law or the model's own
#: approximations leave (on freeform-saturating a parametric pin law leaves a corner
#: cell of A3 at ×1.013 ± 0.003; the weakest defect of the blind sets, a bar at 8 %
#: of its section, is ×0.70 on its cell)
RELEVANT = 1.25
#: the positions of a specimen are searched for defects only when, with the flagged
#: cells in, their RMS residual is at most this multiple of their robust (MAD) scale
#: σ_x: white noise gives about 1 (0.73–1.13 on the blind defect and control sets), a
#: model that misses the positions everywhere more (1.59–2.89 on openworld-contact-clamp,
#: whose contact the fitted candidate only approximates)
ADEQUATE = 1.3


@dataclass(frozen=True)
class Defect:
    """A located defect: the springs of ``family`` in ``cell`` of ``experiment`` scaled.

    Attributes
    ----------
    experiment
        Specimen name.
    cell
        ``(row, col)`` of the cell (row 0 at the bottom, column 0 at the left clamp).
    family
        ``"bar"``, ``"pin"`` or ``"bend"`` (:data:`~bipanto.physics.defects.FAMILIES`).
    factor
        Fitted stiffness factor (1 nominal; ≫ 1 fused, ≪ 1 weak or broken).
    stderr
        Its standard error (NaN before the refit).
    """

    experiment: str
    cell: tuple[int, int]
    family: str
    factor: float
    stderr: float = math.nan

    @property
    def parameter(self) -> str:
        """The factor's parameter name, e.g. ``f_pin@B1[3,4]`` (``[*]``: cell ``(-1, -1)``)."""
        return factor_name(self.family, self.experiment, *self.cell)

    def where(self, rows: int, cols: int) -> str:
        """The cell in the specimen's own terms, counted from 1 (``[*]``: the whole specimen)."""
        if self.cell == (-1, -1):
            return "the whole specimen (no cell: no DIC positions)"
        i, j = self.cell
        return (
            f"row {i + 1} of {rows} counted from the bottom edge, column {j + 1} of {cols} "
            "counted from the fixed (left) clamp"
        )

    def describe(self, rows: int, cols: int) -> str:
        """One report line: specimen, cell (:meth:`where`), family, factor and direction."""
        what = {"bar": "bars", "pin": "pins", "bend": "fibre-bending springs"}[self.family]
        kind = "stiffer (fused?)" if self.factor > 1 else "softer (weak or broken?)"
        return (
            f"{self.experiment}, cell {list(self.cell)} = {self.where(rows, cols)}: {what} "
            f"×{self.factor:.3g} ± {self.stderr:.2g}, {kind}"
        )

    def to_dict(self) -> dict:
        """``{experiment, cell: [row, col], family, factor, stderr}``."""
        return {
            "experiment": self.experiment,
            "cell": list(self.cell),
            "family": self.family,
            "factor": self.factor,
            "stderr": self.stderr,
        }


@dataclass(frozen=True)
class Finding:
    """A specimen-level finding the search cannot locate to a cell (e.g. no DIC).

    ``family``, ``factor`` and ``stderr`` give the specimen-wide factor
    (``f_<family>@<experiment>[*]``) that the refit accepted, if any: it keeps the
    specimen from biasing the shared base stiffnesses.
    """

    experiment: str
    message: str
    rms_ratio: float
    p_value: float
    family: str = ""
    factor: float = math.nan
    stderr: float = math.nan


@dataclass
class DefectSearch:
    """What :func:`find_defects` found.

    Attributes
    ----------
    defects
        Accepted defects with their refitted factors (empty if none is accepted).
    flagged
        Cells the sparse search flagged, with the linearised factor estimate.
    findings
        Specimen-level findings (force beyond noise where there is no DIC).
    warnings
        Missing DIC vertices or frames, by experiment.
    shape_sigma
        DIC noise σ_x per experiment used for whitening, mm.
    comparison
        The flagged model against the baseline (``None`` when nothing was flagged).
    refit, baseline
        The defect refit and the baseline refitted on the same residuals.
    accepted
        Whether the defect model is accepted beyond noise.
    gains
        Per experiment the ``χ²`` drop of each selection step (search diagnostics).
    residual_map
        Per experiment with DIC, ``(rows + 1, cols + 1)`` RMS over frames of the
        vertex position residual of the fitted model before the search, mm (NaN
        where a vertex was never tracked).
    wall_s
        Wall time of the search and refits, s.
    adequacy
        Per experiment with DIC, the RMS position residual over σ_x once the
        flagged cells are in (above :data:`ADEQUATE`: not searched).
    """

    defects: list[Defect]
    flagged: list[Defect]
    findings: list[Finding]
    warnings: list[str]
    shape_sigma: dict[str, float]
    comparison: Comparison | None = None
    refit: FitResult | None = None
    baseline: FitResult | None = None
    accepted: bool = False
    gains: dict[str, list[float]] = field(default_factory=dict)
    residual_map: dict[str, np.ndarray] = field(default_factory=dict)
    wall_s: float = 0.0
    adequacy: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict:
        """``{"defects": [...], "findings": [...], "warnings": [...], ...}`` for diagnosis.json."""
        return {
            "defects": [d.to_dict() for d in self.defects],
            "flagged": [d.to_dict() for d in self.flagged],
            "findings": [f.__dict__ for f in self.findings],
            "warnings": list(self.warnings),
            "shape_sigma_mm": dict(self.shape_sigma),
            "adequacy": dict(self.adequacy),
            "accepted": self.accepted,
            "rms_ratio": self.refit.statistics.rms_ratio if self.refit else math.nan,
            "wall_s": self.wall_s,
        }


# -- residuals: forces and DIC positions, whitened -------------------------------------------
@dataclass(frozen=True)
class FieldSettings:
    """Residual kind of the defect search: forces and DIC vertex positions, whitened.

    For the :class:`~bipanto.identification.evaluator.Evaluator` (``kind =
    "dense"``); residuals of one experiment are its DIC coordinates
    ``(x_sim − x)/σ_x`` first, then its force samples ``(F_sim − F)/σ_F``.

    Attributes
    ----------
    sigma
        Force noise σ_F per experiment, N.
    shape_sigma
        DIC noise σ_x per experiment, mm (absent: force only).
    steps
        Equal path increments (plus the DIC displacements); forces are splined.
    options
        Newton options.
    shift
        Grip slack per experiment, mm: its DIC frames are at the specimen
        displacement ``u − u_slack`` (:mod:`~bipanto.physics.instrument`).
    """

    sigma: Mapping[str, float]
    shape_sigma: Mapping[str, float] = field(default_factory=dict)
    steps: int = STEPS
    options: NewtonOptions | None = None
    shift: Mapping[str, float] = field(default_factory=dict)
    fd_step: float = 1e-5
    fd_scheme: str = "forward"
    kind: ClassVar[str] = "dense"
    fd_floor: ClassVar[float] = 1e-3

    def target(self, rec: Recording) -> FieldTarget:
        """The target of a recording: its dense force target plus the DIC samples."""
        slack = self.shift.get(rec.name, 0.0)
        if rec.shapes is not None and slack > 0:
            d = rec.shapes.displacement
            d = np.where(d > 0, np.maximum(d - slack, 1e-3 * rec.u_max), d)
            rec = replace(rec, shapes=replace(rec.shapes, displacement=d))
        dense = DenseSettings(self.sigma, self.steps, self.options).target(rec)
        nodes, idx, xy, su = np.zeros(0, int), np.zeros(0, int), np.zeros((0, 2)), np.zeros(0)
        origin = np.zeros(2)
        sx = self.shape_sigma.get(rec.name)
        if rec.shapes is not None and sx is not None:
            sh, net, path = rec.shapes, rec.experiment().network, dense.path
            keep = sh.displacement > 0
            nodes, xy, su = sh.nodes(net)[keep], sh.xy[keep], sh.displacement[keep]
            idx = np.clip(np.searchsorted(path, su - 1e-9 * rec.u_max), 0, path.size - 1)
            origin = net.X[net.vertex(0, 0)].astype(float)
        return FieldTarget(dense, nodes, idx, xy, origin, float(sx or 1.0), np.repeat(su, 2))

    def to_dict(self) -> dict[str, object]:
        """JSON-ready description."""
        return {
            "kind": "field",
            "sigma": dict(self.sigma),
            "shape_sigma": dict(self.shape_sigma),
            "steps": self.steps,
        }


@dataclass(frozen=True, eq=False)
class FieldTarget:
    """One experiment's forces (its :class:`~bipanto.identification.cost.DenseTarget`)
    and DIC positions (see :class:`FieldSettings`).

    ``u`` is the displacement of every residual (DIC ones first), so the
    hold-out of the largest displacements covers both kinds.
    """

    dense: DenseTarget
    shape_nodes: np.ndarray
    shape_index: np.ndarray
    shape_xy: np.ndarray
    shape_origin: np.ndarray
    shape_sigma: float
    u_shape: np.ndarray
    keep = np.zeros(0, int)
    inspect = None

    name = property(lambda self: self.dense.name)
    build_args = property(lambda self: self.dense.build_args)
    path = property(lambda self: self.dense.path)
    measured = property(lambda self: self.dense.measured)
    sigma = property(lambda self: self.dense.sigma)
    f_max = property(lambda self: self.dense.f_max)

    @property
    def weight(self) -> float:
        """1 when DIC positions are compared (so finite differences include them)."""
        return 1.0 if self.shape_nodes.size else 0.0

    @property
    def u(self) -> np.ndarray:
        """Displacement of each residual, mm."""
        return np.r_[self.u_shape, self.dense.u]

    def finer(self) -> None:
        """No retry on a finer path."""
        return None

    def compare(self, force, shape_xy, dforce, dshape, names, forces=None) -> tuple:
        """``(F_sim at the samples, residuals, ∂r/∂p or None)`` of one simulation;
        ``forces`` compares the forces instead of the dense target (an instrument's map)."""
        sim, rf, jf = (forces or self.dense.compare)(force, None, dforce, None, names)
        rx = ((shape_xy - self.shape_origin - self.shape_xy) / self.shape_sigma).ravel()
        if not names:
            return sim, np.r_[rx, rf], None
        Jx = np.stack([np.asarray(dshape[n]).ravel() for n in names], axis=1) / self.shape_sigma
        return sim, np.r_[rx, rf], np.vstack([Jx.reshape(rx.size, len(names)), jf])


def with_factors(spec, factors: Sequence[str]):
    """``spec`` with per-cell factors (:class:`~bipanto.physics.defects.DefectSpec` on
    its physics, behind its instrument when it has one; the paper's model for a
    :class:`~bipanto.modelspec.BaseSpec`)."""
    if isinstance(spec, InstrumentSpec):
        return replace(spec, physics=with_factors(spec.physics, factors))
    return DefectSpec(
        factors=tuple(factors), base=spec if isinstance(spec, PhysicsSpec) else PhysicsSpec()
    )


def fitted_slack(params: Mapping[str, float], names: Sequence[str]) -> dict[str, float]:
    """Fitted grip slack per experiment (clipped at 0 as the instrument does), mm."""
    return {n: max(float(params.get(instrument_name("u_slack", n), 0.0)), 0.0) for n in names}


def shape_warnings(rec: Recording) -> list[str]:
    """Missing vertices or frames of a recording's ``shapes.csv`` (one line each)."""
    if rec.shapes is None:
        return []
    sh = rec.shapes
    n1, m1 = rec.rows + 1, rec.columns + 1
    frames = np.unique(sh.displacement[sh.displacement > 0])
    out = []
    every = {(i, j) for i in range(n1) for j in range(m1)}
    for u in frames:
        m = sh.displacement == u
        miss = sorted(every - set(zip(sh.row[m].tolist(), sh.col[m].tolist())))
        if miss:
            shown = ", ".join(f"({i}, {j})" for i, j in miss[:6]) + (
                " ..." if len(miss) > 6 else ""
            )
            out.append(
                f"{rec.name} shapes.csv: {len(miss)} of {n1 * m1} vertices missing at "
                f"{u:g} mm: {shown}; the search uses the others"
            )
    if frames.size < 2:
        out.append(
            f"{rec.name} shapes.csv: DIC at {frames.size} displacement(s) only; "
            "cells are located from what there is"
        )
    return out


# -- the search --------------------------------------------------------------------------------
def _omp(r: np.ndarray, J0: np.ndarray, Jc: np.ndarray, max_cells: int):
    """Greedy forward selection of columns of ``Jc`` with ``J0`` always in.

    Returns ``(chosen column indices, Δθ of the chosen, χ² gains)``; a column
    enters while its gain exceeds the extended BIC penalty ``ln n + 2 ln p``.
    """
    n, p = Jc.shape
    penalty = math.log(n) + 2.0 * math.log(max(p, 2))
    norms = np.linalg.norm(Jc, axis=0)
    usable = norms > 1e-12 * max(float(norms.max(initial=0.0)), 1e-300)
    chosen: list[int] = []
    gains: list[float] = []
    while len(chosen) < max_cells:
        A = np.hstack([J0, Jc[:, chosen]])
        Q, _ = np.linalg.qr(A)
        res = r - Q @ (Q.T @ r)
        R = Jc - Q @ (Q.T @ Jc)
        rn = np.einsum("ij,ij->j", R, R)
        ok = usable & (rn > 1e-10 * norms**2)
        ok[chosen] = False
        gain = np.where(ok, (R.T @ res) ** 2 / np.where(ok, rn, 1.0), 0.0)
        j = int(np.argmax(gain))
        if not gain[j] > penalty:
            break
        chosen.append(j)
        gains.append(float(gain[j]))
    A = np.hstack([J0, Jc[:, chosen]])
    step, *_ = np.linalg.lstsq(A, -r, rcond=None)
    return chosen, step[J0.shape[1] :], gains


def find_defects(
    dataset: DataSet,
    fit_params: Mapping[str, float] | FitResult,
    sigma: Mapping[str, float],
    *,
    shape_sigma: Mapping[str, float] | None = None,
    spec: PhysicsSpec | None = None,
    families: Sequence[str] = tuple(FAMILIES),
    alpha: float = 0.01,
    m: int = 1,
    max_cells: int = MAX_CELLS,
    steps: int = STEPS,
    refit: bool = True,
    iterations: int = 10,
    executor: Executor | None = None,
) -> DefectSearch:
    """Locate print defects to the cell and refit them (see the module docstring).

    Contract for the diagnosis pipeline: call it after the model fit (baseline or
    accepted joint model, ``spec`` its :class:`~bipanto.physics.spec_base.PhysicsSpec`)
    with that fit's parameters and the record noise; put
    ``result.to_dict()["defects"]`` into ``diagnosis.json`` as ``defects`` and
    ``"local_defect"`` into the verdict when ``result.accepted and result.defects``;
    pass ``result.findings`` (specimens without DIC: a message, and the
    specimen-wide factor the refit kept, if any), ``result.warnings`` and
    ``Defect.describe()`` lines to the report; the refit is ``result.refit`` (spec
    :class:`~bipanto.physics.defects.DefectSpec`, name ``"local_defect"``), tested
    against ``result.baseline``; both are fitted on forces *and* DIC positions
    (:class:`FieldSettings`), so their statistics are not comparable with the
    force-only dense χ² of the other candidates. Nothing is written and no
    process pool is opened.

    Parameters
    ----------
    dataset
        The recordings.
    fit_params
        Fitted parameters of ``spec`` (a mapping or a :class:`FitResult`).
    sigma
        Force noise σ_F per experiment, N (e.g. ``estimate_noise`` of each record).
    shape_sigma
        DIC noise σ_x per experiment, mm; default estimated from each specimen's
        residual positions after the sparse fit (normalised MAD, so a few
        defective vertices do not inflate it).
    spec
        The model the defects sit on (default the paper's model).
    families
        Defect families searched (:data:`~bipanto.physics.defects.FAMILIES`).
    alpha, m
        Family-wise level and number of tests for :func:`~.selection.compare`
        (Bonferroni ``α/m``).
    max_cells
        Cells flagged at most per specimen.
    steps
        Path increments of the solves.
    refit
        Refit and test the flagged cells (``False``: the search only).
    iterations
        Levenberg–Marquardt steps of each refit.
    executor
        Where the solves run (default serial).

    Returns
    -------
    DefectSearch
    """
    t0 = time.perf_counter()
    base = spec or PhysicsSpec()
    values = dict(fit_params.values if isinstance(fit_params, FitResult) else fit_params)
    start = {k: float(values[k]) for k in base.parameters}
    fixed = list(start)  # always in the linearised fit: a cell explains only what they cannot
    scale = np.array([max(abs(start[k]), 1e-3) for k in fixed])
    fs = FieldSettings(sigma, {}, steps, shift=fitted_slack(start, dataset.names))
    bad = [f for f in families if f not in FAMILIES]
    if bad:
        raise ValueError(f"unknown defect families {bad}; known: {', '.join(FAMILIES)}")
    notes: list[str] = []
    flagged: list[Defect] = []
    findings: list[Finding] = []
    gains_of: dict[str, list[float]] = {}
    sx_of: dict[str, float] = {}
    maps: dict[str, np.ndarray] = {}
    adequacy: dict[str, float] = {}
    tests = len(families) * sum(r.shapes is None for r in dataset)  # columns searched
    for rec in dataset:
        notes += shape_warnings(rec)
        if rec.shapes is None or not np.any(rec.shapes.displacement > 0):
            found = _force_only(rec, base, start, fs, alpha, executor)
            findings += [found] if found is not None else []
            continue
        names = all_factor_names(rec.name, rec.rows, rec.columns, families)
        tests += len(names)
        dspec = with_factors(base, names)
        settings = replace(fs, shape_sigma={rec.name: 1.0})
        ev = Evaluator(dataset.subset([rec.name]), dspec, settings, executor).evaluate(
            {**start, **dict.fromkeys(names, 1.0)}, jacobian=[*fixed, *names]
        )
        if not ev.ok:
            notes.append(f"{rec.name}: the model fails at the fitted parameters; not searched")
            continue
        r = ev.vector()
        J = ev.matrix([*fixed, *names])
        J[:, : len(fixed)] *= scale  # relative coordinates
        nx = 2 * int(np.sum(rec.shapes.displacement > 0))
        maps[rec.name] = _vertex_map(rec, r[:nx])
        sx = (shape_sigma or {}).get(rec.name)
        if sx is None:
            # robust scale of the positions the base stiffnesses leave, then of those the
            # flagged cells leave too (a few defective vertices do not inflate a MAD)
            chosen: list[int] = []
            for _ in range(2):
                left = _residual_after(r, J, len(fixed), chosen)[:nx]
                sx = MAD_TO_SD * float(np.median(np.abs(left)))
                w = np.r_[np.full(nx, 1.0 / sx), np.ones(r.size - nx)][:, None]
                chosen, _, _ = _omp(r * w[:, 0], *np.hsplit(J * w, [len(fixed)]), max_cells)
        sx_of[rec.name] = float(sx)
        r[:nx] /= sx
        J[:nx] /= sx
        chosen, step, gains = _omp(r, *np.hsplit(J, [len(fixed)]), max_cells)
        gains_of[rec.name] = gains
        # a defect is local: once its cells are in, the positions are noise at σ_x; a
        # model that misses the positions everywhere would have cells absorb its misfit
        left = _residual_after(r, J, len(fixed), chosen)[:nx]
        adequacy[rec.name] = float(np.sqrt(np.mean(left**2)))
        if adequacy[rec.name] > ADEQUATE:
            notes.append(
                f"{rec.name}: the fitted model leaves systematic DIC residual everywhere (RMS "
                f"{adequacy[rec.name]:.3g} × the robust scale σ_x = {sx:.3g} mm after the "
                "best cells): not a local pattern, no cell located"
            )
            continue
        for j, d in zip(chosen, step):
            fam, exp, i, c = parse_factor_name(names[j])
            # a cell the linearised estimate leaves within RELEVANT is not refitted
            if abs(d) >= math.log(RELEVANT):
                flagged.append(Defect(exp, (i, c), fam, float(np.exp(np.clip(d, -4.6, 6.9)))))
    for f in findings:  # after the DIC specimens: their σ_x whiten their positions
        flagged += _specimen_factors(
            dataset, f.experiment, base, start, replace(fs, shape_sigma=sx_of), families, executor
        )
    out = DefectSearch([], flagged, findings, notes, sx_of, gains=gains_of, residual_map=maps)
    out.adequacy = adequacy
    for n in notes:
        warnings.warn(n, RuntimeWarning, stacklevel=2)
    if refit and flagged:
        # Bonferroni over the cells × families searched too: the refit tests the best of them
        m_all = max(m, 1) * tests
        refit_defects(dataset, out, start, sigma, base, alpha, m_all, steps, iterations, executor)
        whole = {d.experiment: d for d in out.defects if d.cell == (-1, -1)}
        out.defects = [d for d in out.defects if d.cell != (-1, -1)]
        for k, f in enumerate(out.findings):
            d = whole.get(f.experiment)
            if d is not None:
                msg = (
                    f"{f.message}; over the whole specimen its {d.family} family is "
                    f"×{d.factor:.3g} ± {d.stderr:.2g} (a specimen-level factor, refitted "
                    "with the shared stiffnesses)"
                )
                out.findings[k] = Finding(
                    f.experiment, msg, f.rms_ratio, f.p_value, d.family, d.factor, d.stderr
                )
    out.wall_s = time.perf_counter() - t0
    return out


def _vertex_map(rec: Recording, rx: np.ndarray) -> np.ndarray:
    """RMS over frames of ``|x_sim − x|`` per vertex ``(rows + 1, cols + 1)``, mm."""
    sh = rec.shapes
    keep = sh.displacement > 0
    shape = (rec.rows + 1, rec.columns + 1)
    flat = np.ravel_multi_index((sh.row[keep], sh.col[keep]), shape)
    sq = np.bincount(flat, np.sum(rx.reshape(-1, 2) ** 2, axis=1), shape[0] * shape[1])
    cnt = np.bincount(flat, minlength=shape[0] * shape[1])
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.sqrt(sq / cnt).reshape(shape)


def _residual_after(r: np.ndarray, J: np.ndarray, k: int, chosen: list[int]) -> np.ndarray:
    """Residual of the linearised least-squares fit of the first ``k`` and the chosen columns."""
    A = J[:, [*range(k), *(k + np.asarray(chosen, int))]]
    step, *_ = np.linalg.lstsq(A, -r, rcond=None)
    return r + A @ step


def _force_only(rec, base, start, settings, alpha, executor) -> Finding | None:
    """A specimen-level finding when a specimen without DIC misfits beyond noise."""
    ev = Evaluator(DataSet((rec,)), base, settings, executor).evaluate(start)
    r = ev.vector()
    chi2, n = float(r @ r), r.size
    p = float(stats.chi2.sf(chi2, n)) if math.isfinite(chi2) else 0.0
    if p >= alpha:
        return None
    msg = (
        f"{rec.name}: the force misfits beyond noise (RMS/σ = {math.sqrt(chi2 / n):.3g}, "
        f"p = {p:.2g}) but the recording has no DIC positions (shapes.csv): the force "
        "alone cannot locate a defect to a cell"
    )
    return Finding(rec.name, msg, math.sqrt(chi2 / n), p)


def _specimen_factors(dataset, experiment, base, start, settings, families, executor):
    """The family whose specimen-wide factor ``[*]`` best explains ``experiment``'s force.

    Linearised on the whole data set, with the shared base stiffnesses (alone, a
    specimen-wide factor is the same as the base stiffness of its family); the
    extended BIC decides, as for cells. Returns ``[]`` or one :class:`Defect`
    with cell ``(-1, -1)``.
    """
    names = [factor_name(f, experiment, -1, -1) for f in families]
    ev = Evaluator(dataset, with_factors(base, names), settings, executor).evaluate(
        {**start, **dict.fromkeys(names, 1.0)}, jacobian=[*start, *names]
    )
    if not ev.ok:
        return []
    J = ev.matrix([*start, *names])
    chosen, step, _ = _omp(ev.vector(), *np.hsplit(J, [len(start)]), 1)
    return [
        Defect(experiment, (-1, -1), families[j], float(np.exp(np.clip(d, -2.3, 2.3))))
        for j, d in zip(chosen, step)
    ]


def refit_defects(
    dataset: DataSet,
    search: DefectSearch,
    start: Mapping[str, float],
    sigma: Mapping[str, float],
    spec: PhysicsSpec | None = None,
    alpha: float = 0.01,
    m: int = 1,
    steps: int = STEPS,
    iterations: int = 10,
    executor: Executor | None = None,
) -> DefectSearch:
    """Refit ``search.flagged`` jointly with the base stiffnesses and test them (in place).

    Both the defect model and the baseline (no factors) are fitted by bounded
    Levenberg–Marquardt on the forces and DIC positions of every experiment. A
    flagged factor whose Wald z against 1 is not beyond noise (two-sided, at
    ``α/(m·q)`` for ``q`` factors) or that changes its cell by less than
    :data:`RELEVANT` (a specimen-wide factor, which dilutes a defect, by any amount)
    is dropped, least significant first, and the rest
    refitted; :func:`~.selection.compare` then tests what is left against the
    baseline (each factor passed to it as ``f − 1`` with null 0). Sets
    ``search.defects`` (most significant first), ``refit``, ``baseline``,
    ``comparison``, ``accepted``.
    """
    base = spec or PhysicsSpec()
    settings = FieldSettings(
        sigma, search.shape_sigma, steps, shift=fitted_slack(start, dataset.names)
    )
    lm = LMOptions(max_iterations=iterations, extra_step=1.5)
    kw = {"settings": settings, "lm": lm, "executor": executor}
    s0 = {k: float(start[k]) for k in base.parameters}
    bfit = fit(dataset, "levenberg-marquardt", Parameters.for_spec(base, s0), spec=base, **kw)
    names = [d.parameter for d in search.flagged]
    guess = {d.parameter: min(max(d.factor, 0.05), 50.0) for d in search.flagged}
    values = {**bfit.values, **guess}
    while names:
        # backward elimination: refit, drop the least significant factor unless it is
        # beyond noise at α/(m·q), refit without it (factors of one cell are correlated)
        dspec = with_factors(base, names)
        params = Parameters.for_spec(dspec, {k: values[k] for k in dspec.parameters})
        dfit = fit(dataset, "levenberg-marquardt", params, spec=dspec, **kw)
        values, se = dfit.values, dfit.stderr
        # a factor at a bound is no estimate (its Wald z has no normal law there)
        lo, hi = (math.log(b) for b in dspec.extra_defaults[names[0]][1:])
        z = {
            n: abs(values[n] - 1.0) / se[n]
            if se.get(n, 0) > 0
            and (n.endswith("[*]") or abs(math.log(values[n])) >= math.log(RELEVANT))
            and lo + 0.05 < math.log(values[n]) < hi - 0.05
            else 0.0
            for n in names
        }
        worst = min(names, key=z.get)
        if 2 * stats.norm.sf(z[worst]) < alpha / (max(m, 1) * len(names)):
            break
        # every irrelevant factor at once (each refit is a whole fit), else the worst
        names = [n for n in names if z[n] > 0] if z[worst] == 0 else names
        names = [n for n in names if n != worst]
    search.baseline = bfit
    if not names:
        search.defects, search.accepted = [], False
        return search
    order = sorted(names, key=lambda n: -z[n])
    shifted = {n: values[n] - 1.0 for n in names}
    cmp = compare(bfit.statistics, dfit.statistics, shifted, order, alpha, m)
    found = []
    for n in order if cmp.accepted else ():
        fam, exp, i, j = parse_factor_name(n)
        found.append(Defect(exp, (i, j), fam, float(values[n]), float(se.get(n, math.nan))))
    search.defects = found
    search.refit, search.comparison, search.accepted = dfit, cmp, cmp.accepted
    return search


# -- free-form law -------------------------------------------------------------------------
@dataclass
class FreeFormFit:
    """A free-form law fitted to the data (:func:`fit_freeform`).

    Attributes
    ----------
    record
        ``{family, strain, stiffness, band}``: the tangent stiffness ``k φ(|s|)``
        on a grid of the strain measure over the range the fits reach, and the
        half width of its 95 % band (delta method on the fit covariance), all lists.
    fit
        The chosen fit (spec :class:`~bipanto.physics.freeform.FreeFormSpec`).
    intervals
        Spline intervals chosen by cross-validation.
    cv
        Intervals -> mean held-out ``r²`` (each experiment predicted from the others).
    """

    record: dict
    fit: FitResult
    intervals: int
    cv: dict[int, float]


def fit_freeform(
    dataset: DataSet,
    springs: str,
    sigma: Mapping[str, float],
    start: Mapping[str, float] | FitResult,
    *,
    spec: ModelSpec | None = None,
    intervals: Sequence[int] = (1, 2, 3),
    sign: float | None = None,
    quantile: float = 0.95,
    steps: int = STEPS,
    iterations: int = 20,
    executor: Executor | None = None,
) -> FreeFormFit:
    """Fit a smooth monotone stiffness curve to one spring family (bars, pins or bending).

    Its smoothness (spline intervals) is chosen by leave-one-experiment-out
    cross-validation on the dense force records; the direction (stiffening or
    softening) by the sign of the cost gradient at the start. Call it when no
    parametric form reaches the noise, and beside an accepted one as a check
    (:func:`~bipanto.plotting.defects.freeform_plot`). The spline spans ``[0, x]``
    with ``x`` the ``quantile`` of the family's strains at the largest displacement
    of the fitted model. ``spec`` is the model the law sits on, with no law on
    ``springs`` (a :class:`~bipanto.physics.spec_base.PhysicsSpec`, or an
    :class:`~bipanto.physics.instrument.InstrumentSpec` around one; default the
    paper's model); ``start`` holds its fitted parameters.
    """
    from ..physics.freeform import FreeFormSpec
    from ..physics.spring_laws import SPRING_SETS

    values = dict(start.values if isinstance(start, FitResult) else start)
    base = spec if spec is not None and not isinstance(spec, BaseSpec) else PhysicsSpec()
    p0 = {k: float(values[k]) for k in base.parameters if k in values}

    def free(**kw) -> tuple[ModelSpec, FreeFormSpec]:
        """The free form on ``base`` (behind its instrument) and the free form itself."""
        inner = base.physics if isinstance(base, InstrumentSpec) else base
        inner = inner if isinstance(inner, PhysicsSpec) else PhysicsSpec()  # a BaseSpec
        ff = FreeFormSpec(springs=springs, base=inner, **kw)
        return (replace(base, physics=ff) if isinstance(base, InstrumentSpec) else ff), ff

    families = SPRING_SETS[springs][0]
    strains = []
    for rec in dataset:  # the strains the specimens reach at the largest displacement
        sim, model, _ = PhysicsSpec().prepare(rec.experiment(), p0)
        res = PhysicsSpec().simulate(sim, p0, [rec.u_max / 2, rec.u_max])
        q = res.positions[-1].ravel()
        for t in model.terms:
            if set(t.name.split("+")) & set(families):
                labels = sim.network.bar_family if t.kind == "truss" else sim.network.hinge_family
                fam = np.isin(labels[np.isin(labels, t.name.split("+"))], families)
                strains.append(np.abs(t.strain(q))[fam])
    # the spline spans the strains most springs reach; the few beyond (at clamps and
    # corners) see its end value, which the data could not pin down anyway
    reach = float(np.quantile(np.concatenate(strains), quantile))
    settings = DenseSettings(sigma, steps=steps)
    lm = LMOptions(max_iterations=iterations, extra_step=1.0)
    if sign is None:
        probe, ff = free(x_max=reach, intervals=1)
        ev = Evaluator(dataset, probe, settings, executor).evaluate(
            {**p0, **dict.fromkeys(ff.coefficients, 1e-3)}, ff.coefficients
        )
        sign = -1.0 if float(np.sum(ev.matrix(ff.coefficients).T @ ev.vector())) > 0 else 1.0
    fits, cv = {}, {}
    for n in intervals:
        model_spec, ff = free(x_max=reach, intervals=int(n), sign=float(sign))
        # coefficients in linear space from a moderate start: from ~0 in log space a
        # bounded step cannot reach a law that doubles the stiffness
        c0 = 0.3 if sign > 0 else 0.5 / (n + 1)
        own = Parameters.for_spec(base, p0)
        rows = [own[k] for k in own] + [
            Parameter(c, c0, *ff.extra_defaults[c][1:], log=False) for c in ff.coefficients
        ]
        fits[n] = fit(
            dataset, "levenberg-marquardt", Parameters(rows), spec=model_spec,
            settings=settings, lm=lm, executor=executor,
        )  # fmt: skip
        cv[n] = fits[n].statistics.holdout_loeo
    best = min(cv, key=lambda n: cv[n] if math.isfinite(cv[n]) else math.inf)
    f = fits[best]
    _, ff = free(x_max=reach, intervals=int(best), sign=float(sign))
    law, v = ff.law(f.values), f.values
    kname = FAMILIES[{"bars": "bar", "pins": "pin", "bending": "bend"}[springs]][1]
    s = np.linspace(0.0, reach, 41)
    I0 = law.basis(s)[0]
    phi = law.stiffness(s)
    # delta method on the stiffness and the law's coefficients (the others do not enter)
    idx = [j for j, nm in enumerate(f.varied) if nm == kname or nm in ff.coefficients]
    names = [f.varied[j] for j in idx]
    G = np.stack(
        [
            phi if nm == kname else v[kname] * sign * I0[:, ff.coefficients.index(nm)]
            for nm in names
        ],
        axis=1,
    )
    se = np.array([f.stderr.get(nm, math.nan) for nm in names])
    C = np.asarray(f.correlation, float)[np.ix_(idx, idx)] * np.outer(se, se)
    band = 1.96 * np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", G, C, G), 0.0))
    record = {
        "family": springs,
        "strain": s.tolist(),
        "stiffness": (v[kname] * phi).tolist(),
        "band": band.tolist(),
    }
    return FreeFormFit(record, f, int(best), cv)
