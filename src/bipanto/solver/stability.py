"""Stability of equilibria: inertia of the reduced tangent, critical points, buckling modes.

An equilibrium is stable when the reduced tangent ``K_r`` is positive
definite. Its *inertia* (the number of negative eigenvalues) comes for free
from an LDLᵀ factorisation (Sylvester's law: ``D`` has as many negative
pivots as ``K_r`` has negative eigenvalues); for backends that do not report
it, a few shift-invert Lanczos iterations count the eigenvalues below zero
among those nearest to it. Where the count changes between two states of a
path, the tangent is singular in between: a *limit point* when the null
vector ``φ`` has a component along the load derivative of the residual
``r_u`` (the path turns back in ``u``), a *bifurcation* when ``φ ⟂ r_u``
(another branch crosses).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

#: eigenvalues counted by the Lanczos fallback of :func:`count_negative`
LANCZOS_K = 6
#: ``|φ·r_u| / (‖φ‖‖r_u‖)`` below this classifies a singular point as a bifurcation
BIFURCATION_TOL = 1e-6


@dataclass
class CriticalPoint:
    """A point of a path where the reduced tangent is singular, or the force is extremal.

    Attributes
    ----------
    kind
        ``"limit point"`` (the path turns back in ``u``), ``"bifurcation"``
        (``φ ⟂ r_u``), ``"force maximum"`` or ``"force minimum"`` (``dF/ds = 0``:
        the limit load under force control).
    displacement : float, mm
        Load parameter ``u`` at the point.
    force : float, N
        Reported force there.
    arc_length : float, mm
        Arc length along the path from the start.
    step : int
        Index of the recorded state after which the point lies.
    eigenvalue : float, N/mm
        Smallest-magnitude eigenvalue of ``K_r`` at the located point.
    negative_before, negative_after : int
        Negative eigenvalues of ``K_r`` at the states that bracket the point.
    mode : (n_nodes, 2) or None
        Null vector (buckling mode) mapped to node displacements, largest
        component 1; ``None`` for force extrema.
    positions : (n_nodes, 2), mm
        Node positions at the point.
    load_alignment : float
        ``|φ·r_u| / (‖φ‖‖r_u‖)`` (small: bifurcation).
    """

    kind: str
    displacement: float
    force: float
    arc_length: float
    step: int
    eigenvalue: float
    negative_before: int | None
    negative_after: int | None
    mode: np.ndarray | None
    positions: np.ndarray
    load_alignment: float = float("nan")
    extras: dict[str, object] = field(default_factory=dict)

    def summary(self) -> dict[str, object]:
        """JSON-ready description (no per-node data)."""
        return {
            "kind": self.kind,
            "displacement_mm": self.displacement,
            "force_N": self.force,
            "arc_length_mm": self.arc_length,
            "step": self.step,
            "eigenvalue": self.eigenvalue,
            "negative_before": self.negative_before,
            "negative_after": self.negative_after,
            "load_alignment": self.load_alignment,
        }


def smallest_eigenpair(A: sp.spmatrix, solve=None) -> tuple[float, np.ndarray]:
    """Eigenvalue of ``A`` nearest zero (signed) and its unit eigenvector.

    Dense for ``n ≤ 400``; otherwise shift-invert Lanczos about 0 using
    ``solve`` (a factorisation of ``A``) when given.
    """
    n = A.shape[0]
    if n <= 400:
        w, V = np.linalg.eigh(A.toarray())
        i = int(np.argmin(np.abs(w)))
        return float(w[i]), V[:, i]
    op = None
    if solve is not None:
        op = spla.LinearOperator(A.shape, matvec=solve, dtype=float)
    # a fixed start: ARPACK's default is random, and the mode's last digits with it
    # (the mirror-antisymmetry test of a 566-unknown sheet failed ~1 run in 14 at 1e-6)
    v0 = np.random.default_rng(0).standard_normal(n)
    w, V = spla.eigsh(sp.csc_matrix(A), k=1, sigma=0.0, which="LM", OPinv=op, v0=v0)
    return float(w[0]), V[:, 0]


def count_negative(A: sp.spmatrix, solve=None) -> int:
    """Negative eigenvalues of symmetric ``A`` when no LDLᵀ reported them.

    Dense for ``n ≤ 400``; otherwise the :data:`LANCZOS_K` eigenvalues nearest
    zero by shift-invert Lanczos (exact when fewer than that are negative,
    which is the regime of a stability monitor along a path).
    """
    n = A.shape[0]
    if n <= 400:
        return int(np.count_nonzero(np.linalg.eigvalsh(A.toarray()) < 0))
    op = None
    if solve is not None:
        op = spla.LinearOperator(A.shape, matvec=solve, dtype=float)
    k = min(LANCZOS_K, n - 2)
    w = spla.eigsh(
        sp.csc_matrix(A), k=k, sigma=0.0, which="LM", OPinv=op, return_eigenvectors=False
    )
    return int(np.count_nonzero(w < 0))


def export_mode(path: str | os.PathLike, network, point: CriticalPoint, scale: float = 1.0):
    """Write the state at ``point`` as VTU with its buckling mode as point data ``mode``.

    The mode (largest component 1) is multiplied by ``scale`` mm; ParaView's
    *Warp By Vector* on ``mode`` shows it.

    Returns
    -------
    list of pathlib.Path
        The file written.
    """
    from ..io.fields import pad3
    from ..io.mesh import to_meshio, write_vtu

    if point.mode is None:
        raise ValueError(f"critical point of kind {point.kind!r} has no mode to export")
    mesh = to_meshio(network, point.positions)
    mesh.point_data["mode"] = pad3(scale * np.asarray(point.mode, float))
    return [write_vtu(path, mesh)]


def plot_mode(path: str | os.PathLike, network, point: CriticalPoint, scale: float | None = None):
    """Draw the state at ``point`` and the state displaced along its mode (PNG/SVG).

    ``scale`` (mm) defaults to 5 % of the specimen's size.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    from ..plotting.backend import pyplot
    from ..plotting.figures import draw_springs, save

    if point.mode is None:
        raise ValueError(f"critical point of kind {point.kind!r} has no mode to draw")
    x = np.asarray(point.positions, float)
    if scale is None:
        scale = 0.05 * float(np.ptp(x, axis=0).max() or 1.0)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 5))
    draw_springs(ax, network, x, reference=True)
    # the reference drawn light grey; the mode over the critical state in colour
    amp = np.linalg.norm(point.mode, axis=1)
    bars = network.bars
    draw_springs(
        ax, network, x + scale * point.mode, values=amp[bars].mean(axis=1), reference=False
    )
    ax.set_title(
        f"{point.kind} at u = {point.displacement:.4g} mm, F = {point.force:.4g} N "
        f"(mode × {scale:.3g} mm)"
    )
    paths = save(fig, path, formats=("png",))
    plt.close(fig)
    return paths
