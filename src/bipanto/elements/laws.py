"""Constitutive laws of springs: energy density of a scalar strain measure.

A law maps the strain measure ``s`` of each spring (``l - l0`` in mm for a
bar, ``phi - phi0`` in rad for a hinge) and the spring's stiffness ``k`` to the
energy ``psi``, its first derivative ``psi_s`` (the spring force or moment) and
second derivative ``psi_ss``, all shape ``(m,)``.

Every law here is *linear in k*: ``psi(s; k) = k · g(s)``. Identification uses
this to differentiate with respect to ``k`` for free (``psi_k = psi / k``).
A new law is a dataclass with ``__call__`` returning ``(psi, psi_s, psi_ss)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


class Law(Protocol):
    """Energy of a scalar strain measure, vectorised over springs."""

    def __call__(self, s: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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


@dataclass(frozen=True)
class Exponential:
    """Exponentially stiffening spring with characteristic strain ``s_c``.

    ``psi = k s_c² (cosh(s/s_c) - 1)``: Hookean for ``|s| << s_c``, the force
    ``k s_c sinh(s/s_c)`` grows exponentially beyond.
    """

    s_c: float

    def __post_init__(self) -> None:
        if not self.s_c > 0:
            raise ValueError(f"Exponential.s_c must be > 0, got {self.s_c}")

    def __call__(self, s, k):
        z = s / self.s_c
        c = self.s_c
        return k * c * c * (np.cosh(z) - 1.0), k * c * np.sinh(z), k * np.cosh(z)
