"""Per-spring and per-node fields of one state of a spring network.

These are the arrays that :mod:`bipanto.io.mesh` writes as cell and point data
and that the renderers colour by. Every spring is one *cell*: the bars first
(``network.bars`` order), then the hinges (``network.hinges`` order).

Fields (NaN where a field does not apply to a kind of spring):

=============  =========  ======================================================
name           unit       meaning
=============  =========  ======================================================
``family``     code       index into :func:`family_codes` (legend in field data)
``kind``       code       0 = bar (extensional spring), 1 = hinge (rotational)
``layer``      index      ``network.bar_layer`` of bars (fibre direction class);
                          -1 for hinges and for networks without layers
``stretch``    1          ``l / l0`` of bars
``strain``     1          ``(l - l0) / l0`` of bars
``rotation``   rad        ``phi - phi0`` of hinges (the spring's strain, as the
                          model uses it: not wrapped)
``energy``     N·mm       stored energy of each spring (needs stiffnesses)
``gap``        mm         contact gap per bar, when given (NaN on hinges)
=============  =========  ======================================================
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..elements.kinematics import bar_length, turn_angle
from ..lattice.network import SpringNetwork

#: fields that are defined on bars only, on hinges only, or on both
BAR_FIELDS = ("stretch", "strain", "gap")
HINGE_FIELDS = ("rotation",)
INT_FIELDS = ("family", "kind", "layer")

#: unit of each field, for axis and colour-bar labels
FIELD_UNITS: dict[str, str] = {
    "family": "", "kind": "", "layer": "", "stretch": "l/l0", "strain": "(l-l0)/l0",
    "rotation": "rad", "energy": "N·mm", "gap": "mm", "displacement": "mm",
}  # fmt: skip


class FieldError(ValueError):
    """A field cannot be computed or has the wrong shape."""


def family_codes(network: SpringNetwork) -> dict[str, int]:
    """Integer code of every spring family label, in ``network.families()`` order.

    Returns
    -------
    dict
        Label -> code, e.g. ``{"bar": 0, "pin": 1, "bend_cell": 2, "bend_vertex": 3}``.
    """
    return {name: k for k, name in enumerate(network.families())}


def as_positions(network: SpringNetwork, positions: np.ndarray | None) -> np.ndarray:
    """Validate node positions ``(n_nodes, 2)`` (mm); ``None`` means the reference."""
    if positions is None:
        return network.X.copy()
    x = np.asarray(positions, dtype=float)
    if x.shape == (network.n_dof,):
        x = x.reshape(-1, 2)
    if x.shape != (network.n_nodes, 2):
        raise FieldError(
            f"positions must have shape ({network.n_nodes}, 2) for this network, got {x.shape}"
        )
    if not np.all(np.isfinite(x)):
        raise FieldError("positions contain NaN or inf")
    return x


def pad3(a: np.ndarray) -> np.ndarray:
    """Pad ``(n, 2)`` vectors with a zero third component (ParaView needs 3)."""
    a = np.asarray(a, dtype=float)
    return np.column_stack([a, np.zeros(a.shape[0])])


def spring_energies(
    network: SpringNetwork,
    positions: np.ndarray,
    params: Mapping[str, float] | None = None,
    model=None,
) -> tuple[np.ndarray, np.ndarray]:
    """Stored energy of every bar and every hinge, N·mm.

    Parameters
    ----------
    network
        The spring network.
    positions
        Node positions ``(n_nodes, 2)``, mm.
    params
        Stiffnesses (``k_e``, ``k_r1``, ``k_r2``); used to build a
        :class:`~bipanto.model.SpringModel` when ``model`` is not given.
    model
        A prepared :class:`~bipanto.model.SpringModel` of ``network`` (takes
        precedence; nonlinear laws are then honoured).

    Returns
    -------
    bar_energy : (m,) N·mm
    hinge_energy : (r,) N·mm
        NaN for springs that no term of the model covers.
    """
    if model is None:
        if params is None:
            raise FieldError("spring energies need params (k_e, k_r1, k_r2) or a model")
        from ..model import SpringModel

        model = SpringModel(network, params)
    if model.network is not network:
        raise FieldError("model was built for another network")
    q = np.asarray(positions, dtype=float).reshape(-1)
    e_bar = np.full(len(network.bars), np.nan)
    e_hinge = np.full(len(network.hinges), np.nan)
    for term in model.terms:
        if term.kind == "truss":
            conn, out = network.bars, e_bar
        else:
            conn, out = network.hinges, e_hinge
        idx = _rows_in(term.conn, conn, network.n_nodes)
        if idx is None:
            raise FieldError(f"cannot map the springs of term {term.name!r} back to the network")
        out[idx] = term.evaluate(q, order=0).energy
    return e_bar, e_hinge


def _rows_in(rows: np.ndarray, table: np.ndarray, n: int) -> np.ndarray | None:
    """Index of each node-id row of ``rows`` in ``table`` (``None`` if one is missing)."""
    if len(rows) == 0:
        return np.zeros(0, dtype=np.int64)
    if len(table) == 0 or rows.shape[1] != table.shape[1]:
        return None
    weights = n ** np.arange(table.shape[1] - 1, -1, -1, dtype=np.int64)
    keys, want = table.astype(np.int64) @ weights, rows.astype(np.int64) @ weights
    order = np.argsort(keys)
    pos = np.searchsorted(keys[order], want)
    pos = np.minimum(pos, len(keys) - 1)
    idx = order[pos]
    return idx if np.array_equal(keys[idx], want) else None


def spring_fields(
    network: SpringNetwork,
    positions: np.ndarray | None = None,
    *,
    params: Mapping[str, float] | None = None,
    model=None,
    gap: np.ndarray | None = None,
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """All cell fields of one state, split into the bar and the hinge part.

    Parameters
    ----------
    network
        The spring network.
    positions
        Node positions ``(n_nodes, 2)``, mm; default the reference configuration.
    params, model
        Stiffnesses or a model, for ``energy``; without both the field is left out.
    gap
        Optional contact gap per bar ``(m,)``, mm.

    Returns
    -------
    dict
        Field name -> ``(bar values (m,), hinge values (r,))``; see the module
        docstring for names and units.
    """
    x = as_positions(network, positions)
    m, r = len(network.bars), len(network.hinges)
    codes = family_codes(network)
    fam_b = np.array([codes[f] for f in network.bar_family], dtype=np.int32)
    fam_h = np.array([codes[f] for f in network.hinge_family], dtype=np.int32)
    layer = (
        np.full(m, -1, np.int32)
        if network.bar_layer is None
        else network.bar_layer.astype(np.int32)
    )
    length = bar_length(x[network.bars]) if m else np.zeros(0)
    stretch = length / network.l0
    rot = turn_angle(x[network.hinges]) - network.phi0 if r else np.zeros(0)
    nan_b, nan_h = np.full(m, np.nan), np.full(r, np.nan)
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {
        "family": (fam_b, fam_h),
        "kind": (np.zeros(m, np.int32), np.ones(r, np.int32)),
        "layer": (layer, np.full(r, -1, np.int32)),
        "stretch": (stretch, nan_h),
        "strain": (stretch - 1.0, nan_h.copy()),
        "rotation": (nan_b, rot),
    }
    if params is not None or model is not None:
        out["energy"] = spring_energies(network, x, params, model)
    if gap is not None:
        g = np.asarray(gap, dtype=float).reshape(-1)
        if g.shape != (m,):
            raise FieldError(f"gap needs one value per bar ({m}), got shape {np.shape(gap)}")
        out["gap"] = (g, nan_h.copy())
    return out


def bar_field(
    network: SpringNetwork,
    positions: np.ndarray | None,
    field: str,
    *,
    params: Mapping[str, float] | None = None,
    model=None,
    gap: np.ndarray | None = None,
) -> np.ndarray:
    """One field on the bars only, ``(m,)`` (for colouring line drawings)."""
    if field in HINGE_FIELDS:
        raise FieldError(f"field {field!r} lives on hinges, not on bars")
    fields = spring_fields(network, positions, params=params, model=model, gap=gap)
    if field not in fields:
        known = ", ".join(sorted(fields))
        hint = " (pass params for energy)" if field == "energy" else ""
        raise FieldError(f"unknown or unavailable field {field!r}{hint}; available: {known}")
    return np.asarray(fields[field][0], dtype=float)
