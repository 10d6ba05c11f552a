"""Imported records -> a bipanto recording (``experiment.toml``, ``force.csv``, ``shapes.csv``).

The force record keeps the loading branch of the crosshead displacement,
zeroed at the first sample, in the machine's order, with repeated or
receding displacements (a quantised crosshead, noise) dropped so that it
increases strictly as the format requires. Shapes are the registered vertex
positions of the frames inside that branch. The recording is written to a
temporary directory, validated with :func:`~bipanto.experiments.load_recording`
and only then moved into place.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..experiments.recordings import Recording, Shapes, load_recording
from .errors import ImportFormatError
from .machine import MachineRecord
from .registration import Registration
from .timing import FrameMatch, match_frames
from .tracks import Tracks

DEFAULT_EPS = 17.0 / math.sqrt(2.0)


@dataclass(frozen=True, eq=False)
class ForceRecord:
    """The loading branch written to ``force.csv`` (mm, N) and how it was cut.

    ``time`` (s) is the machine time of each kept sample (None without a
    time channel); ``zero`` the crosshead position subtracted, mm; ``sign``
    -1 when the machine counted tension negative.
    """

    displacement: np.ndarray
    force: np.ndarray
    time: np.ndarray | None
    zero: float
    sign: float
    t_peak: float | None
    notes: tuple[str, ...]


def force_branch(m: MachineRecord) -> ForceRecord:
    """The strictly increasing loading branch of a machine record."""
    notes = []
    u = m.displacement - m.displacement[0]
    f = m.force.copy()
    sign = 1.0
    if -u.min() > u.max():
        sign = -1.0
        u = -u
        notes.append("displacement counted negative in tension: sign flipped")
    top = u >= 0.5 * u.max()
    if np.median(f[top]) < 0:
        f = -f
        notes.append("force counted negative in tension: sign flipped")
    k_peak = int(np.argmax(u))
    if k_peak < u.size - 1:
        notes.append(f"{u.size - 1 - k_peak} samples after the largest displacement dropped")
    u, f = u[: k_peak + 1], f[: k_peak + 1]
    t = m.time[: k_peak + 1] if m.time is not None else None
    prev = np.concatenate([[-np.inf], np.maximum.accumulate(u)[:-1]])
    keep = u > prev
    if (~keep).sum():
        notes.append(
            f"{int((~keep).sum())} samples not beyond the previous displacement dropped "
            "(force.csv needs strictly increasing displacement)"
        )
    if keep.sum() < 2 or u.max() <= 0:
        raise ImportFormatError(f"{m.path}: the crosshead displacement never increases")
    return ForceRecord(
        u[keep], f[keep], None if t is None else t[keep], float(m.displacement[0]), sign,
        None if t is None else float(t[-1]), tuple(notes),
    )  # fmt: skip


def driven_displacement(tracks: Tracks, reg: Registration, kind: str, m1: int, n1: int):
    """(f,) displacement of the driven side per frame measured by DIC, mm (NaN: lost)."""
    X0 = reg.apply(tracks.reference)
    Xk = reg.apply(tracks.xy)
    if kind == "extension":
        sel, comp = reg.col == m1 - 1, 0
    elif kind == "shear":
        sel, comp = reg.col == m1 - 1, 1
    else:
        sel, comp = (reg.col == m1 - 1) & (reg.row == n1 - 1), 1
    if not sel.any():
        return None
    d = Xk[:, sel, comp] - X0[sel, comp]
    with np.errstate(all="ignore"):
        out = np.nanmean(d, axis=1)
    return out


def frame_times(tracks: Tracks, frame_interval: float | None) -> np.ndarray:
    """(f,) DIC time of each frame, s."""
    if frame_interval is not None:
        return (tracks.frames - tracks.frames[0]) * float(frame_interval)
    if tracks.time is not None and np.isfinite(tracks.time).all():
        return tracks.time - tracks.time[0]
    src = tracks.files[0] if tracks.files else "DIC"
    raise ImportFormatError(
        f"{src}: the {tracks.layout} export has no frame times; give --frame-interval S "
        "(seconds between frames)"
    )


def shapes_of(
    tracks: Tracks, reg: Registration, match: FrameMatch, force: ForceRecord
) -> tuple[Shapes | None, list[str]]:
    """Vertex positions of the frames inside the loading branch."""
    notes = []
    X = reg.apply(tracks.xy)
    rows = []
    seen = set()
    umax = float(force.displacement[-1])
    late = 0
    for k in np.flatnonzero(match.matched):
        u = float(match.displacement[k])  # already zeroed and signed like force.csv
        if force.t_peak is not None and match.machine_time[k] > force.t_peak:
            late += 1
            continue
        key = f"{u:.10g}"
        if not 0 < u <= umax or key in seen:
            continue
        seen.add(key)
        ok = (reg.vertex >= 0) & np.isfinite(X[k]).all(axis=1)
        for j in np.flatnonzero(ok):
            rows.append((float(key), reg.row[j], reg.col[j], X[k, j, 0], X[k, j, 1]))
    if late:
        notes.append(f"{late} frames after the largest displacement left out")
    unmatched = int((~match.matched).sum())
    if unmatched:
        notes.append(f"{unmatched} frames match no force sample (outside the record)")
    if not rows:
        return None, notes
    a = np.array(rows, float)
    return Shapes(a[:, 0], a[:, 1].astype(int), a[:, 2].astype(int), a[:, 3:5]), notes


def build(
    name: str,
    machine: MachineRecord,
    *,
    rows: int,
    columns: int,
    kind: str,
    reinforced: bool = False,
    eps_mm: float = DEFAULT_EPS,
    beta_deg: float = 30.0,
    tracks: Tracks | None = None,
    registration: Registration | None = None,
    match: FrameMatch | None = None,
) -> tuple[Recording, list[str]]:
    """The recording of an import, with notes on what was cut."""
    fr = force_branch(machine)
    notes = list(fr.notes)
    shapes = None
    prov = {
        "source": f"imported by bipanto import from {machine.path.name} ({machine.layout})"
        + (f" and {len(tracks.files)} {tracks.layout} file(s)" if tracks is not None else ""),
        "synthetic": False,
        "machine_file": str(machine.path),
        "machine_sha256": machine.sha256,
        "machine_layout": machine.layout,
        "displacement_zero_mm": fr.zero,
    }
    if tracks is not None and registration is not None and match is not None:
        shapes, more = shapes_of(tracks, registration, match, fr)
        notes += more
        prov.update(
            {
                "dic_layout": tracks.layout,
                "dic_files": [str(f) for f in tracks.files],
                "dic_sha256": [tracks.sha256.get(str(f), "") for f in tracks.files],
                "time_offset_s": match.offset,
                "registration_scale_mm_per_unit": registration.scale,
                "registration_rotation_deg": registration.rotation_deg,
                "registration_mirror": registration.mirror,
                "registration_rms_mm": registration.rms,
            }
        )
    rec = Recording(
        name=name, kind=kind, rows=rows, columns=columns, eps_mm=float(eps_mm),
        displacement=fr.displacement, force=fr.force, beta_deg=float(beta_deg),
        reinforced=reinforced, shapes=shapes, provenance=prov,
    )  # fmt: skip
    return rec, notes


def write(rec: Recording, out: str | Path) -> Path:
    """Write ``rec`` into ``out``: saved beside it, validated, then moved in place."""
    target = Path(out)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        rec.save(tmp)
        load_recording(tmp)  # the same checks as every later load
        target.mkdir(exist_ok=True)
        for f in ("experiment.toml", "force.csv", "shapes.csv"):
            if (tmp / f).exists():
                os.replace(tmp / f, target / f)
            elif (target / f).exists():
                (target / f).unlink()  # a stale file from an earlier import
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return target


def import_test(
    machine: MachineRecord,
    out: str | Path,
    *,
    rows: int,
    columns: int,
    kind: str,
    reinforced: bool = False,
    eps_mm: float = DEFAULT_EPS,
    beta_deg: float = 30.0,
    tracks: Tracks | None = None,
    network=None,
    scale: float | None = None,
    rotation: float | None = None,
    time_offset: float | None = None,
    frame_interval: float | None = None,
    tolerance: float | None = None,
    name: str | None = None,
):
    """Register, match and write one test; returns ``(recording, registration, match, notes)``."""
    from ..experiments import build as build_experiment
    from .registration import register

    reg = match = None
    if tracks is not None:
        if network is None:
            exp = build_experiment(
                "x", kind, rows, columns, eps_mm, math.radians(beta_deg), reinforced
            )
            network = exp.network
        reg = register(
            tracks, network, scale=scale, rotation=rotation, kind=kind, tolerance=tolerance
        )
        if machine.time is None:
            raise ImportFormatError(
                f"{machine.path}: no time channel, so DIC frames cannot be matched; give "
                "--columns time=...,displacement=...,force=..."
            )
        ft = frame_times(tracks, frame_interval)
        n1, m1 = network.vertex_ids.shape
        dic_u = driven_displacement(tracks, reg, kind, m1, n1)
        fr = force_branch(machine)
        mu = fr.sign * (machine.displacement - machine.displacement[0])
        match = match_frames(
            ft, machine.time, mu, offset=time_offset, dic_u=dic_u,
            source=str(tracks.files[0]) if tracks.files else "DIC",
        )  # fmt: skip
    rec, notes = build(
        name or Path(out).name, machine, rows=rows, columns=columns, kind=kind,
        reinforced=reinforced, eps_mm=eps_mm, beta_deg=beta_deg, tracks=tracks,
        registration=reg, match=match,
    )  # fmt: skip
    write(rec, out)
    return rec, reg, match, notes
