"""Argument converters and argument groups shared by the ``bipanto`` commands.

Every converter raises ``argparse.ArgumentTypeError`` (argparse turns it into
a one-line usage error, exit 2) or :class:`CLIError` with the flag named.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping
from pathlib import Path

from ..experiments import PAPER_PARAMS


class CLIError(Exception):
    """A user error to report in one line (exit code 2)."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one-line :class:`CLIError` s."""

    def error(self, message: str) -> None:  # one line, exit 2
        raise CLIError(f"{self.prog}: {message}")


def number(name: str, low: float = 0.0, high: float = math.inf, open_high: bool = False):
    """Converter of a finite number ``low < v`` (``< high`` when ``open_high``, else ``≤``)."""

    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        above = v < high if open_high else v <= high
        if not (math.isfinite(v) and v > low and above):
            what = (
                "be a positive finite number"
                if (low, high) == (0.0, math.inf)
                else f"lie in ({low:g}, {high:g})"
            )
            raise argparse.ArgumentTypeError(f"{name} must {what}, got {text}")
        return v

    return conv


def integer(name: str, low: int = 1):
    """Converter of an integer ``>= low``."""

    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") from None
        if v < low:
            raise argparse.ArgumentTypeError(f"{name} must be >= {low}, got {v}")
        return v

    return conv


def out_dir(text: str) -> Path:
    """An output directory (may not exist yet; must not be a file)."""
    p = Path(text)
    if p.exists() and not p.is_dir():
        raise argparse.ArgumentTypeError(f"--out {text} exists and is not a directory")
    return p


def split_names(text: str) -> list[str]:
    """``"a, b,c"`` -> ``["a", "b", "c"]``."""
    return [t.strip() for t in text.split(",") if t.strip()]


def listing(values: Mapping[str, float]) -> str:
    """``{"k_e": 20, ...}`` -> ``"20,10,50"`` (a default of :func:`stiffnesses`)."""
    return ",".join(f"{v:g}" for v in values.values())


def stiffnesses(text: str, known: tuple[str, ...], flag: str) -> dict[str, float]:
    """``"20,10,50"`` (in ``known`` order) or ``"k_e=20,k_r2=50"``; positive values."""
    out: dict[str, float] = {}
    for k, part in enumerate(split_names(text)):
        name, _, val = part.rpartition("=")
        if not name:
            if k >= len(known):
                raise CLIError(f"bipanto: {flag}: more values than parameters ({', '.join(known)})")
            name = known[k]
        if name not in known:
            raise CLIError(
                f"bipanto: {flag}: unknown parameter {name!r} (known: {', '.join(known)})"
            )
        try:
            v = float(val)
        except ValueError:
            raise CLIError(f"bipanto: {flag}: {val!r} is not a number") from None
        if not (math.isfinite(v) and v > 0):
            raise CLIError(f"bipanto: {flag}: {name} must be a positive finite number, got {val}")
        out[name] = v
    return out


def stiffness_args(p: argparse.ArgumentParser) -> None:
    """``--k-e``, ``--k-r1``, ``--k-r2`` with the paper's identified values as defaults."""
    units = {"k_e": "extensional stiffness, N/mm", "k_r1": "pin stiffness, N·mm/rad"}
    units["k_r2"] = "fibre bending stiffness, N·mm/rad"
    for name, value in PAPER_PARAMS.items():
        flag = "--" + name.replace("_", "-")
        p.add_argument(
            flag, type=number(flag), default=value, help=f"{units[name]} (default {value})"
        )


def stiffness_values(args: argparse.Namespace) -> dict[str, float]:
    """The values of :func:`stiffness_args`."""
    return {n: getattr(args, n) for n in PAPER_PARAMS}


def path_args(p: argparse.ArgumentParser) -> None:
    """``--max-displacement`` and ``--steps`` of a simulated load path."""
    p.add_argument(
        "--max-displacement",
        type=number("--max-displacement"),
        default=50.0,
        help="largest displacement u, mm (default 50)",
    )
    p.add_argument(
        "--steps",
        type=integer("--steps"),
        default=20,
        help="equilibria at u = umax/steps ... umax (default 20)",
    )


def dataset_args(p: argparse.ArgumentParser, dask_help: str | None = None) -> None:
    """The data set, ``--workers`` and ``--dask`` of every data command."""
    p.add_argument("dataset", type=Path, help="data set directory (one subdirectory per test)")
    p.add_argument(
        "--workers", type=integer("--workers"), default=1, help="worker processes (default 1)"
    )
    p.add_argument(
        "--dask",
        metavar="local|ADDRESS",
        help=dask_help
        or "run on Dask: 'local' starts a LocalCluster of --workers processes "
        "(closed after), anything else is a scheduler address (tcp://host:port)",
    )


def size(text: str) -> tuple[int, int]:
    """``"800x600"`` -> ``(800, 600)`` pixels (16..8192 per side)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like 800x600, got {text!r}") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise argparse.ArgumentTypeError(f"size must be 16..8192 pixels per side, got {text}")
    return w, h
