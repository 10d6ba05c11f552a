"""Force–displacement recordings: read, validate and write the data-set format.

A data set is a directory of experiment directories, each holding
``experiment.toml``, ``force.csv`` and optionally ``shapes.csv`` and
``image_<u>.png`` (format: ``docs/recordings.rst``). Everything is
validated when the set is loaded, before any fitting: :func:`load_dataset`
collects every problem of every recording and raises one
:class:`RecordingError` naming each file with its line or key (the checks of
each file are in :mod:`.validation`).
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..io.atomic import write_text
from . import validation
from .branches import Branches, split_branches
from .experiment import PAPER_PIVOT, Experiment, build
from .validation import (  # noqa: F401  (re-exported: the public names of the format)
    EPS_RANGE_MM,
    FORCE_COLUMNS,
    MAX_CELLS,
    SHAPE_COLUMNS,
    TIME_COLUMN,
    Problem,
    RecordingError,
    read_force,
    read_toml,
)

_IMAGE = re.compile(r"^image_(.+)\.png$")


@dataclass(frozen=True, eq=False)
class Shapes:
    """Tracked vertex positions (DIC). Arrays of one length ``m``.

    Attributes
    ----------
    displacement : (m,) mm
    row, col : (m,) int
        Cell vertex ``(row, col)``.
    xy : (m, 2) mm
        Measured position in the specimen's reference frame.
    time : (m,) s or None
        Frame times when ``shapes.csv`` has a ``time_s`` column (cyclic records).
    """

    displacement: np.ndarray
    row: np.ndarray
    col: np.ndarray
    xy: np.ndarray
    time: np.ndarray | None = None

    def nodes(self, network) -> np.ndarray:
        """Node id of every entry: the ``(row, col) → node`` map of ``network``, ``(m,)``."""
        if network.vertex_ids is None:
            raise ValueError("the network has no cell-vertex map")
        return network.vertex_ids[self.row, self.col].astype(np.int64)

    def at(self, u: float, tol: float = 1e-6) -> Shapes | None:
        """The entries recorded at displacement ``u`` (± ``tol`` mm), or ``None``."""
        m = np.abs(self.displacement - u) <= tol
        if not m.any():
            return None
        t = None if self.time is None else self.time[m]
        return Shapes(self.displacement[m], self.row[m], self.col[m], self.xy[m], t)

    def position(self, row: int, col: int) -> np.ndarray:
        """Measured position of vertex ``(row, col)`` (first entry), mm."""
        hit = np.flatnonzero((self.row == row) & (self.col == col))
        if not hit.size:
            raise KeyError(f"vertex ({row}, {col}) is not tracked")
        return self.xy[hit[0]]


def read_shapes(path: str | Path) -> Shapes:
    """Read and validate one ``shapes.csv`` on its own (no specimen or record checks).

    Raises :class:`RecordingError` naming the file and line of every problem.
    """
    P: list[Problem] = []
    got = validation.read_shapes(Path(path), None, math.inf, P, (-math.inf, math.inf))
    if got is None:
        raise RecordingError(P)
    return Shapes(*got)


@dataclass(frozen=True, eq=False)
class Recording:
    """One experiment's recording (``experiment.toml`` + ``force.csv`` ...).

    Attributes
    ----------
    name, kind
        Experiment name and test kind (``"extension"``, ``"shear"``, ``"point"``).
    rows, columns
        Cells N (vertical) and M (horizontal).
    eps_mm, beta_deg
        Half cell diagonal ε (mm) and rhombus bar angle (degrees).
    reinforced
        Boundary cells' centre nodes held by the clamps.
    pivot_mm, load_vertex
        Point test only: pivot relative to vertex (0, 0) (mm) and the driven
        vertex ``(i, j)`` (``None``: top-right).
    displacement, force : (n,)
        The machine record, mm and N, in time order: displacement strictly
        increasing from ≥ 0 without ``time``; with ``time`` it may repeat and
        reverse (loading–unloading cycles, see :attr:`branches`).
    shapes
        Optional tracked vertex positions.
    images
        Displacement (mm) -> photograph path.
    provenance
        The ``[provenance]`` table (``source``, ``synthetic``, ...).
    extra
        Unknown top-level keys and tables, kept and ignored.
    path
        The recording directory (``None`` if built in memory).
    time : (n,) s or None
        Sample times when ``force.csv`` has a ``time_s`` column.
    """

    name: str
    kind: str
    rows: int
    columns: int
    eps_mm: float
    displacement: np.ndarray
    force: np.ndarray
    beta_deg: float = 30.0
    reinforced: bool = False
    pivot_mm: tuple[float, float] = PAPER_PIVOT
    load_vertex: tuple[int, int] | None = None
    shapes: Shapes | None = None
    images: dict[float, Path] = field(default_factory=dict)
    provenance: dict[str, Any] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None
    time: np.ndarray | None = None

    @property
    def branches(self) -> Branches:
        """Loading and unloading branches of the record (one for a monotone record)."""
        return split_branches(self.displacement)

    @property
    def cyclic(self) -> bool:
        """True when the record has more than one branch (it unloads somewhere)."""
        return self.time is not None and len(self.branches) > 1

    def loading_curve(self) -> tuple[np.ndarray, np.ndarray]:
        """``(u, f)`` of a monotone record, displacement strictly increasing (mm, N).

        A record without ``time_s`` is returned as it is. A dense record with ``time_s`` that
        is one loading branch (repeated or jittering crosshead readings) is sorted by
        displacement, and the forces at a repeated displacement are averaged.

        Raises
        ------
        ValueError
            For a loading–unloading record: the paper's cost and the dense χ² compare
            monotone curves; cyclic records are simulated with ``bipanto simulate --cycles``.
        """
        u, f = self.displacement, self.force
        if self.time is None:
            return u, f
        if self.cyclic:
            raise ValueError(
                f"recording {self.name}: a loading–unloading record "
                f"({len(self.branches)} branches); fits and diagnosis read monotone "
                "records only (see the loading–unloading page of the docs)"
            )
        order = np.argsort(u, kind="stable")
        us, inverse = np.unique(u[order], return_inverse=True)
        fs = np.bincount(inverse, weights=f[order]) / np.bincount(inverse)
        return us, fs

    @property
    def build_args(self) -> tuple:
        """Hashable arguments of :func:`~bipanto.experiments.build` for this specimen."""
        return (
            self.name,
            self.kind,
            int(self.rows),
            int(self.columns),
            float(self.eps_mm),
            math.radians(self.beta_deg),
            bool(self.reinforced),
            tuple(map(float, self.pivot_mm)),
            self.load_vertex,
        )

    def experiment(self) -> Experiment:
        """The :class:`~bipanto.experiments.Experiment` this recording describes."""
        n, k, r, c, e, b, reinf, piv, lv = self.build_args
        return build(n, k, r, c, e, b, reinf, piv, lv)

    @property
    def u_max(self) -> float:
        """Largest recorded displacement, mm."""
        return float(self.displacement.max())

    @property
    def f_max(self) -> float:
        """Largest measured force magnitude, N."""
        return float(np.abs(self.force).max())

    def save(self, directory: str | Path) -> Path:
        """Write this recording into ``directory`` (created), files written atomically."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        files = {"experiment.toml": _toml_text(self)}
        cols = [self.displacement, self.force]
        head = list(FORCE_COLUMNS)
        if self.time is not None:
            cols, head = [self.time, *cols], [TIME_COLUMN, *head]
        rows = "".join(",".join(f"{v:.10g}" for v in row) + "\n" for row in zip(*cols))
        files["force.csv"] = ",".join(head) + "\n" + rows
        if self.shapes is not None:
            s = self.shapes
            body = "".join(
                f"{u:.10g},{i},{j},{x:.10g},{y:.10g}\n"
                for u, i, j, (x, y) in zip(s.displacement, s.row, s.col, s.xy)
            )
            head = ",".join(SHAPE_COLUMNS)
            if s.time is not None:
                body = "".join(f"{line},{t:.10g}\n" for line, t in zip(body.splitlines(), s.time))
                head += "," + TIME_COLUMN
            files["shapes.csv"] = head + "\n" + body
        for name, text in files.items():
            write_text(d / name, text)
            share(d / name)
        return d


@dataclass(frozen=True, eq=False)
class DataSet:
    """A validated set of recordings with unique names (in directory order)."""

    recordings: tuple[Recording, ...]
    path: Path | None = None

    @property
    def names(self) -> list[str]:
        """Experiment names."""
        return [r.name for r in self.recordings]

    def __len__(self) -> int:
        return len(self.recordings)

    def __iter__(self) -> Iterator[Recording]:
        return iter(self.recordings)

    def __getitem__(self, name: str) -> Recording:
        for r in self.recordings:
            if r.name == name:
                return r
        raise KeyError(f"no experiment {name!r} in the data set (has {', '.join(self.names)})")

    def subset(self, names: list[str] | tuple[str, ...]) -> DataSet:
        """The recordings named, in the given order (unknown names: ``KeyError``)."""
        return DataSet(tuple(self[n] for n in names), self.path)

    def save(self, directory: str | Path) -> Path:
        """Write every recording into ``directory/<name>/``."""
        d = Path(directory)
        for r in self.recordings:
            r.save(d / r.name)
        return d


# -- reading -------------------------------------------------------------------
def load_dataset(path: str | Path) -> DataSet:
    """Read and validate every recording of a data set directory.

    A subdirectory is a recording when it holds ``experiment.toml`` or
    ``force.csv``; other entries (README, hidden directories) are ignored.

    Raises
    ------
    RecordingError
        Listing every problem of every recording (files named with line/key).
    """
    root = Path(path)
    if not root.is_dir():
        what = "is not a directory" if root.exists() else "does not exist"
        raise RecordingError([Problem(str(root), f"data set directory {what}")])
    dirs = sorted(
        d
        for d in root.iterdir()
        if d.is_dir()
        and not d.name.startswith((".", "_"))
        and ((d / "experiment.toml").exists() or (d / "force.csv").exists())
    )
    if not dirs:
        raise RecordingError(
            [
                Problem(
                    str(root), "no recordings (subdirectories with experiment.toml and force.csv)"
                )
            ]
        )
    problems: list[Problem] = []
    recs: list[Recording] = []
    for d in dirs:
        try:
            recs.append(load_recording(d))
        except RecordingError as err:
            problems.extend(err.problems)
    seen: dict[str, Path] = {}
    for r in recs:
        if r.name in seen:
            problems.append(
                Problem(
                    str(r.path / "experiment.toml"),
                    f"name {r.name!r} is also used by {seen[r.name]}",
                    key="name",
                )
            )
        seen.setdefault(r.name, r.path)
    if problems:
        raise RecordingError(problems)
    return DataSet(tuple(recs), root)


def load_recording(path: str | Path) -> Recording:
    """Read and validate one recording directory (raises :class:`RecordingError`)."""
    d = Path(path)
    P: list[Problem] = []
    meta = read_toml(d / "experiment.toml", P)
    u, f, t = read_force(d / "force.csv", P)
    shapes = None
    if meta is not None and u is not None and (d / "shapes.csv").exists():
        t_range = (float(t[0]), float(t[-1])) if t is not None else None
        got = validation.read_shapes(d / "shapes.csv", meta, float(u.max()), P, t_range)
        shapes = Shapes(*got) if got is not None else None
    images: dict[float, Path] = {}
    for p in sorted(d.glob("image_*.png")):
        try:
            images[float(_IMAGE.match(p.name).group(1))] = p
        except (AttributeError, ValueError):
            P.append(Problem(str(p), "image name must be image_<displacement mm>.png"))
    if P:
        raise RecordingError(P)
    rec = Recording(displacement=u, force=f, shapes=shapes, images=images, path=d, time=t, **meta)
    try:
        rec.experiment()
    except ValueError as err:
        key = "test.load_vertex" if "load vertex" in str(err) else "specimen"
        raise RecordingError(
            [Problem(str(d / "experiment.toml"), f"the specimen cannot be built: {err}", key=key)]
        ) from None
    return rec


def share(path: str | Path) -> None:
    """Give a written file the usual permissions (``0666 & ~umask``).

    :func:`~bipanto.io.atomic.write_text` renames a ``mkstemp`` file, which
    is private (0600); data sets are meant to be shared.
    """
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(path, 0o666 & ~mask)


def _toml_text(r: Recording) -> str:
    def val(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'

    test = {"kind": r.kind, "reinforced": r.reinforced}
    if r.kind == "point":
        test["pivot_mm"] = list(r.pivot_mm)
        if r.load_vertex is not None:
            test["load_vertex"] = list(r.load_vertex)
    tables = {
        "specimen": {
            "rows": r.rows,
            "columns": r.columns,
            "eps_mm": float(r.eps_mm),
            "beta_deg": float(r.beta_deg),
        },
        "test": test,
        "provenance": dict(r.provenance),
    }
    out = [f"name = {val(r.name)}"]
    for name, tbl in tables.items():
        out.append(f"\n[{name}]")
        out += [f"{k} = {val(v)}" for k, v in tbl.items() if not isinstance(v, dict)]
    return "\n".join(out) + "\n"
