"""What every data command does around its work: load and validate, output directory,
sharing of written files, and the interrupt/error guard (checkpoint kept, exit 130)."""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from .args import CLIError


def prepare(args: argparse.Namespace, cmd: str):
    """``(dataset, cost settings)`` of a data command, validated before anything is written."""
    from ..experiments.recordings import RecordingError, load_dataset
    from ..identification.cost import CostSettings

    if args.out.exists() and not args.out.is_dir():
        raise CLIError(f"bipanto {cmd}: --out {args.out} exists and is not a directory")
    try:
        settings = CostSettings(shape_weight=getattr(args, "shape_weight", 0.0))
    except ValueError as err:
        raise CLIError(f"bipanto {cmd}: {err}") from None
    try:
        ds = load_dataset(args.dataset)
    except RecordingError as err:
        msg = err.one_line().replace("\n", " ")
        raise CLIError(f"bipanto {cmd}: invalid data set: {msg}") from None
    for rec in ds:
        try:
            rec.loading_curve()
        except ValueError as err:
            where = rec.path / "force.csv" if rec.path is not None else rec.name
            raise CLIError(f"bipanto {cmd}: {where}: {err}") from None
    return ds, settings


def make_out(out: Path, cmd: str) -> None:
    """Create the output directory (after every argument and the data set were validated)."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise CLIError(f"bipanto {cmd}: cannot create --out {out}: {err}") from None


def share(out: Path, files: list[str]) -> None:
    """Give written files the permissions of a plain ``open()``."""
    from ..experiments.recordings import share as share_file

    for f in files:
        share_file(out / Path(f).name)


def wrote(out: Path, files: list[str]) -> str:
    """The closing ``wrote ...`` line."""
    return f"wrote {', '.join(str(out / Path(f).name) for f in files)}"


def show_progress(args: argparse.Namespace) -> bool:
    """A progress bar unless ``--quiet`` or stderr is not a terminal."""
    return not args.quiet and sys.stderr.isatty()


def _terminate_as_interrupt(signum, frame):  # pragma: no cover - signal path
    raise KeyboardInterrupt


def caused_by_interrupt(err: BaseException | None) -> bool:
    """Whether ``err`` is, or was raised from, a ``KeyboardInterrupt``.

    An interrupt raised by the SIGTERM handler while C code runs can come out
    wrapped: numba's unpickling of a cached kernel turns it into a
    ``SystemError`` whose cause is the interrupt.
    """
    seen: set[int] = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, KeyboardInterrupt):
            return True
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return False


def guarded(cmd: str, out: Path, checkpoint: str, body) -> int:
    """Run ``body()``; an interrupt (Ctrl-C, SIGTERM) exits 130 naming the checkpoint."""
    from ..identification.checkpoint import CheckpointMismatch
    from ..identification.executors import WorkerError
    from ..identification.optimize import FitError

    old = signal.signal(signal.SIGTERM, _terminate_as_interrupt)
    try:
        return body()
    except BaseException as err:
        if isinstance(err, WorkerError):  # not a user error: exit 1, a rerun resumes
            print(f"bipanto {cmd}: {err}".replace("\n", " "), file=sys.stderr)
            return 1
        if caused_by_interrupt(err):
            print(
                f"bipanto {cmd}: interrupted; finished evaluations are saved in "
                f"{out / checkpoint}; rerun the same command to resume",
                file=sys.stderr,
            )
            return 130
        if isinstance(err, (CheckpointMismatch, FitError, ImportError, ConnectionError)):
            raise CLIError(f"bipanto {cmd}: {err}".replace("\n", " ")) from None
        raise
    finally:
        signal.signal(signal.SIGTERM, old)
