"""Instrument effects of one test: grip slack and a load-cell zero offset.

Every test is mounted and zeroed on its own, so each experiment has its own

* **grip slack** ``u_slack`` (mm, ≥ 0): the crosshead travels ``u_slack`` before
  the grips take up the specimen (the toe region of ASTM-style toe
  compensation); the specimen's displacement is ``v = max(u - u_slack, 0)``;
* **load-cell zero offset** ``f_offset`` (N): the cell reads ``F + f_offset``.

The machine then records::

    G(u) = F_sim(u - u_slack) + f_offset    for u > u_slack,
    G(u) = f_offset                         for u <= u_slack,

with ``F_sim`` the simulated force of the specimen along its own load path
(``F_sim(0) = 0``, the stress-free reference). These are maps of a *simulated
record* — a path of equilibria at specimen displacements ``v_j`` with forces
``F_j`` and parameter sensitivities ``∂F_j/∂p`` (a
:class:`~bipanto.solver.result.PathResult`) — not extra physics in the model.
Between the path's displacements the record is interpolated by a cubic spline
through ``(0, 0)`` and the ``(v_j, F_j)``; the spline is linear in the data, so
the same spline through ``∂F_j/∂p`` is exactly ``∂G/∂p`` of the interpolated
force, and its slope ``dF_sim/dv`` gives ``∂G/∂u_slack = -dF_sim/dv(u - u_slack)``
(the chain rule through the path's slope). At the path's own displacements
the spline reproduces ``F_j`` exactly, so a caller that simulates at
``v = u - u_slack`` (:meth:`Instrument.simulation_path`) pays no
interpolation error in ``G``; only the slope is a spline estimate there
(0.7 % on A1's 20-point cost path, 0.08 % on 41 points). A record that carries
the exact path slope ``extras["force_slope"]`` (``dF/dv`` per equilibrium,
N/mm, from the path solver's tangent) is interpolated by a cubic Hermite
spline instead, whose slope at the path's displacements is that exact one.

Example::

    import numpy as np
    from bipanto import PAPER_PARAMS, preset, simulate
    from bipanto.physics.instrument import Instrument
    inst = Instrument(u_slack=0.8, f_offset=0.05)
    u = np.linspace(2.5, 50, 20)
    path = simulate(preset("A1"), PAPER_PARAMS, inst.simulation_path(u), sensitivities=True)
    g = inst.response(u, path)      # g.force, g.force_u_slack, g.force_params["k_e"], ...

:class:`InstrumentSpec` puts a model spec behind the instruments of several
tests: parameters ``u_slack[A1]``, ``f_offset[B1]``, … (one per experiment and
kind), which the :class:`~bipanto.identification.evaluator.Evaluator` applies to
every simulated record through :meth:`InstrumentSpec.compare` — the solves
never see them, and their derivatives are those of :meth:`Instrument.response`
(no finite differences).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import partial
from types import SimpleNamespace

import numpy as np
from scipy.interpolate import CubicHermiteSpline, CubicSpline

#: instrument parameters, their units and default (start, lower, upper) for a fit
INSTRUMENT_PARAMETERS: dict[str, tuple[str, tuple[float, float, float]]] = {
    "u_slack": ("mm", (0.0, 0.0, 5.0)),
    "f_offset": ("N", (0.0, -2.0, 2.0)),
}
#: fit bounds of :class:`InstrumentSpec`: the slack's lower bound lies just below 0
#: so that it is optimised on a linear scale and can reach its null ``u_slack = 0``
#: (a log scale never does); the map clips negative values to 0
FIT_BOUNDS: dict[str, tuple[float, float, float]] = {
    "u_slack": (0.0, -0.05, 5.0),
    "f_offset": (0.0, -2.0, 2.0),
}


class InstrumentError(ValueError):
    """Bad instrument values or a simulated record that does not cover the request."""


@dataclass(frozen=True)
class InstrumentResponse:
    """What the machine records at its displacements ``u``, and the derivatives.

    Attributes
    ----------
    displacement : (n,) mm
        Machine (crosshead) displacements ``u``.
    specimen_displacement : (n,) mm
        ``v = max(u - u_slack, 0)``.
    engaged : (n,) bool
        ``u > u_slack`` (the specimen carries load).
    force : (n,) N
        ``G(u)``.
    force_u_slack : (n,) N/mm
        ``∂G/∂u_slack`` (``-dF_sim/dv`` where engaged, 0 in the toe).
    force_f_offset : (n,)
        ``∂G/∂f_offset`` (ones).
    force_params : dict name -> (n,)
        ``∂G/∂p`` of every model parameter the record has sensitivities for.
    slope : (n,) N/mm
        ``dF_sim/dv`` at ``v`` (0 in the toe).
    """

    displacement: np.ndarray
    specimen_displacement: np.ndarray
    engaged: np.ndarray
    force: np.ndarray
    force_u_slack: np.ndarray
    force_f_offset: np.ndarray
    force_params: dict[str, np.ndarray] = field(default_factory=dict)
    slope: np.ndarray | None = None

    def sensitivities(self) -> dict[str, np.ndarray]:
        """All derivatives by name: model parameters, ``u_slack`` and ``f_offset``."""
        return {**self.force_params, "u_slack": self.force_u_slack, "f_offset": self.force_f_offset}


@dataclass(frozen=True)
class Instrument:
    """Grip slack and load-cell offset of one test (see module docstring).

    Attributes
    ----------
    u_slack
        Crosshead travel before the specimen engages, mm (≥ 0).
    f_offset
        Load-cell zero offset, N.
    """

    u_slack: float = 0.0
    f_offset: float = 0.0

    def __post_init__(self) -> None:
        for name in ("u_slack", "f_offset"):
            v = getattr(self, name)
            if not isinstance(v, (int, float, np.floating, np.integer)) or not np.isfinite(v):
                raise InstrumentError(f"{name} must be a finite number, got {v!r}")
        if self.u_slack < 0:
            raise InstrumentError(
                f"u_slack must be >= 0 mm (crosshead travel before engagement), got {self.u_slack}"
            )
        object.__setattr__(self, "u_slack", float(self.u_slack))
        object.__setattr__(self, "f_offset", float(self.f_offset))

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> Instrument:
        """From ``params["u_slack"]`` and ``params["f_offset"]`` (absent: 0)."""
        return cls(float(params.get("u_slack", 0.0)), float(params.get("f_offset", 0.0)))

    def specimen_displacement(self, u: np.ndarray) -> np.ndarray:
        """``v = max(u - u_slack, 0)`` ``(n,)``, mm."""
        return np.maximum(np.asarray(u, dtype=float) - self.u_slack, 0.0)

    def simulation_path(self, u: np.ndarray) -> np.ndarray:
        """Specimen displacements to simulate for machine displacements ``u``.

        The engaged ``v = u - u_slack > 0``, unique and increasing — a valid
        path for :func:`bipanto.simulate`. Raises if no sample is engaged.
        """
        v = np.unique(self.specimen_displacement(u))
        v = v[v > 0]
        if v.size == 0:
            raise InstrumentError(
                f"no displacement beyond the slack u_slack = {self.u_slack:.4g} mm: "
                "nothing to simulate"
            )
        return v

    def response(self, u: np.ndarray, path) -> InstrumentResponse:
        """The recorded force ``G(u)`` of a simulated record and its derivatives.

        Parameters
        ----------
        u
            Machine displacements ``(n,)``, mm.
        path
            The simulated record along the specimen's own load path: anything
            with ``displacement`` ``(m,)`` (mm, increasing, > 0), ``force``
            ``(m,)`` (N) and ``force_sensitivity`` (``{name: (m,)}`` or ``None``),
            e.g. a :class:`~bipanto.solver.result.PathResult`. It must reach
            ``max(u) - u_slack``.

        Returns
        -------
        InstrumentResponse
        """
        u = np.asarray(u, dtype=float).reshape(-1)
        if not np.all(np.isfinite(u)):
            raise InstrumentError("machine displacements u must be finite (mm)")
        vj = np.asarray(path.displacement, dtype=float).reshape(-1)
        Fj = np.asarray(path.force, dtype=float).reshape(-1)
        sens = dict(getattr(path, "force_sensitivity", None) or {})
        if vj.size == 0 or vj.shape != Fj.shape:
            raise InstrumentError(
                f"simulated record needs displacement and force of one length, got "
                f"{vj.shape} and {Fj.shape}"
            )
        if not (vj[0] > 0 and np.all(np.diff(vj) > 0)):
            raise InstrumentError("simulated record displacements must increase from > 0 mm")
        v = self.specimen_displacement(u)
        engaged = u > self.u_slack
        reach = float(v.max(initial=0.0))
        if reach > vj[-1] * (1 + 1e-12):
            raise InstrumentError(
                f"simulated record reaches {vj[-1]:.6g} mm, the request needs "
                f"{reach:.6g} mm (u_max - u_slack)"
            )
        names = sorted(sens)
        # one vector-valued spline: column 0 the force, then dF/dp per parameter,
        # all through (0, 0) — the stress-free reference carries no force
        data = np.column_stack([Fj, *(np.asarray(sens[p], float).reshape(-1) for p in names)])
        nodes = np.r_[0.0, vj]
        data = np.vstack([np.zeros((1, data.shape[1])), data])
        spline = CubicSpline(nodes, data, axis=0) if nodes.size > 2 else None
        if spline is None:  # one equilibrium: the secant through the origin
            vals = np.outer(v, data[1] / nodes[1])
            slope = np.full(v.size, data[1, 0] / nodes[1])
        else:
            vals = spline(v)
            slope = spline(v, 1)[:, 0]
        exact = (getattr(path, "extras", None) or {}).get("force_slope")
        if exact is not None:
            exact = np.asarray(exact, dtype=float).reshape(-1)
            if exact.shape != vj.shape or not np.all(np.isfinite(exact)):
                raise InstrumentError(
                    f"extras['force_slope'] must be {vj.size} finite slopes (N/mm), got "
                    f"shape {exact.shape}"
                )
            # the slope at v = 0 from the spline (the reference state is not in the path)
            s0 = float(spline(0.0, 1)[0]) if spline is not None else float(Fj[0] / vj[0])
            hermite = CubicHermiteSpline(nodes, np.r_[0.0, Fj], np.r_[s0, exact])
            vals[:, 0] = hermite(v)
            slope = hermite(v, 1)
        on = engaged.astype(float)
        force = on * vals[:, 0] + self.f_offset
        slope = on * slope
        params = {p: on * vals[:, 1 + i] for i, p in enumerate(names)}
        return InstrumentResponse(u, v, engaged, force, -slope, np.ones_like(u), params, slope)


def instrument_name(kind: str, experiment: str) -> str:
    """Parameter name of one test's instrument value, e.g. ``u_slack[A1]``."""
    return f"{kind}[{experiment}]"


@dataclass(frozen=True)
class InstrumentSpec:
    """A model spec seen through each test's instrument (a ModelSpec).

    Attributes
    ----------
    physics
        The specimen's model spec (its parameters come first).
    experiments
        Experiment names with their own instrument values.
    kinds
        Fitted instrument kinds, a subset of ``("u_slack", "f_offset")``.
    """

    physics: object
    experiments: tuple[str, ...] = ()
    kinds: tuple[str, ...] = ("u_slack", "f_offset")

    def __post_init__(self) -> None:
        bad = [k for k in self.kinds if k not in INSTRUMENT_PARAMETERS]
        if bad:
            raise InstrumentError(
                f"unknown instrument kind(s) {', '.join(bad)}; known: u_slack, f_offset"
            )

    @property
    def name(self) -> str:
        """The physics' name (the instrument is not physics)."""
        return self.physics.name

    @property
    def instrument_parameters(self) -> tuple[str, ...]:
        """``kind[experiment]`` names, kinds outer."""
        return tuple(instrument_name(k, e) for k in self.kinds for e in self.experiments)

    @property
    def extra_defaults(self) -> dict[str, tuple[float, float, float]]:
        out = dict(self.physics.extra_defaults)
        for k in self.kinds:
            out.update({instrument_name(k, e): FIT_BOUNDS[k] for e in self.experiments})
        return out

    @property
    def parameters(self) -> tuple[str, ...]:
        return (*self.physics.parameters, *self.instrument_parameters)

    def instrument(self, experiment: str, params: Mapping[str, float]) -> Instrument:
        """The instrument of one test (negative fitted slack clipped to 0)."""
        u = float(params.get(instrument_name("u_slack", experiment), 0.0))
        return Instrument(
            max(u, 0.0), float(params.get(instrument_name("f_offset", experiment), 0.0))
        )

    def simulate(self, experiment, params, displacements, sensitivities=False, options=None):
        """The specimen's own record (instrument parameters are not passed on)."""
        own = {k: v for k, v in params.items() if k not in self.instrument_parameters}
        return self.physics.simulate(experiment, own, displacements, sensitivities, options)

    def compare(
        self,
        target,
        params: Mapping[str, float],
        force: np.ndarray,
        shape_xy: np.ndarray,
        dforce: Mapping[str, np.ndarray],
        dshape: Mapping[str, np.ndarray],
        names: Sequence[str],
    ) -> tuple:
        """A target's ``compare`` of the recorded response ``G`` instead of ``F_sim``.

        ``force`` and ``dforce`` are the specimen's along ``target.path``; a
        dense target (with ``sigma``) is compared at every sample through
        :meth:`Instrument.response`; the paper's target at its path points.
        Instrument columns of other experiments are zero; shapes are not mapped.
        """
        if hasattr(target, "dense"):  # forces and DIC positions (diagnosis.defects.FieldTarget):
            # the instrument maps the forces; the positions are the specimen's own
            forces = partial(self.compare, target.dense, params)
            return target.compare(force, shape_xy, dforce, dshape, names, forces)
        inst = self.instrument(target.name, params)
        phys = [n for n in names if n not in self.instrument_parameters]
        rec = SimpleNamespace(
            displacement=target.path, force=force, force_sensitivity={n: dforce[n] for n in phys}
        )
        dense = hasattr(target, "sigma")
        u = target.u if dense else target.path
        if not np.all(np.isfinite(force)):
            g = SimpleNamespace(force=np.full(u.size, np.nan), sensitivities=lambda: {})
        else:
            g = inst.response(u, rec)
        own = {instrument_name(k, target.name): k for k in ("u_slack", "f_offset")}
        gs = g.sensitivities()

        def column(n: str) -> np.ndarray:
            if n in own:
                col = gs.get(own[n], np.full(u.size, np.nan))
                # a clipped slack does not move G: its derivative is 0 below the null
                return col * (params.get(n, 0.0) >= 0) if own[n] == "u_slack" else col
            return gs.get(n, np.full(u.size, np.nan) if n in phys else np.zeros(u.size))

        dG = {n: column(n) for n in names}
        if not dense:
            dX = {n: dshape.get(n, np.zeros_like(shape_xy)) for n in names}
            return target.compare(g.force, shape_xy, dG, dX, names)
        r = (g.force - target.measured) / target.sigma
        J = np.stack([dG[n] for n in names], axis=1) / target.sigma if names else None
        return g.force, r, J
