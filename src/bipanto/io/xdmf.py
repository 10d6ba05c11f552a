"""XDMF time series of a load path (``.xdmf`` + ``.h5``), written atomically.

Two meshio 5.3.5 traps are handled here (both measured with meshio 5.3.5):

1. ``meshio.xdmf.TimeSeriesWriter`` opens its HDF5 file as
   ``filename.stem + ".h5"`` in the *current directory*, not beside the
   ``.xdmf``; the ``.xdmf`` then points at a missing file (ParaView 5.11
   segfaults on it). :class:`_BesideWriter` opens the HDF5 file beside the
   ``.xdmf`` instead (the reference written into the ``.xdmf`` is the bare
   file name, i.e. relative to the ``.xdmf``) — no ``chdir``.
2. A ``Mixed`` topology of ``line`` and ``vertex`` cells cannot be written so
   that every reader agrees: meshio's writer fails on ``line`` blocks in a
   mixed topology, meshio's reader expects no node count after a
   ``Polyvertex`` entry and VTK's (ParaView's) reader requires one. So the
   bars and the hinges go to two single-topology series:
   ``<stem>.xdmf`` (+ ``<stem>.h5``, ``Polyline`` cells, one per bar) and
   ``<stem>_hinges.xdmf`` (+ ``<stem>_hinges.h5``, ``Polyvertex`` cells at the
   hinge nodes). Both have the same points and the same ``displacement``
   point data, so *Warp By Vector* works on either.

3. ParaView 5.11 (checked with ``pvpython``): its ``Xdmf3Reader*`` aborts on
   meshio's ``Polyline``/``Polyvertex`` topologies without ``NodesPerElement``,
   and its legacy ``XDMFReader`` shows meshio's static ``mesh`` grid as a
   second, undeformed block. :func:`_normalise` adds ``NodesPerElement``,
   inlines geometry and topology into every time step (same HDF5 datasets,
   nothing copied) and drops the static grid; meshio, pyvista and all three
   ParaView readers then read one block per step.

Atomicity: all files are first written into a fresh hidden directory beside
the target, then renamed into place (HDF5 files first, then the ``.xdmf``
files), so a failed export leaves any earlier export untouched.

The ``family`` legend, the stiffnesses and the meaning of the time value are
stored as ``<Information>`` elements of the XDMF domain.
"""

from __future__ import annotations

import copy
import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np

from ..lattice.network import SpringNetwork
from .atomic import OutputError
from .fields import BAR_FIELDS, HINGE_FIELDS, family_codes, pad3, spring_fields
from .mesh import MeshExportError, require_meshio

HINGE_SUFFIX = "_hinges"


def _writer_class():
    """meshio's TimeSeriesWriter with its HDF5 file beside the ``.xdmf``."""
    meshio = require_meshio()
    try:
        import h5py
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise ImportError("XDMF export needs h5py: pip install 'bipanto[io]'") from err

    class _BesideWriter(meshio.xdmf.TimeSeriesWriter):
        def __enter__(self):
            # meshio 5.3.5 uses Path(filename.stem + ".h5"), relative to the cwd
            self.h5_filename = str(self.filename.with_suffix(".h5"))
            self.h5_file = h5py.File(self.h5_filename, "w")
            return self

    return _BesideWriter


_XI = "{http://www.w3.org/2003/XInclude}include"
_NODES_PER_ELEMENT = {"Polyline": "2", "Polyvertex": "1"}


def _normalise(xdmf: Path) -> None:
    """Rewrite a meshio time series so that every XDMF reader agrees (see module doc)."""
    ET.register_namespace("xi", "http://www.w3.org/2003/XInclude")
    tree = ET.parse(xdmf)
    domain = tree.getroot().find("Domain")
    mesh = next((g for g in domain.findall("Grid") if g.get("Name") == "mesh"), None)
    series = next((g for g in domain.findall("Grid") if g.get("GridType") == "Collection"), None)
    if mesh is None or series is None:  # pragma: no cover - meshio changed its layout
        return
    geometry, topology = mesh.find("Geometry"), mesh.find("Topology")
    npe = _NODES_PER_ELEMENT.get(topology.get("TopologyType", ""))
    if npe is not None:
        topology.set("NodesPerElement", npe)
    for k, step in enumerate(series.findall("Grid")):
        step.set("Name", f"step{k}")
        step.set("GridType", "Uniform")
        for inc in step.findall(_XI):
            step.remove(inc)
        step.insert(0, copy.deepcopy(topology))
        step.insert(0, copy.deepcopy(geometry))
    domain.remove(mesh)
    tree.write(xdmf, encoding="utf-8", xml_declaration=True)


def hinge_path(path: str | os.PathLike) -> Path:
    """The companion hinge series of an ``.xdmf`` path (``<stem>_hinges.xdmf``)."""
    p = Path(path)
    return p.with_name(p.stem + HINGE_SUFFIX + ".xdmf")


def _information(domain, network: SpringNetwork, params: Mapping[str, float] | None) -> None:
    legend = ";".join(f"{code}={name}" for name, code in family_codes(network).items())
    ET.SubElement(domain, "Information", Name="family_legend", Value=legend)
    ET.SubElement(domain, "Information", Name="time", Value="imposed displacement u, mm")
    if params:
        text = ";".join(
            f"{k}={float(v):.12g}"
            for k, v in params.items()
            if isinstance(v, (int, float, np.floating, np.integer))
        )
        ET.SubElement(domain, "Information", Name="params", Value=text)


def write_xdmf_series(
    path: str | os.PathLike,
    network: SpringNetwork,
    displacements: np.ndarray,
    positions: np.ndarray,
    *,
    hinges: bool = True,
    params: Mapping[str, float] | None = None,
    model=None,
    gap: np.ndarray | None = None,
) -> list[Path]:
    """Write states ``positions[k]`` at times ``displacements[k]`` as XDMF series.

    Parameters
    ----------
    path
        Target ``.xdmf`` file; its ``.h5`` is written beside it.
    network
        The spring network.
    displacements
        Time values (imposed displacement), mm ``(n,)``.
    positions
        Node positions ``(n, n_nodes, 2)``, mm.
    hinges
        Also write the hinge series ``<stem>_hinges.xdmf`` / ``.h5``.
    params, model
        Stiffnesses or a model, for the ``energy`` field.
    gap
        Optional contact gap ``(n, m)`` per step and bar, mm.

    Returns
    -------
    list of pathlib.Path
        ``[<stem>.xdmf, <stem>.h5]`` (+ the hinge pair).
    """
    target = Path(path)
    if target.suffix.lower() != ".xdmf":
        raise MeshExportError(f"an XDMF series needs a .xdmf file name, got {str(path)!r}")
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"cannot write {target}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise OutputError(f"cannot write {target}: directory {parent} is not writable")
    writer_cls = _writer_class()
    u = np.asarray(displacements, dtype=float).reshape(-1)
    states = [
        spring_fields(
            network, positions[k], params=params, model=model, gap=None if gap is None else gap[k]
        )
        for k in range(len(u))
    ]
    # (file stem, cell type, connectivity, 0 = bar / 1 = hinge values, fields left out)
    parts = [(target.stem, "line", network.bars, 0, HINGE_FIELDS)]
    if hinges and len(network.hinges):
        parts.append(
            (
                target.stem + HINGE_SUFFIX,
                "vertex",
                network.hinges[:, 1:2],
                1,
                (*BAR_FIELDS, "layer"),
            )
        )
    points = pad3(network.X)
    tmpdir = Path(tempfile.mkdtemp(prefix=f".{target.stem}.", suffix=".tmp", dir=parent))
    try:
        for stem, cell_type, conn, which, skip in parts:
            with writer_cls(tmpdir / f"{stem}.xdmf") as w:
                w.write_points_cells(points, [(cell_type, np.asarray(conn, dtype=np.int64))])
                _information(w.domain, network, params)
                for k in range(len(u)):
                    w.write_data(
                        float(u[k]),
                        point_data={"displacement": pad3(positions[k] - network.X)},
                        cell_data={
                            name: [vals[which]]
                            for name, vals in states[k].items()
                            if name not in skip
                        },
                    )
            _normalise(tmpdir / f"{stem}.xdmf")
        written = []
        for ext in (".h5", ".xdmf"):  # data first: the .xdmf never points at a stale .h5 name
            for stem, *_ in parts:
                os.replace(tmpdir / f"{stem}{ext}", parent / f"{stem}{ext}")
                written.append(parent / f"{stem}{ext}")
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)
    order = [parent / f"{stem}{ext}" for stem, *_ in parts for ext in (".xdmf", ".h5")]
    return [p for p in order if p in written]


def read_xdmf_series(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, list, list]:
    """Read an XDMF series back with meshio (for checks and post-processing).

    Returns
    -------
    times : (n,) mm
    points : (n_nodes, 3) mm
    cells : list of meshio cell blocks
    steps : list of ``(point_data, cell_data)`` per time step
    """
    meshio = require_meshio()
    with meshio.xdmf.TimeSeriesReader(str(path)) as r:
        points, cells = r.read_points_cells()
        times, steps = [], []
        for k in range(r.num_steps):
            t, pd, cd = r.read_data(k)
            times.append(t)
            steps.append((pd, cd))
    return np.asarray(times), np.asarray(points), cells, steps
