"""The self-contact candidate as the diagnosis fits it: thickness ``t_c`` as a parameter.

Which distance the bars keep (their printed thickness) is rarely known, and a
wrong contact distance shifts the contact onset by millimetres of displacement,
so the diagnosis fits it together with the contact stiffness ``k_c``.
:class:`~bipanto.physics.contact.ContactTerm` gives the analytic ``∂f/∂k_c``
only; :class:`ThicknessContactTerm` adds ``∂f/∂t_c`` at fixed positions so the
path solver's implicit differentiation returns ``dF/dt_c`` too (no finite
differences, which would cost two contact solves per experiment and evaluation).

For the force ``f = k g'(d; t) ∂d/∂x`` of an active point–edge pair,
``∂f/∂t = k (∂g'/∂t) ∂d/∂x`` with

* barrier ``g = −(d − t)² ln(d/t)``: ``∂g'/∂t = 2 ln(d/t) + 2(d − t)/t + 2(d − t)/d``;
* penalty ``g = (t − d)³/(3t)``: ``∂g'/∂t = −2(t − d)/t + (t − d)²/t²``.

Both vanish at ``d = t``, so the derivative is continuous as pairs enter and
leave contact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..elements.springs import ElementValues
from ..experiments import Experiment
from .contact import ContactTerm, point_edge_pairs
from .geometry import point_edge_sq_distance, segments_intersect
from .potentials import ContactSettingsError
from .specs import SelfContactSpec


def thickness_derivative(kind: str, d: np.ndarray, t: float) -> np.ndarray:
    """``∂g'(d; t)/∂t`` of the contact potentials at distances ``0 < d < t``, mm⁰."""
    if kind == "barrier":
        x = d - t
        return 2.0 * np.log(d / t) + 2.0 * x / t + 2.0 * x / d
    if kind == "penalty":
        delta = t - d
        return -2.0 * delta / t + delta * delta / (t * t)
    raise ContactSettingsError(f"unknown contact potential {kind!r}")


@dataclass(frozen=True, eq=False)
class ThicknessContactTerm(ContactTerm):
    """A :class:`~bipanto.physics.contact.ContactTerm` that also gives ``∂f/∂t_c``."""

    def parameter_forces(self, q: np.ndarray) -> dict[str, ElementValues]:
        """``∂f/∂k_c`` and, when the thickness is a parameter, ``∂f/∂t_c``."""
        out = super().parameter_forces(q)
        name = self.settings.thickness_parameter
        if name is not None:
            out[name] = self._thickness_forces(np.asarray(q, dtype=float))
        return out

    def _thickness_forces(self, q: np.ndarray) -> ElementValues:
        x = q.reshape(-1, 2)
        bars, t = self.rule.bars, self.t
        pairs = self.touching_pairs(x)
        if self.settings.reject_crossing and len(pairs):
            i, j = pairs[:, 0], pairs[:, 1]
            cross = segments_intersect(x[bars[i, 0]], x[bars[i, 1]], x[bars[j, 0]], x[bars[j, 1]])
            if cross.any():  # inadmissible state: no derivative (as the force itself)
                bad = pairs[cross]
                nodes = np.concatenate([bars[bad[:, 0]], bars[bad[:, 1]]], axis=1)
                dofs = (2 * nodes[:, :, None] + np.arange(2)).reshape(len(bad), 8)
                return ElementValues(np.zeros(len(bad)), np.full((len(bad), 8), np.nan), None, dofs)
        pe = point_edge_pairs(bars, pairs, x, t)
        nodes = np.concatenate([pe[:, :1], bars[pe[:, 1]]], axis=1)
        dofs = (2 * nodes[:, :, None] + np.arange(2)).reshape(-1, 6)
        D, D_x, _ = point_edge_sq_distance(x[nodes[:, 0]], x[nodes[:, 1]], x[nodes[:, 2]], 1)
        d = np.sqrt(np.maximum(D, 1e-300))
        g_dt = thickness_derivative(self.settings.potential, d, t)
        force = (self.k * g_dt)[:, None] * (D_x / (2.0 * d[:, None]))
        return ElementValues(np.zeros(len(d)), force, None, dofs)


@dataclass(frozen=True)
class FittedThicknessContactSpec(SelfContactSpec):
    """The ``"self_contact"`` candidate with the contact distance fitted (parameter ``t_c``).

    Same settings as :class:`~bipanto.physics.specs.SelfContactSpec`
    (``thickness`` is the start of ``t_c``); analytic ``dF/dk_c`` and ``dF/dt_c``.
    """

    fit_thickness: bool = True

    def extra_terms(self, experiment: Experiment) -> list:
        return [ThicknessContactTerm.build(experiment.network, self.settings)]
