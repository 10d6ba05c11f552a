"""Spring-law families with one fitted, dimensionless coefficient ``c``.

The laws themselves (energy, force, tangent and coefficient derivatives) are
those of :mod:`bipanto.elements.laws`; a :class:`ParametricLaw` only says how a
model parameter ``c`` and a reference strain ``s0`` (same unit as the strain
measure ``s``: mm for ``l - l0``, rad for ``phi - phi0``) set their coefficients:

===============  ===================================  ======================================
form             force ``psi_s``                      law
===============  ===================================  ======================================
``cubic``        ``k s (1 + c (s/s0)²)``              ``Polynomial(c3 = c/s0²)``
``quadratic``    ``k s (1 + c s/s0)``                 ``Polynomial(c2 = c/s0)``
``exponential``  ``k sinh(a s)/a``, ``a = c/s0``      ``Exponential(s_c = s0/|c|)``
``saturating``   ``k s / sqrt(1 - c (s/s0)²)``        ``Saturating(c3 = c/s0²)``
===============  ===================================  ======================================

* cubic — symmetric, stiffening in tension and compression for ``c > 0``,
  softening for ``c < 0`` (with a limit point at ``(s/s0)² = -1/(3c)``);
* quadratic — asymmetric: for ``c > 0`` stiffer in tension, softer in compression;
* exponential — stiffening for any ``c ≠ 0`` (only ``|c|`` matters);
* saturating — ``c < 0`` softens towards the force ``k s0/sqrt(-c)`` with a
  positive tangent throughout (no limit point), ``c > 0`` hardens and locks at
  ``|s| = s0/sqrt(c)``; ``k s (1 + c (s/s0)²/2)`` to third order.

For cubic and quadratic, ``c`` is the relative change of the secant stiffness
at ``s = s0``: ``psi_s(s0) = k s0 (1 + c)``. ``c = 0`` is the Hookean law
exactly: :meth:`ParametricLaw.law` then returns ``None`` so the model uses the
core's own Hookean arithmetic (bit-identical to the baseline). Every law is
linear in ``k``, and ``∂(psi, psi_s, psi_ss)/∂c`` is itself a law-like triple
(:meth:`ParametricLaw.derivative`, the chain rule through the law's own
coefficient derivative), so the model can give ``∂f/∂c`` for sensitivities.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..elements.laws import (
    Exponential,
    ExponentialDerivative,
    Law,
    Polynomial,
    PolynomialDerivative,
    Saturating,
    SaturatingDerivative,
)
from ..lattice.network import SpringNetwork

FORMS = ("cubic", "quadratic", "exponential", "saturating")


class LawError(ValueError):
    """Unknown law form or a bad reference strain."""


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

    def _coefficient(self, c: float) -> float:
        c = float(c)
        if not np.isfinite(c):
            raise LawError(f"law coefficient {self.parameter} must be finite, got {c}")
        return c

    def law(self, c: float) -> Law | None:
        """The law at coefficient ``c``; ``None`` (Hookean) when ``c == 0``."""
        c = self._coefficient(c)
        if c == 0.0:
            return None
        s0 = self.s0
        if self.form == "cubic":
            return Polynomial(c3=c / s0**2)
        if self.form == "quadratic":
            return Polynomial(c2=c / s0)
        if self.form == "exponential":
            return Exponential(s_c=s0 / abs(c))
        return Saturating(c3=c / s0**2)

    def derivative(self, c: float) -> Law:
        """``∂(psi, psi_s, psi_ss)/∂c`` at coefficient ``c`` (a law-like triple)."""
        c = self._coefficient(c)
        s0 = self.s0
        if self.form == "cubic":
            return PolynomialDerivative(3, 1.0 / s0**2)
        if self.form == "quadratic":
            return PolynomialDerivative(2, 1.0 / s0)
        if self.form == "exponential":
            # the law is even in a = c/s0: d/dc = (1/s0) d/da at the signed rate
            return ExponentialDerivative(c / s0, 1.0 / s0)
        return SaturatingDerivative(c / s0**2, 1.0 / s0**2)


def family_laws(
    network: SpringNetwork,
    families: Sequence[str],
    form: str,
    parameter: str,
    scale: float,
    required: bool = False,
) -> dict[str, ParametricLaw]:
    """One :class:`ParametricLaw` per spring family of ``network``, sharing ``parameter``.

    Parameters
    ----------
    network
        The spring network (its ``bar_family`` and ``hinge_family`` labels).
    families
        Spring families that follow the law (bar and/or hinge families).
    form
        One of :data:`FORMS`.
    parameter
        Name of the shared coefficient.
    scale
        Reference strain: for a bar family a relative strain ``(l - l0)/l0``
        (``s0`` = ``scale`` × the family's median rest length, mm); for a hinge
        family a rotation (``s0 = scale``, rad).
    required
        Raise if a listed family has no springs (else it is skipped).
    """
    out = {}
    for fam in families:
        bars = network.bar_family == fam
        if bars.any():
            out[fam] = ParametricLaw(form, parameter, scale * float(np.median(network.l0[bars])))
        elif np.any(network.hinge_family == fam):
            out[fam] = ParametricLaw(form, parameter, scale)
        elif required:
            raise ValueError(f"no springs of family {fam!r}")
    return out
