"""Spring networks and load paths as meshio meshes (VTU, VTU series, XDMF).

Layout of an exported mesh (the conventions ParaView sees):

* **points** are the *reference* node positions padded to 3-D (z = 0), mm;
  point data ``displacement`` is ``x - X`` padded to 3 components, so
  ParaView's *Warp By Vector* (scale 1) shows the deformed sheet; VTU files
  also carry ``vertex_row`` / ``vertex_col`` (cell-vertex indices ``(i, j)``
  of ``shapes.csv``, -1 for other nodes);
* cell block 1, ``line`` cells: one per bar (``network.bars`` order);
* cell block 2, ``vertex`` cells: one per hinge, placed at the hinge node ``s``
  of its triple ``(p, s, q)`` (``network.hinges`` order). A rotational spring
  lives at one node, so a vertex cell is its faithful picture; several hinges
  share a node and draw on top of each other, so use *Threshold* on
  ``family`` or ``kind`` to look at one kind. Hinges can be left out.
* cell data per spring: see :mod:`bipanto.io.fields` (``family``, ``kind``,
  ``layer``, ``stretch``, ``strain``, ``rotation``, ``energy``, ``gap``);
* field data (VTU): ``family_<label> = [code, dim]`` (the gmsh/meshio
  convention: dim 1 for bar families, 0 for hinge families) as the legend of
  the ``family`` codes, and ``param_<name> = [value]`` for the stiffnesses.

Load paths: :func:`write_path` writes an XDMF time series (``.xdmf`` +
``.h5``, see :mod:`bipanto.io.xdmf`) or a VTU series with a ParaView ``.pvd``
collection; the time value is the imposed displacement ``u`` in mm.

Every file is written atomically (temporary name beside the target, then
rename): a failed export never replaces a good file with a half-written one.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from ..lattice.network import SpringNetwork
from .atomic import OutputError, atomic_path, make_readable, write_text
from .fields import as_positions, family_codes, pad3, spring_fields

#: export formats by name and the file suffix each produces
FORMATS: dict[str, str] = {"vtu": ".vtu", "xdmf": ".xdmf", "pvd": ".pvd"}


class MeshExportError(ValueError):
    """An export request that cannot be honoured (unknown format, bad data)."""


def require_meshio():
    """Import meshio, with an install hint when it is missing."""
    try:
        import meshio
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise ImportError(
            "mesh export needs meshio (and h5py for XDMF): pip install 'bipanto[io]'"
        ) from err
    return meshio


def format_of(path: str | os.PathLike, fmt: str | None = None) -> str:
    """The export format named by ``fmt`` or, when ``None``, by the suffix of ``path``."""
    if fmt is None:
        suffix = Path(path).suffix.lower()
        for name, sfx in FORMATS.items():
            if suffix == sfx:
                return name
        raise MeshExportError(
            f"cannot tell the mesh format of {str(path)!r} from its suffix {suffix or '(none)'}; "
            f"use one of {', '.join(FORMATS.values())}"
        )
    name = str(fmt).lower().lstrip(".")
    if name not in FORMATS:
        raise MeshExportError(f"unknown mesh format {fmt!r}; choose one of {', '.join(FORMATS)}")
    return name


def field_data(network: SpringNetwork, params: Mapping[str, float] | None = None) -> dict:
    """Legend of the ``family`` codes and the stiffnesses, as meshio field data."""
    bar_fams = set(network.bar_family.tolist())
    out = {
        f"family_{name}": np.array([code, 1 if name in bar_fams else 0], dtype=np.int32)
        for name, code in family_codes(network).items()
    }
    for name, value in (params or {}).items():
        if isinstance(value, (int, float, np.floating, np.integer)):
            out[f"param_{name}"] = np.array([float(value)])
    return out


def vertex_point_data(network: SpringNetwork) -> dict[str, np.ndarray]:
    """Point data ``vertex_row`` / ``vertex_col``: cell-vertex indices, -1 elsewhere."""
    if network.vertex_ids is None:
        return {}
    row = np.full(network.n_nodes, -1, dtype=np.int32)
    col = np.full(network.n_nodes, -1, dtype=np.int32)
    ii, jj = np.nonzero(network.vertex_ids >= 0)
    ids = network.vertex_ids[ii, jj]
    row[ids], col[ids] = ii, jj
    return {"vertex_row": row, "vertex_col": col}


def mesh_cells(network: SpringNetwork, hinges: bool = True) -> list[tuple[str, np.ndarray]]:
    """meshio cell blocks: bars as ``line``, hinges as ``vertex`` at their node ``s``."""
    cells = [("line", network.bars.astype(np.int64))]
    if hinges and len(network.hinges):
        cells.append(("vertex", network.hinges[:, 1:2].astype(np.int64)))
    return cells


def cell_data(
    network: SpringNetwork,
    positions: np.ndarray | None = None,
    *,
    hinges: bool = True,
    params: Mapping[str, float] | None = None,
    model=None,
    gap: np.ndarray | None = None,
) -> dict[str, list[np.ndarray]]:
    """meshio cell data (one array per cell block) of one state."""
    fields = spring_fields(network, positions, params=params, model=model, gap=gap)
    with_h = hinges and len(network.hinges) > 0
    return {name: [b, h] if with_h else [b] for name, (b, h) in fields.items()}


def to_meshio(
    network: SpringNetwork,
    positions: np.ndarray | None = None,
    *,
    hinges: bool = True,
    params: Mapping[str, float] | None = None,
    model=None,
    gap: np.ndarray | None = None,
    deformed: bool = False,
):
    """One state of a spring network as a :class:`meshio.Mesh`.

    Parameters
    ----------
    network
        The spring network.
    positions
        Node positions ``(n_nodes, 2)``, mm; default the reference configuration.
    hinges
        Also write the hinges as a ``vertex`` cell block.
    params, model
        Stiffnesses (or a prepared model) for the ``energy`` field.
    gap
        Optional contact gap per bar, mm.
    deformed
        Put the points at the current positions instead of the reference ones
        (the ``displacement`` field is written either way).

    Returns
    -------
    meshio.Mesh
        3-D points, point data ``displacement`` ``(n, 3)``, cell data per spring.
    """
    meshio = require_meshio()
    x = as_positions(network, positions)
    points = pad3(x if deformed else network.X)
    return meshio.Mesh(
        points,
        mesh_cells(network, hinges),
        point_data={"displacement": pad3(x - network.X), **vertex_point_data(network)},
        cell_data=cell_data(network, x, hinges=hinges, params=params, model=model, gap=gap),
        field_data=field_data(network, params),
    )


def _vtu_field_data_xml(field_data: Mapping[str, np.ndarray]) -> str:
    """A VTK XML ``<FieldData>`` element with ASCII arrays."""
    rows = []
    for name, data in field_data.items():
        a = np.asarray(data).reshape(-1)
        if np.issubdtype(a.dtype, np.integer):
            vtype, text = "Int64", " ".join(str(int(v)) for v in a)
        else:
            vtype, text = "Float64", " ".join(repr(float(v)) for v in a)
        rows.append(
            f'<DataArray type="{vtype}" Name={quoteattr(str(name))} '
            f'NumberOfTuples="{a.size}" format="ascii">{text}</DataArray>'
        )
    return "<FieldData>\n" + "\n".join(rows) + "\n</FieldData>\n"


def write_vtu(path: str | os.PathLike, mesh) -> Path:
    """Write a meshio mesh to ``path`` as VTU, atomically.

    meshio 5.3.5 silently drops ``field_data`` when writing VTU; it is added
    here as a VTK ``<FieldData>`` element, which VTK (ParaView, pyvista) and
    meshio's reader both read.
    """
    meshio = require_meshio()
    target = Path(path)
    with atomic_path(target) as tmp:
        meshio.write(tmp, mesh, file_format="vtu")
        if mesh.field_data:
            text = tmp.read_text(encoding="utf-8")
            tag = "<UnstructuredGrid>"
            if text.count(tag) != 1:
                raise MeshExportError("unexpected VTU layout from meshio; cannot add field data")
            i = text.index(tag) + len(tag)
            text = text[:i] + "\n" + _vtu_field_data_xml(mesh.field_data) + text[i:].lstrip("\n")
            tmp.write_text(text, encoding="utf-8")
        make_readable(tmp)
    return target


def write_state(
    path: str | os.PathLike,
    network: SpringNetwork,
    positions: np.ndarray | None = None,
    *,
    fmt: str | None = None,
    hinges: bool = True,
    params: Mapping[str, float] | None = None,
    model=None,
    gap: np.ndarray | None = None,
    displacement: float = 0.0,
) -> list[Path]:
    """Export one state (default: the reference mesh).

    Parameters
    ----------
    path
        Target file, ``.vtu`` or ``.xdmf`` (an XDMF file with one time step).
    network, positions, hinges, params, model, gap
        As in :func:`to_meshio`.
    fmt
        ``"vtu"`` or ``"xdmf"``; default from the suffix of ``path``.
    displacement
        Time value of the single XDMF step, mm.

    Returns
    -------
    list of pathlib.Path
        The files written.

    Raises
    ------
    MeshExportError
        Unknown format.
    bipanto.io.atomic.OutputError
        Missing or unwritable directory.
    """
    name = format_of(path, fmt)
    if name == "vtu":
        mesh = to_meshio(network, positions, hinges=hinges, params=params, model=model, gap=gap)
        return [write_vtu(path, mesh)]
    x = as_positions(network, positions)
    gaps = None if gap is None else np.asarray(gap, float)[None]
    return write_series(
        path,
        network,
        [displacement],
        x[None],
        fmt=name,
        hinges=hinges,
        params=params,
        model=model,
        gap=gaps,
        include_reference=False,
    )


def write_series(
    path: str | os.PathLike,
    network: SpringNetwork,
    displacements: Sequence[float] | np.ndarray,
    positions: np.ndarray,
    *,
    fmt: str | None = None,
    hinges: bool = True,
    params: Mapping[str, float] | None = None,
    model=None,
    gap: np.ndarray | None = None,
    include_reference: bool = True,
) -> list[Path]:
    """Export a sequence of states as a time series (time = displacement, mm).

    Parameters
    ----------
    path
        ``.xdmf`` (XDMF + HDF5 beside it) or ``.pvd`` (one ``.vtu`` per step
        named ``<stem>_0000.vtu`` ... beside the collection file).
    network
        The spring network.
    displacements
        Load parameter of each state, mm ``(n,)``.
    positions
        Node positions ``(n, n_nodes, 2)``, mm.
    fmt
        ``"xdmf"`` or ``"pvd"``; default from the suffix.
    hinges, params, model
        As in :func:`to_meshio`.
    gap
        Optional contact gap per step and bar ``(n, m)``, mm.
    include_reference
        Prepend the reference state at ``u = 0`` (handy for animations).

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    name = format_of(path, fmt)
    u = np.asarray(displacements, dtype=float).reshape(-1)
    x = np.asarray(positions, dtype=float)
    if x.shape != (len(u), network.n_nodes, 2):
        raise MeshExportError(
            f"positions must have shape ({len(u)}, {network.n_nodes}, 2), got {x.shape}"
        )
    gaps = None
    if gap is not None:
        gaps = np.asarray(gap, dtype=float)
        if gaps.shape != (len(u), len(network.bars)):
            raise MeshExportError(
                f"gap must have shape ({len(u)}, {len(network.bars)}) per step and bar, "
                f"got {gaps.shape}"
            )
    if include_reference:
        u = np.r_[0.0, u]
        x = np.concatenate([network.X[None], x])
        if gaps is not None:
            gaps = np.concatenate([np.full((1, gaps.shape[1]), np.nan), gaps])
    kw = {"hinges": hinges, "params": params, "model": model}
    if name == "xdmf":
        from .xdmf import write_xdmf_series

        return write_xdmf_series(path, network, u, x, gap=gaps, **kw)
    if name == "vtu":
        raise MeshExportError("a VTU file holds one state; use .pvd (VTU series) or .xdmf")
    return _write_pvd_series(Path(path), network, u, x, gaps, **kw)


def _write_pvd_series(path, network, u, x, gaps, **kw) -> list[Path]:
    """One VTU per state plus a ParaView ``.pvd`` collection that lists them."""
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"cannot write {path}: directory {parent} does not exist")
    width = max(4, len(str(len(u) - 1)))
    written = []
    entries = []
    for k in range(len(u)):
        g = None if gaps is None else gaps[k]
        f = parent / f"{path.stem}_{k:0{width}d}.vtu"
        written.append(write_vtu(f, to_meshio(network, x[k], gap=g, **kw)))
        entries.append(
            f'    <DataSet timestep="{float(u[k])!r}" part="0" file={quoteattr(f.name)}/>'
        )
    text = (
        '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
        + "\n".join(entries)
        + "\n  </Collection>\n</VTKFile>\n"
    )
    write_text(path, text)
    make_readable(path)
    return [*written, path]


def write_path(
    path: str | os.PathLike,
    network: SpringNetwork,
    result,
    *,
    fmt: str | None = None,
    hinges: bool = True,
    model=None,
    gap: np.ndarray | None = None,
    include_reference: bool = True,
) -> list[Path]:
    """Export a :class:`~bipanto.solver.result.PathResult` as a time series.

    ``result.params`` give the spring energies (unless ``model`` is given);
    see :func:`write_series` for the formats and the other arguments.
    """
    if result.n_steps == 0:
        raise MeshExportError("the result holds no equilibrium to export")
    return write_series(
        path,
        network,
        result.displacement,
        result.positions,
        fmt=fmt,
        hinges=hinges,
        params=result.params or None,
        model=model,
        gap=gap,
        include_reference=include_reference,
    )


def export_result(
    out_dir: str | os.PathLike,
    network: SpringNetwork,
    result,
    fmt: str = "xdmf",
    stem: str | None = None,
    reference: bool = False,
) -> list[Path]:
    """Export a load path into ``out_dir`` (the CLI's ``--export`` / ``export``).

    ``fmt="xdmf"`` writes ``<stem>.xdmf`` + ``<stem>.h5`` (and the hinge pair
    ``<stem>_hinges.*``); ``fmt="vtu"`` writes one VTU per state and
    ``<stem>.pvd``. ``reference=True`` also writes ``<stem>_reference.vtu``.
    ``stem`` defaults to the experiment name.
    """
    name = format_of("", fmt)
    stem = stem or result.experiment or "path"
    suffix = {"xdmf": ".xdmf", "vtu": ".pvd", "pvd": ".pvd"}[name]
    out = Path(out_dir)
    files = write_path(out / f"{stem}{suffix}", network, result)
    if reference:
        files += write_state(out / f"{stem}_reference.vtu", network, params=result.params or None)
    return files
