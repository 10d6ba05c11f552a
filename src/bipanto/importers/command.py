"""``bipanto import``: a testing machine's export (and DIC) -> one recording.

``bipanto import --machine FILE [--dic DIR] --specimen rows=9,columns=9
--test extension [--reinforced] --out DATASET/A1`` prints what it detected
(layout, units, columns, registration residual, time offset) and writes
``experiment.toml``, ``force.csv`` and ``shapes.csv``.
"""

from __future__ import annotations

import argparse
import math
import warnings
from pathlib import Path


def _specimen(text: str) -> dict[str, float]:
    out: dict[str, float] = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        key, eq, val = item.partition("=")
        key = {"cols": "columns"}.get(key.strip(), key.strip())
        if not eq or key not in ("rows", "columns", "eps_mm", "beta_deg"):
            raise argparse.ArgumentTypeError(
                f"--specimen: {item!r} must be rows=N, columns=M, eps_mm=E or beta_deg=B"
            )
        try:
            v = float(val)
        except ValueError:
            raise argparse.ArgumentTypeError(f"--specimen: {key}={val!r} is not a number") from None
        if key in ("rows", "columns") and not (v.is_integer() and v >= 1):
            raise argparse.ArgumentTypeError(f"--specimen: {key} must be an integer >= 1")
        if not (math.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(f"--specimen: {key} must be positive")
        out[key] = v
    if "rows" not in out or "columns" not in out:
        raise argparse.ArgumentTypeError("--specimen needs rows=N,columns=M")
    return out


def _number(flag: str, positive: bool = False):
    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag} must be a number, got {text!r}") from None
        if not math.isfinite(v) or (positive and v <= 0):
            raise argparse.ArgumentTypeError(f"{flag} must be a {'positive ' * positive}number")
        return v

    return conv


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``import`` sub-command."""
    p = subparsers.add_parser(
        "import", help="turn a testing machine's (and DIC) export into a recording"
    )
    p.add_argument("--machine", type=Path, required=True, help="machine export (any layout)")
    p.add_argument("--dic", type=Path, help="DIC export: a file or a directory of files")
    p.add_argument(
        "--specimen",
        type=_specimen,
        required=True,
        help="rows=N,columns=M[,eps_mm=E,beta_deg=B] (default ε = 17/√2 mm, β = 30°)",
    )
    p.add_argument("--test", choices=("extension", "shear", "point"), required=True)
    p.add_argument("--reinforced", action="store_true", help="boundary centre nodes clamped")
    p.add_argument("--out", type=Path, required=True, help="recording directory, e.g. DATASET/A1")
    p.add_argument("--name", help="experiment name (default: the --out directory's name)")
    p.add_argument(
        "--columns",
        help="column map for other layouts: time=NAME,displacement=NAME:UNIT,force=N:kN "
        "(names or 1-based numbers; units when the file has none)",
    )
    p.add_argument("--scale", type=_number("--scale", True), help="DIC calibration, mm per unit")
    p.add_argument("--rotation", type=_number("--rotation"), help="camera rotation hint, degrees")
    p.add_argument(
        "--time-offset", type=_number("--time-offset"), help="machine time minus DIC time, s"
    )
    p.add_argument(
        "--frame-interval",
        type=_number("--frame-interval", True),
        help="seconds between DIC frames (exports without frame times)",
    )
    p.add_argument(
        "--tolerance",
        type=_number("--tolerance", True),
        help="largest RMS registration residual, mm (default 2 %% of the vertex spacing)",
    )
    return p


def register(subparsers) -> dict:
    """Plugin hook of :mod:`bipanto.cli`: ``{name: handler}``."""
    add_parser(subparsers)
    return {"import": run}


def run(args: argparse.Namespace) -> int:
    """Run ``bipanto import``; user errors raise the CLI's one-line error."""
    import numpy as np

    from ..cli import CLIError
    from ..experiments.recordings import RecordingError
    from . import ImportFormatError, ImportFormatWarning, import_test, read_dic, read_machine

    sp = args.specimen
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ImportFormatWarning)
            machine = read_machine(args.machine, args.columns)
            print(machine.report())
            tracks = read_dic(args.dic) if args.dic is not None else None
            if tracks is not None:
                print(tracks.report())
            rec, reg, match, notes = import_test(
                machine, args.out, rows=int(sp["rows"]), columns=int(sp["columns"]),
                kind=args.test, reinforced=args.reinforced,
                eps_mm=sp.get("eps_mm", 17.0 / math.sqrt(2.0)), beta_deg=sp.get("beta_deg", 30.0),
                tracks=tracks, scale=args.scale, rotation=args.rotation,
                time_offset=args.time_offset, frame_interval=args.frame_interval,
                tolerance=args.tolerance, name=args.name,
            )  # fmt: skip
    except ImportFormatError as err:
        raise CLIError(f"bipanto import: {err}") from None
    except RecordingError as err:
        msg = err.one_line()
        raise CLIError(f"bipanto import: the imported recording is invalid: {msg}") from None
    for w in caught:
        if issubclass(w.category, ImportFormatWarning):
            print(f"warning: {w.message}")
    if reg is not None:
        print(reg.report())
    if match is not None:
        print(match.report())
    for n in notes:
        print(f"  note: {n}")
    n_shapes = 0 if rec.shapes is None else len(np.unique(rec.shapes.displacement))
    print(
        f"wrote {args.out}: force.csv {rec.displacement.size} samples to {rec.u_max:.4g} mm"
        + (f", shapes.csv {n_shapes} frames" if n_shapes else "")
    )
    return 0
