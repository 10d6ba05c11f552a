"""Input and output: atomic files, mesh export (VTU, XDMF), recording shapes and images.

* :mod:`~bipanto.io.atomic` — atomic file writing;
* :mod:`~bipanto.io.fields` — per-spring fields of a state (stretch, rotation, energy ...);
* :mod:`~bipanto.io.mesh` — networks and load paths as meshio meshes, VTU / VTU series;
* :mod:`~bipanto.io.xdmf` — XDMF time series beside their HDF5 data;
* :mod:`~bipanto.io.shapes` — photographs and their pixel → mm maps;
* :mod:`~bipanto.io.serial` — the JSON serialiser of result files and checkpoints.

A base layer: imports only ``lattice`` and ``elements`` (never ``solver``,
``plotting`` or ``cli``).

meshio and h5py are optional (``pip install 'bipanto[io]'``) and imported only
when a mesh is written. The most used functions are importable from here.
"""

from __future__ import annotations

_LAZY = {
    "to_meshio": "mesh", "write_state": "mesh", "write_series": "mesh", "write_path": "mesh",
    "export_result": "mesh", "MeshExportError": "mesh", "spring_fields": "fields",
    "write_xdmf_series": "xdmf", "read_xdmf_series": "xdmf",
}  # fmt: skip

__all__ = sorted(_LAZY)


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
