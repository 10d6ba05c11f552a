"""Spring kinematics: bar length and hinge turn angle with exact derivatives.

Element arrays are vectorised over elements on the first axis. Node positions
of ``m`` elements with ``k`` nodes each have shape ``(m, k, 2)``; the element
coordinate vector is the row-major flattening ``(m, 2k)`` with component ``c``
of local node ``a`` at ``2 a + c``. Derivatives are named by suffix: ``l_q``
is dl/dq ``(m, 2k)``, ``l_qq`` is d²l/dq² ``(m, 2k, 2k)``.
"""

from __future__ import annotations

import numpy as np


def bar_length(x: np.ndarray) -> np.ndarray:
    """Current length of 2-node bars.

    Parameters
    ----------
    x
        Node positions, shape ``(m, 2, 2)``, mm.

    Returns
    -------
    numpy.ndarray
        Lengths, shape ``(m,)``, mm.
    """
    d = x[:, 1] - x[:, 0]
    return np.hypot(d[:, 0], d[:, 1])


def bar_length_derivatives(
    x: np.ndarray, order: int = 2
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Length ``l``, gradient ``l_q`` and Hessian ``l_qq`` of 2-node bars.

    Parameters
    ----------
    x
        Node positions, shape ``(m, 2, 2)``, mm.
    order
        1 for ``(l, l_q, None)``, 2 to include the Hessian.

    Returns
    -------
    l : (m,) mm
    l_q : (m, 4) dimensionless, ``[-e, e]`` with ``e`` the unit bar vector
    l_qq : (m, 4, 4) 1/mm, ``(I - e e^T)/l`` in the block pattern ``[[1,-1],[-1,1]]``
    """
    d = x[:, 1] - x[:, 0]
    l = np.hypot(d[:, 0], d[:, 1])
    e = d / l[:, None]
    l_q = np.concatenate([-e, e], axis=1)
    if order < 2:
        return l, l_q, None
    P = (np.eye(2)[None] - e[:, :, None] * e[:, None, :]) / l[:, None, None]
    l_qq = np.empty((x.shape[0], 4, 4))
    l_qq[:, :2, :2] = P
    l_qq[:, 2:, 2:] = P
    l_qq[:, :2, 2:] = -P
    l_qq[:, 2:, :2] = -P
    return l, l_q, l_qq


def turn_angle(x: np.ndarray) -> np.ndarray:
    """Counter-clockwise turn angle at the middle node of node triples.

    With ``r1 = x_s - x_p`` and ``r2 = x_q - x_s``, the angle is
    ``atan2(r1 × r2, r1 · r2)`` in ``(-π, π]``; it is smooth wherever
    ``|angle| < π`` (never differences of absolute angles).

    Parameters
    ----------
    x
        Node positions ``(p, s, q)``, shape ``(r, 3, 2)``, mm.

    Returns
    -------
    numpy.ndarray
        Turn angles, shape ``(r,)``, rad.
    """
    r1 = x[:, 1] - x[:, 0]
    r2 = x[:, 2] - x[:, 1]
    cross = r1[:, 0] * r2[:, 1] - r1[:, 1] * r2[:, 0]
    dot = r1[:, 0] * r2[:, 0] + r1[:, 1] * r2[:, 1]
    return np.arctan2(cross, dot)


def _angle_hessian(r: np.ndarray) -> np.ndarray:
    """Hessian of the polar angle atan2(r_y, r_x) w.r.t. r, shape ``(r, 2, 2)``."""
    rx, ry = r[:, 0], r[:, 1]
    inv4 = 1.0 / (rx * rx + ry * ry) ** 2
    H = np.empty((r.shape[0], 2, 2))
    H[:, 0, 0] = 2.0 * rx * ry * inv4
    H[:, 1, 1] = -H[:, 0, 0]
    H[:, 0, 1] = (ry * ry - rx * rx) * inv4
    H[:, 1, 0] = H[:, 0, 1]
    return H


def turn_angle_derivatives(
    x: np.ndarray, order: int = 2
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Turn angle ``phi``, gradient ``phi_q`` and Hessian ``phi_qq`` of hinges.

    The turn angle equals ``theta(r2) - theta(r1)`` (modulo 2π) with
    ``theta`` the polar angle, so its derivatives follow from
    ``theta_r = (-r_y, r_x)/|r|²`` and the chain rule through
    ``r1 = x_s - x_p``, ``r2 = x_q - x_s``.

    Parameters
    ----------
    x
        Node positions ``(p, s, q)``, shape ``(r, 3, 2)``, mm.
    order
        1 for ``(phi, phi_q, None)``, 2 to include the Hessian.

    Returns
    -------
    phi : (r,) rad
    phi_q : (r, 6) rad/mm
    phi_qq : (r, 6, 6) rad/mm²
    """
    r1 = x[:, 1] - x[:, 0]
    r2 = x[:, 2] - x[:, 1]
    phi = np.arctan2(
        r1[:, 0] * r2[:, 1] - r1[:, 1] * r2[:, 0],
        r1[:, 0] * r2[:, 0] + r1[:, 1] * r2[:, 1],
    )
    n1 = r1[:, 0] ** 2 + r1[:, 1] ** 2
    n2 = r2[:, 0] ** 2 + r2[:, 1] ** 2
    # d phi / d r1 = -theta_r(r1), d phi / d r2 = theta_r(r2)
    g1 = np.stack([r1[:, 1], -r1[:, 0]], axis=1) / n1[:, None]
    g2 = np.stack([-r2[:, 1], r2[:, 0]], axis=1) / n2[:, None]
    phi_q = np.concatenate([-g1, g1 - g2, g2], axis=1)
    if order < 2:
        return phi, phi_q, None
    H1 = -_angle_hessian(r1)  # d²phi/dr1²
    H2 = _angle_hessian(r2)  # d²phi/dr2²
    # r1 = B1 q with B1 = [-I, I, 0]; r2 = B2 q with B2 = [0, -I, I]
    phi_qq = np.zeros((x.shape[0], 6, 6))
    phi_qq[:, 0:2, 0:2] = H1
    phi_qq[:, 0:2, 2:4] = -H1
    phi_qq[:, 2:4, 0:2] = -H1
    phi_qq[:, 2:4, 2:4] = H1 + H2
    phi_qq[:, 2:4, 4:6] = -H2
    phi_qq[:, 4:6, 2:4] = -H2
    phi_qq[:, 4:6, 4:6] = H2
    return phi, phi_q, phi_qq
