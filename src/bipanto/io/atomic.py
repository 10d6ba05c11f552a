"""Atomic file output: write to a temporary name beside the target, then rename.

A half-written file never replaces a good one, and a killed process leaves
either the old file or the new one.
"""

from __future__ import annotations

import contextlib
import csv
import io
import os
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import IO


class OutputError(OSError):
    """An output file cannot be written (unwritable directory, bad name, ...)."""


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    Use for writers that take a file name (matplotlib, meshio, ...).
    """
    target = Path(path)
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"cannot write {target}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise OutputError(f"cannot write {target}: directory {parent} is not writable")
    sfx = target.suffix if suffix is None else suffix
    fd, tmp = tempfile.mkstemp(prefix=f".{target.stem}.", suffix=f".tmp{sfx}", dir=parent)
    os.close(fd)
    # mkstemp creates 0600; the final file gets the permissions open() would give
    os.chmod(tmp, 0o666 & ~_umask())
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.replace(tmp_path, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w") -> Iterator[IO]:
    """Open a temporary file beside ``path`` for writing; rename onto ``path`` on close."""
    if mode not in ("w", "wb"):
        raise ValueError("atomic_open supports mode 'w' or 'wb'")
    with atomic_path(path) as tmp:
        kw = {"encoding": "utf-8", "newline": ""} if mode == "w" else {}
        with open(tmp, mode, **kw) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically (UTF-8)."""
    with atomic_open(path, "w") as fh:
        fh.write(text)


def write_csv(path: str | os.PathLike, rows: Iterable[Sequence]) -> None:
    """Write ``rows`` (the header first) as CSV to ``path`` atomically (``\\n`` line ends)."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(rows)
    write_text(path, buf.getvalue())


def make_readable(path: str | os.PathLike) -> None:
    """Give a file the permissions of a plain ``open()`` (``0o666`` less the umask).

    Temporary files from :func:`atomic_path` are created ``0o600``; exports
    meant for other programs and users call this before the rename.
    """
    os.chmod(path, 0o666 & ~_umask())


def _umask() -> int:
    """The process umask, read without changing it where the OS allows."""
    with contextlib.suppress(OSError, ValueError):
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    mask = os.umask(0o022)  # fallback: briefly set, then restore
    os.umask(mask)
    return mask
