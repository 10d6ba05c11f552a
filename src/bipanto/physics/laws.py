"""Nonlinear spring laws with one fitted, dimensionless coefficient ``c``.

For a spring of stiffness ``k`` and strain measure ``s`` (``l - l0`` in mm or
``phi - phi0`` in rad) with a reference strain ``s0`` (same unit as ``s``):

* ``"cubic"`` — symmetric: ``psi_s = k s (1 + c (s/s0)²)``; stiffening in
  tension and compression for ``c > 0``, softening for ``c < 0``;
* ``"quadratic"`` — asymmetric: ``psi_s = k s (1 + c s/s0)``; for ``c > 0``
  stiffer in tension (``s > 0``), softer in compression;
* ``"exponential"`` — ``psi_s = k sinh(a s)/a`` with ``a = c/s0``; stiffening
  for any ``c ≠ 0`` (only ``|c|`` matters).

For cubic and quadratic, ``c`` is the relative change of the secant stiffness
at ``s = s0``: ``psi_s(s0) = k s0 (1 + c)``. ``c = 0`` is the Hookean law
exactly: :meth:`ParametricLaw.law` then returns ``None`` so the model uses the
core's own Hookean arithmetic (bit-identical to the baseline). Every law is
linear in ``k`` (the core's convention), and linear-in-``c`` derivatives
``∂(psi, psi_s, psi_ss)/∂c`` are themselves laws (:meth:`ParametricLaw.derivative`),
so the model can give ``∂f/∂c`` for sensitivities.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FORMS = ("cubic", "quadratic", "exponential")


class LawError(ValueError):
    """Unknown law form or a bad reference strain."""


@dataclass(frozen=True)
class NonlinearLaw:
    """One of :data:`FORMS` with coefficient ``c`` and reference strain ``s0``."""

    form: str
    c: float
    s0: float

    def __call__(self, s: np.ndarray, k: np.ndarray):
        """``psi``, ``psi_s``, ``psi_ss`` of strains ``s`` ``(m,)`` with stiffness ``k``."""
        c, z = self.c, s / self.s0
        if self.form == "cubic":
            return (
                k * s * s * (0.5 + 0.25 * c * z * z),
                k * s * (1.0 + c * z * z),
                k * (1.0 + 3.0 * c * z * z),
            )
        if self.form == "quadratic":
            return (k * s * s * (0.5 + c * z / 3.0), k * s * (1.0 + c * z), k * (1.0 + 2.0 * c * z))
        a = c / self.s0
        return (
            2.0 * k * np.sinh(0.5 * a * s) ** 2 / (a * a),
            k * np.sinh(a * s) / a,
            k * np.cosh(a * s),
        )


@dataclass(frozen=True)
class NonlinearLawDerivative:
    """``∂/∂c`` of :class:`NonlinearLaw` (a law-like triple, linear in ``k``)."""

    form: str
    c: float
    s0: float

    def __call__(self, s: np.ndarray, k: np.ndarray):
        """``∂psi/∂c``, ``∂psi_s/∂c``, ``∂psi_ss/∂c`` at strains ``s`` ``(m,)``."""
        z = s / self.s0
        if self.form == "cubic":
            return 0.25 * k * s * s * z * z, k * s * z * z, 3.0 * k * z * z
        if self.form == "quadratic":
            return k * s * s * z / 3.0, k * s * z, 2.0 * k * z
        # exponential, a = c/s0: d/dc = (1/s0) d/da
        a = self.c / self.s0
        x = a * s
        small = np.abs(x) < 1e-2
        xs = np.where(small, 1.0, x)
        a_safe = a if a != 0.0 else 1.0
        # d psi_s / da = k (x cosh x - sinh x) / a²; series a s³ (1/3 + x²/30) for small x
        dps = np.where(
            small,
            k * a * s**3 * (1.0 / 3.0 + x * x / 30.0),
            k * (xs * np.cosh(xs) - np.sinh(xs)) / a_safe**2,
        )
        # d psi / da = k (x sinh x - 2 (cosh x - 1)) / a³; series a s⁴ (1/12 + x²/180)
        dp = np.where(
            small,
            k * a * s**4 * (1.0 / 12.0 + x * x / 180.0),
            k * (xs * np.sinh(xs) - 4.0 * np.sinh(0.5 * xs) ** 2) / a_safe**3,
        )
        dpss = k * s * np.sinh(x)
        return dp / self.s0, dps / self.s0, dpss / self.s0


@dataclass(frozen=True)
class ParametricLaw:
    """A law family whose coefficient is the model parameter ``parameter``.

    Attributes
    ----------
    form
        One of :data:`FORMS`.
    parameter
        Name of the coefficient in the model parameters (e.g. ``"c_e"``).
    s0
        Reference strain, in the unit of the strain measure (mm or rad).
    """

    form: str
    parameter: str
    s0: float

    def __post_init__(self) -> None:
        if self.form not in FORMS:
            raise LawError(f"law form must be one of {FORMS}, got {self.form!r}")
        if not (np.isfinite(self.s0) and self.s0 > 0):
            raise LawError(f"reference strain s0 must be > 0, got {self.s0!r}")

    def law(self, c: float) -> NonlinearLaw | None:
        """The law at coefficient ``c``; ``None`` (Hookean) when ``c == 0``."""
        c = float(c)
        if not np.isfinite(c):
            raise LawError(f"law coefficient {self.parameter} must be finite, got {c}")
        return None if c == 0.0 else NonlinearLaw(self.form, c, self.s0)

    def derivative(self, c: float) -> NonlinearLawDerivative:
        """``∂(psi, psi_s, psi_ss)/∂c`` at coefficient ``c``."""
        return NonlinearLawDerivative(self.form, float(c), self.s0)
