"""Scalar contact potentials of the centre-line distance ``d`` between two bars.

Bars of thickness ``t`` touch when their centre lines are closer than ``t``.
A potential ``g(d; t)`` (mm², per unit contact stiffness ``k_c`` in N/mm) is
zero for ``d ≥ t`` and grows as ``d`` decreases:

* ``"barrier"`` (IPC, Li et al. 2020): ``g = -(d - t)² ln(d / t)``; C² at the
  onset ``d = t`` and infinite at ``d = 0``, so bars can never pass through
  each other at any finite load. Contact force ``k_c |g'|`` is ``≈ 1.19 k_c t``
  at half penetration ``d = t/2``.
* ``"penalty"``: ``g = (t - d)³ / (3 t)``; C² at the onset and finite at
  ``d = 0`` (force ``k_c t`` there): bars are pushed apart but a large enough
  load can still drive them through (which the contact term then reports as an
  invalid state).
"""

from __future__ import annotations

import numpy as np

POTENTIALS = ("barrier", "penalty")


class ContactSettingsError(ValueError):
    """Inconsistent contact settings (unknown potential, bad thickness, ...)."""


def contact_potential(
    kind: str, d: np.ndarray, t: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Potential ``g`` and its derivatives ``g'``, ``g''`` at distances ``0 < d < t``.

    Parameters
    ----------
    kind
        ``"barrier"`` or ``"penalty"``.
    d
        Centre-line distances ``(k,)``, mm, each in ``(0, t)``.
    t
        Contact distance (bar thickness), mm.

    Returns
    -------
    g : (k,) mm²
    g_d : (k,) mm
    g_dd : (k,) dimensionless
    """
    if kind == "barrier":
        x = d - t
        lg = np.log(d / t)
        g = -x * x * lg
        g_d = -2.0 * x * lg - x * x / d
        g_dd = -2.0 * lg - 4.0 * x / d + x * x / (d * d)
        return g, g_d, g_dd
    if kind == "penalty":
        delta = t - d
        return delta**3 / (3.0 * t), -delta * delta / t, 2.0 * delta / t
    raise ContactSettingsError(f"unknown contact potential {kind!r}; expected one of {POTENTIALS}")
