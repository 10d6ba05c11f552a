"""Synthetic recordings with one concealed piece of physics (to prove the diagnosis).

Each effect is generated with a *different* formulation or discretisation than
the candidate the diagnosis fits, so a diagnosis cannot succeed by re-running
the generator:

==========================  ==========================================================
effect                      generator (candidate fitted by the diagnosis)
==========================  ==========================================================
``"self_contact"``          penalty potential ``(t − d)³/(3t)``, its own thickness,
                            solved on the dense 240-sample path (candidate: barrier
                            potential, thickness 1 mm, 20-step cost path)
``"nonlinear_extension"``   exponential law ``k sinh(a s)/a`` (candidate: cubic)
``"clamp_compliance"``      post-hoc displacement map ``u = v + δ(F(v))`` of a
                            baseline path at ~600 specimen displacements, then
                            interpolated; ``δ(F) = F / (k (1 + β|F|/F_ref))`` may
                            stiffen slightly (candidate: exact augmented series
                            spring of constant stiffness)
``"none"``                  the baseline model (control)
==========================  ==========================================================

Records are sampled like :func:`~bipanto.identification.synthesize` does (jittered
grid, Gaussian load-cell noise, all cell vertices at ``u_max/4 … u_max`` with DIC
noise); the provenance says ``synthetic = true`` but not what was concealed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from ..experiments import PRESETS
from ..experiments.presets import EPS
from ..experiments.recordings import DataSet, Recording
from ..identification.tasks import experiment_for
from ..modelspec import BaseSpec, ModelSpec
from ..physics import NonlinearExtensionSpec, SelfContactSpec
from .recordings import jittered_grid, synthesize, vertex_shapes

EFFECTS = ("self_contact", "nonlinear_extension", "clamp_compliance", "none")
#: default generating settings per effect
DEFAULT_SETTINGS: dict[str, dict[str, float | str]] = {
    "self_contact": {"potential": "penalty", "thickness": 0.7, "k_c": 40.0},
    "nonlinear_extension": {"form": "exponential", "strain_scale": 0.05, "c_e": 1.2},
    "clamp_compliance": {"k_clamp": 25.0, "beta": 0.0, "f_ref": 50.0},
    "none": {},
}
SHAPE_FRACTIONS = (0.25, 0.5, 0.75, 1.0)


class ConcealedError(ValueError):
    """Unknown effect or inconsistent generating settings."""


@dataclass(frozen=True)
class Concealment:
    """What a concealed data set was made with (the truth, kept out of the data).

    Attributes
    ----------
    effect
        One of :data:`EFFECTS`.
    base
        Base stiffnesses ``k_e`` (N/mm), ``k_r1``, ``k_r2`` (N·mm/rad).
    settings
        Generating settings of the effect (see :data:`DEFAULT_SETTINGS`).
    experiments
        Preset names.
    u_max
        Largest displacement per experiment, mm.
    seed, samples, noise_N, shape_noise_mm
        Sampling of the records.
    """

    effect: str
    base: dict[str, float]
    settings: dict[str, float | str] = field(default_factory=dict)
    experiments: tuple[str, ...] = ("A1", "B1", "A2", "B2", "A3")
    u_max: float = 50.0
    seed: int = 0
    samples: int = 240
    noise_N: float = 0.025
    shape_noise_mm: float = 0.02

    def __post_init__(self) -> None:
        if self.effect not in EFFECTS:
            raise ConcealedError(f"unknown effect {self.effect!r}; known: {', '.join(EFFECTS)}")
        unknown = set(self.settings) - set(DEFAULT_SETTINGS[self.effect])
        if unknown:
            raise ConcealedError(f"{self.effect}: unknown setting(s) {sorted(unknown)}")
        bad = [n for n in self.experiments if n not in PRESETS]
        if bad:
            raise ConcealedError(f"unknown experiment preset(s) {bad}")
        object.__setattr__(
            self, "settings", {**DEFAULT_SETTINGS[self.effect], **dict(self.settings)}
        )
        object.__setattr__(self, "experiments", tuple(self.experiments))

    def to_dict(self) -> dict:
        """JSON-ready truth."""
        d = asdict(self)
        d["experiments"] = list(self.experiments)
        return d

    @classmethod
    def from_dict(cls, d: Mapping) -> Concealment:
        """Inverse of :meth:`to_dict`."""
        kw = dict(d)
        kw["experiments"] = tuple(kw.get("experiments", cls.experiments))
        return cls(**kw)


def generating_spec(c: Concealment) -> tuple[ModelSpec, dict[str, float]]:
    """The spec and parameters of the (non-clamp) generator of ``c``."""
    s = c.settings
    if c.effect == "self_contact":
        spec = SelfContactSpec(thickness=float(s["thickness"]), potential=str(s["potential"]))
        return spec, {**c.base, "k_c": float(s["k_c"])}
    if c.effect == "nonlinear_extension":
        spec = NonlinearExtensionSpec(
            form=str(s["form"]),
            strain_scale=float(s["strain_scale"]),
            c_e=(float(s["c_e"]), -math.inf, math.inf),
        )
        return spec, {**c.base, "c_e": float(s["c_e"])}
    return BaseSpec(), dict(c.base)


def _source(c: Concealment, k: int) -> str:
    return (
        f"synthetic, not measured: scripts/make_concealed.py, seed {c.seed + k}; "
        f"{c.samples} samples on a jittered grid to {c.u_max:g} mm with Gaussian force noise "
        f"sigma={c.noise_N:g} N; vertices at u_max/4..u_max with sigma={c.shape_noise_mm:g} "
        "mm. The generating model is concealed (for testing model diagnosis)."
    )


def make_dataset(c: Concealment) -> DataSet:
    """The recordings of ``c`` (one per experiment, in ``c.experiments`` order)."""
    recs = []
    for k, name in enumerate(c.experiments):
        kind, rows, cols, reinforced = PRESETS[name]
        shape_u = [c.u_max * f for f in SHAPE_FRACTIONS]
        if c.effect == "clamp_compliance":
            rec = _clamp_recording(c, name, c.seed + k, shape_u)
        else:
            spec, params = generating_spec(c)
            rec = synthesize(
                name,
                kind,
                rows,
                cols,
                params,
                c.u_max,
                eps_mm=EPS,
                reinforced=reinforced,
                n_samples=c.samples,
                noise_N=c.noise_N,
                shape_displacements=shape_u,
                shape_noise_mm=c.shape_noise_mm,
                seed=c.seed + k,
                spec=spec,
            )
        recs.append(replace(rec, provenance={"source": _source(c, k), "synthetic": True}))
    return DataSet(tuple(recs))


def clamp_offset(force: np.ndarray, k_clamp: float, beta: float, f_ref: float) -> np.ndarray:
    """Clamp deflection ``δ(F) = F / (k (1 + β|F|/F_ref))``, mm (β > 0: stiffening)."""
    f = np.asarray(force, dtype=float)
    return f / (k_clamp * (1.0 + beta * np.abs(f) / f_ref))


def _clamp_recording(c: Concealment, name: str, seed: int, shape_u: Sequence[float]) -> Recording:
    """Baseline specimen path mapped to machine displacements ``u = v + δ(F(v))``."""
    kind, rows, cols, reinforced = PRESETS[name]
    rng = np.random.default_rng(seed)
    grid = jittered_grid(c.u_max, c.samples, 0.4, rng)
    probe = Recording(name, kind, rows, cols, EPS, grid, np.zeros_like(grid), reinforced=reinforced)
    exp = experiment_for(probe.build_args)
    s = c.settings
    v = np.linspace(0.0, c.u_max, 601)[1:]
    res = BaseSpec().simulate(exp, c.base, v)
    F = np.r_[0.0, res.force]
    V = np.r_[0.0, v]
    U = V + clamp_offset(F, float(s["k_clamp"]), float(s["beta"]), float(s["f_ref"]))
    if np.any(np.diff(U) <= 0):
        raise ConcealedError(f"{name}: the clamp map u(v) is not monotone; raise k_clamp")
    force = np.interp(grid, U, F) + rng.normal(0.0, c.noise_N, grid.size)
    force[0] = rng.normal(0.0, c.noise_N)
    X = np.concatenate([exp.network.X[None], res.positions], axis=0)
    at = []
    for u in shape_u:
        vs = float(np.interp(u, U, V))
        kk = int(np.clip(np.searchsorted(V, vs) - 1, 0, V.size - 2))
        w = (vs - V[kk]) / (V[kk + 1] - V[kk])
        at.append((1 - w) * X[kk] + w * X[kk + 1])
    shapes = vertex_shapes(exp.network, shape_u, at, c.shape_noise_mm, rng)
    return Recording(
        name,
        kind,
        rows,
        cols,
        EPS,
        grid,
        force,
        reinforced=reinforced,
        shapes=shapes,
        provenance={"synthetic": True},
    )
