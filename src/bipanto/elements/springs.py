"""Spring elements: kinematics composed with a constitutive law.

A :class:`SpringTerm` is one block of springs of one kind (2-node truss or
3-node rotational) sharing a law. It returns element energies, element force
vectors and element tangents vectorised over its springs; assembly into
global sparse arrays happens in :mod:`bipanto.assembly`.

For a spring with strain ``s(q)`` and energy ``psi(s)``::

    f_e = psi_s s_q
    K_e = psi_ss s_q ⊗ s_q + psi_s s_qq

which is the exact consistent tangent of the geometrically nonlinear element.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import compiled
from .kinematics import bar_length_derivatives, turn_angle_derivatives
from .laws import Law, Linear


@dataclass(frozen=True)
class ElementValues:
    """Energy, forces and tangents of a block of elements.

    Attributes
    ----------
    energy : (m,) element energies, N·mm
    force : (m, nd) element internal force vectors, N (or N·mm/mm)
    tangent : (m, nd, nd) element tangents, N/mm; ``None`` if not requested
    dofs : (m, nd) global degrees of freedom of each element row/column
    """

    energy: np.ndarray
    force: np.ndarray
    tangent: np.ndarray | None
    dofs: np.ndarray


def element_dofs(conn: np.ndarray) -> np.ndarray:
    """Global dofs ``(m, 2k)`` of elements with node ids ``conn`` ``(m, k)``."""
    return (2 * conn[:, :, None] + np.arange(2)[None, None, :]).reshape(conn.shape[0], -1)


@dataclass(frozen=True, eq=False)
class SpringTerm:
    """A block of extensional (``kind="truss"``) or rotational (``"rotation"``) springs.

    Parameters
    ----------
    kind
        ``"truss"`` (2-node, strain ``l - l0``) or ``"rotation"`` (3-node,
        strain ``phi - phi0``).
    conn
        Node ids, ``(m, 2)`` for truss, ``(m, 3)`` as ``(p, s, q)`` for rotation.
    rest
        Rest length (mm) or rest angle (rad) per spring, ``(m,)``.
    k
        Stiffness per spring, ``(m,)``: N/mm or N·mm/rad.
    law
        Constitutive law (linear in ``k``); Hookean by default.
    parameter
        Name of the model parameter that ``k`` equals (``"k_e"`` ...), or one
        name per spring ``(m,)`` when one block mixes families, so that
        identification can differentiate with respect to it.
    name
        Label for reports (e.g. the family).
    """

    kind: str
    conn: np.ndarray
    rest: np.ndarray
    k: np.ndarray
    law: Law = field(default_factory=Linear)
    parameter: str | np.ndarray | None = None
    name: str = ""

    def __post_init__(self) -> None:
        nn = {"truss": 2, "rotation": 3}.get(self.kind)
        if nn is None:
            raise ValueError(f"SpringTerm.kind must be 'truss' or 'rotation', got {self.kind!r}")
        conn = np.asarray(self.conn, dtype=np.int64).reshape(-1, nn)
        m = conn.shape[0]
        rest = np.broadcast_to(np.asarray(self.rest, float), (m,)).copy()
        k = np.broadcast_to(np.asarray(self.k, float), (m,)).copy()
        object.__setattr__(self, "conn", conn)
        object.__setattr__(self, "rest", rest)
        object.__setattr__(self, "k", k)
        object.__setattr__(self, "_dofs", element_dofs(conn))
        if self.parameter is not None and not isinstance(self.parameter, str):
            labels = np.asarray(self.parameter, dtype=str).reshape(-1)
            if labels.shape != (m,):
                raise ValueError("SpringTerm.parameter needs one name per spring")
            object.__setattr__(self, "parameter", labels)

    def parameter_labels(self) -> np.ndarray:
        """Parameter name of each spring, ``(m,)`` (empty strings if unnamed)."""
        if isinstance(self.parameter, np.ndarray):
            return self.parameter
        return np.full(self.conn.shape[0], self.parameter or "")

    def parameter_groups(self) -> list[tuple[str, np.ndarray]]:
        """``(name, spring indices)`` per parameter name, sorted by name (cached: the
        sensitivities ask for them at every state, and grouping strings costs ~0.1 ms)."""
        groups = self.__dict__.get("_groups")
        if groups is None:
            labels = self.parameter_labels()
            names, which = np.unique(labels, return_inverse=True)
            groups = [(str(p), np.flatnonzero(which == i)) for i, p in enumerate(names)]
            object.__setattr__(self, "_groups", groups)
        return groups

    @property
    def dofs(self) -> np.ndarray:
        """Global dofs of each spring, ``(m, 4)`` or ``(m, 6)``."""
        return self._dofs  # type: ignore[attr-defined]

    def strain(self, q: np.ndarray) -> np.ndarray:
        """Strain measure ``s`` per spring (mm or rad), ``(m,)``."""
        s, _, _ = self._kinematics(q, order=1)
        return s

    def _kinematics(self, q: np.ndarray, order: int):
        x = q.reshape(-1, 2)[self.conn]
        if self.kind == "truss":
            g, g_q, g_qq = bar_length_derivatives(x, order)
        else:
            g, g_q, g_qq = turn_angle_derivatives(x, order)
        return g - self.rest, g_q, g_qq

    def evaluate(self, q: np.ndarray, order: int = 2) -> ElementValues:
        """Element energies, forces and (``order=2``) tangents at ``q``.

        Parameters
        ----------
        q
            Global generalised coordinates ``(n_dof,)``, mm.
        order
            0: energy only, 1: energy and force, 2: also the tangent.
        """
        if compiled.AVAILABLE:
            return self._evaluate_compiled(q, order)
        # degenerate states (a zero bar length) give non-finite values that the
        # solver rejects; no RuntimeWarning noise on the way
        with np.errstate(divide="ignore", invalid="ignore"):
            s, s_q, s_qq = self._kinematics(q, order=2 if order >= 2 else 1)
            psi, psi_s, psi_ss = self.law(s, self.k)
            force = psi_s[:, None] * s_q
            tangent = None
            if order >= 2:
                tangent = psi_ss[:, None, None] * s_q[:, :, None] * s_q[:, None, :]
                tangent += psi_s[:, None, None] * s_qq
        return ElementValues(psi, force, tangent, self.dofs)

    def _evaluate_compiled(self, q: np.ndarray, order: int) -> ElementValues:
        x = np.ascontiguousarray(q, dtype=float).reshape(-1, 2)
        if self.kind == "truss":
            strain, force_tangent = compiled.truss_strain, compiled.truss_force_tangent
        else:
            strain, force_tangent = compiled.rotation_strain, compiled.rotation_force_tangent
        s = strain(x, self.conn, self.rest)
        if type(self.law) is Linear:
            # Hookean: the law's three arrays without its broadcasting (a few µs each,
            # four times per state, on A1's 20 µs kernels)
            psi_s = self.k * s
            psi, psi_ss = 0.5 * psi_s * s, self.k
        else:
            psi, psi_s, psi_ss = self.law(s, self.k)
            psi_s = np.ascontiguousarray(np.broadcast_to(psi_s, s.shape), dtype=float)
            psi_ss = np.ascontiguousarray(np.broadcast_to(psi_ss, s.shape), dtype=float)
        force, tangent = force_tangent(x, self.conn, psi_s, psi_ss, order >= 2)
        return ElementValues(psi, force, tangent if order >= 2 else None, self.dofs)

    def with_stiffness(self, k: float | np.ndarray) -> SpringTerm:
        """A copy with new stiffness (scalar or per spring)."""
        return SpringTerm(self.kind, self.conn, self.rest, k, self.law, self.parameter, self.name)

    def with_law(self, law: Law) -> SpringTerm:
        """A copy with another constitutive law."""
        return SpringTerm(self.kind, self.conn, self.rest, self.k, law, self.parameter, self.name)
