"""Constitutive laws of springs: energy of a scalar strain measure, and its coefficient derivatives.

A law maps the strain measure ``s`` of each spring (``l - l0`` in mm for a
bar, ``phi - phi0`` in rad for a hinge) and the spring's stiffness ``k`` to the
energy ``psi``, its first derivative ``psi_s`` (the spring force or moment) and
second derivative ``psi_ss``, all shape ``(m,)``.

Every law here is *linear in k*: ``psi(s; k) = k · g(s)``. Identification uses
this to differentiate with respect to ``k`` for free (``psi_k = psi / k``).
A law with shape coefficients also gives ``∂(psi, psi_s, psi_ss)/∂coefficient``
through :meth:`derivative`, itself a law-like triple (linear in ``k``), so that a
model can assemble ``∂f/∂coefficient`` with the same kinematics as the force.
A new law is a dataclass with ``__call__`` returning ``(psi, psi_s, psi_ss)``.

====================  ==================================  ==========================
law                   force ``psi_s``                     coefficients
====================  ==================================  ==========================
:class:`Linear`       ``k s``                             —
:class:`Polynomial`   ``k s (1 + c2 s + c3 s²)``          ``c2`` 1/[s], ``c3`` 1/[s]²
:class:`Exponential`  ``k s_c sinh(s/s_c)``               ``rate = 1/s_c`` 1/[s]
:class:`Saturating`   ``k s / sqrt(1 - c3 s²)``           ``c3`` 1/[s]²
====================  ==================================  ==========================
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

Triple = tuple[np.ndarray, np.ndarray, np.ndarray]


class Law(Protocol):
    """Energy of a scalar strain measure, vectorised over springs."""

    def __call__(self, s: np.ndarray, k: np.ndarray) -> Triple:
        """Return ``psi``, ``psi_s`` and ``psi_ss``, each shaped like ``s``."""
        ...


@dataclass(frozen=True)
class Linear:
    """Hookean spring, ``psi = k s² / 2``."""

    def __call__(self, s, k):
        return 0.5 * k * s * s, k * s, k * np.ones_like(s)


@dataclass(frozen=True)
class Polynomial:
    """Stiffening (c > 0) or softening (c < 0) spring.

    ``psi = k (s²/2 + c2 s³/3 + c3 s⁴/4)``, i.e. the force is
    ``k s (1 + c2 s + c3 s²)``. ``c2`` is in 1/[s], ``c3`` in 1/[s]².
    """

    c2: float = 0.0
    c3: float = 0.0

    def __call__(self, s, k):
        s2 = s * s
        psi = k * (0.5 * s2 + self.c2 * s2 * s / 3.0 + 0.25 * self.c3 * s2 * s2)
        psi_s = k * (s + self.c2 * s2 + self.c3 * s2 * s)
        psi_ss = k * (1.0 + 2.0 * self.c2 * s + 3.0 * self.c3 * s2)
        return psi, psi_s, psi_ss

    def derivative(self, coefficient: str, scale: float = 1.0) -> PolynomialDerivative:
        """``scale · ∂(psi, psi_s, psi_ss)/∂coefficient`` (``"c2"`` or ``"c3"``)."""
        powers = {"c2": 2, "c3": 3}
        if coefficient not in powers:
            raise ValueError(f"Polynomial has coefficients c2, c3, not {coefficient!r}")
        return PolynomialDerivative(powers[coefficient], scale)


@dataclass(frozen=True)
class PolynomialDerivative:
    """``scale · ∂/∂c_n`` of :class:`Polynomial` (the law is linear in ``c_n``).

    ``psi_cn = k s^(n+1)/(n+1)``, ``psi_s_cn = k s^n``, ``psi_ss_cn = n k s^(n-1)``.
    """

    power: int
    scale: float = 1.0

    def __call__(self, s, k):
        n, w = self.power, self.scale * k
        sn1 = s ** (n - 1)
        return w * sn1 * s * s / (n + 1), w * sn1 * s, w * n * sn1


@dataclass(frozen=True)
class Exponential:
    """Exponentially stiffening spring with characteristic strain ``s_c``.

    ``psi = k s_c² (cosh(s/s_c) - 1)``: Hookean for ``|s| << s_c``, the force
    ``k s_c sinh(s/s_c)`` grows exponentially beyond. Its coefficient is the
    rate ``1/s_c`` (:meth:`derivative`).
    """

    s_c: float

    def __post_init__(self) -> None:
        if not self.s_c > 0:
            raise ValueError(f"Exponential.s_c must be > 0, got {self.s_c}")

    def __call__(self, s, k):
        z = s / self.s_c
        c = self.s_c
        # 2 sinh²(z/2) = cosh z - 1 without the cancellation at small z
        return 2.0 * k * c * c * np.sinh(0.5 * z) ** 2, k * c * np.sinh(z), k * np.cosh(z)

    def derivative(self, coefficient: str = "rate", scale: float = 1.0) -> ExponentialDerivative:
        """``scale · ∂(psi, psi_s, psi_ss)/∂rate`` with ``rate = 1/s_c``."""
        if coefficient != "rate":
            raise ValueError(f"Exponential has the coefficient rate (1/s_c), not {coefficient!r}")
        return ExponentialDerivative(1.0 / self.s_c, scale)


#: below this |rate · s| the exponential derivatives use their Taylor series
_SERIES_BELOW = 1e-2


@dataclass(frozen=True)
class ExponentialDerivative:
    """``scale · ∂/∂a`` of ``psi_s = k sinh(a s)/a`` at rate ``a`` (any sign, 0 included).

    The law is even in ``a``, so the derivative is odd and vanishes at ``a = 0``;
    for ``|a s| < 1e-2`` the closed forms cancel and their Taylor series are used.
    """

    rate: float
    scale: float = 1.0

    def __call__(self, s, k):
        a = self.rate
        x = a * s
        small = np.abs(x) < _SERIES_BELOW
        xs = np.where(small, 1.0, x)
        a_safe = a if a != 0.0 else 1.0
        w = self.scale * k
        # d psi_s / da = k (x cosh x - sinh x) / a²; series k a s³ (1/3 + x²/30)
        dps = np.where(
            small,
            w * a * s**3 * (1.0 / 3.0 + x * x / 30.0),
            w * (xs * np.cosh(xs) - np.sinh(xs)) / a_safe**2,
        )
        # d psi / da = k (x sinh x - 2 (cosh x - 1)) / a³; series k a s⁴ (1/12 + x²/180)
        dp = np.where(
            small,
            w * a * s**4 * (1.0 / 12.0 + x * x / 180.0),
            w * (xs * np.sinh(xs) - 4.0 * np.sinh(0.5 * xs) ** 2) / a_safe**3,
        )
        return dp, dps, w * s * np.sinh(x)


@dataclass(frozen=True)
class Saturating:
    """Softening that saturates (``c3 < 0``) or hardening that locks (``c3 > 0``).

    ``psi_s = k s / sqrt(1 - c3 s²)``, ``psi = k s² / (1 + sqrt(1 - c3 s²))``,
    ``psi_ss = k (1 - c3 s²)^(-3/2)``: Hookean at small strain,
    ``k s (1 + c3 s²/2)`` to third order. For ``c3 < 0`` the force tends to
    ``k / sqrt(-c3)`` and the tangent stays positive (no limit point); for
    ``c3 > 0`` the spring locks at ``|s| = 1/sqrt(c3)``, beyond which the values
    are NaN (the path solver rejects such states). ``c3`` is in 1/[s]².
    """

    c3: float = 0.0

    def __call__(self, s, k):
        with np.errstate(invalid="ignore", divide="ignore"):
            r = np.sqrt(1.0 - self.c3 * s * s)
            return k * s * s / (1.0 + r), k * s / r, k / (r * r * r)

    def derivative(self, coefficient: str = "c3", scale: float = 1.0) -> SaturatingDerivative:
        """``scale · ∂(psi, psi_s, psi_ss)/∂c3``."""
        if coefficient != "c3":
            raise ValueError(f"Saturating has the coefficient c3, not {coefficient!r}")
        return SaturatingDerivative(self.c3, scale)


@dataclass(frozen=True)
class SaturatingDerivative:
    """``scale · ∂/∂c3`` of :class:`Saturating` at ``c3``.

    With ``r = sqrt(1 - c3 s²)``: ``psi_c3 = k s⁴ / (2 r (1 + r)²)``,
    ``psi_s_c3 = k s³ / (2 r³)``, ``psi_ss_c3 = 3 k s² / (2 r⁵)``.
    """

    c3: float
    scale: float = 1.0

    def __call__(self, s, k):
        w = 0.5 * self.scale * k
        s2 = s * s
        with np.errstate(invalid="ignore", divide="ignore"):
            r = np.sqrt(1.0 - self.c3 * s2)
            r3 = r * r * r
            return w * s2 * s2 / (r * (1.0 + r) ** 2), w * s2 * s / r3, 3.0 * w * s2 / (r3 * r * r)
