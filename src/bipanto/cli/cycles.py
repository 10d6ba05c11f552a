"""``bipanto simulate --cycles/--history``: the loading–unloading options and their solve."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from ..experiments import Experiment
from ..solver.history import CYCLE_STEP_MM, check_levels
from .args import CLIError, number


def _levels(text: str) -> np.ndarray:
    try:
        return check_levels([float(v) for v in text.split(",") if v.strip()])
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"--cycles: {err}") from None


def _pair(flag: str):
    def conv(text: str) -> tuple[float, float]:
        try:
            y, h = (float(v) for v in text.split(","))
        except ValueError:
            msg = f"{flag} must be YIELD,HARDENING, got {text!r}"
            raise argparse.ArgumentTypeError(msg) from None
        if not (math.isfinite(y) and y > 0 and math.isfinite(h) and h >= 0):
            raise argparse.ArgumentTypeError(f"{flag}: yield must be > 0 and hardening >= 0")
        return y, h

    return conv


def add_arguments(s: argparse.ArgumentParser) -> None:
    """The loading–unloading options of ``bipanto simulate``."""
    g = s.add_mutually_exclusive_group()
    g.add_argument(
        "--cycles",
        type=_levels,
        metavar="U1,U2,...",
        help="load to each level (mm), unload until the force crosses zero, reload",
    )
    g.add_argument(
        "--history",
        type=Path,
        metavar="FILE.csv",
        help="follow a displacement history (column displacement_mm, optional time_s)",
    )
    s.add_argument(
        "--cycle-step",
        type=number("--cycle-step"),
        default=CYCLE_STEP_MM,
        help=f"displacement step of --cycles, mm (default {CYCLE_STEP_MM})",
    )
    s.add_argument(
        "--plastic-pins",
        type=_pair("--plastic-pins"),
        metavar="M_Y,H_P",
        help="elastoplastic pins: yield moment N·mm, kinematic hardening N·mm/rad",
    )
    s.add_argument(
        "--plastic-bars",
        type=_pair("--plastic-bars"),
        metavar="N_Y,H_E",
        help="elastoplastic bars: yield force N, kinematic hardening N/mm",
    )


def wants_history(args: argparse.Namespace) -> bool:
    """True when ``bipanto simulate`` was asked for cycles or a history."""
    return args.cycles is not None or args.history is not None


def solve(args: argparse.Namespace, exp: Experiment, params: dict[str, float]) -> tuple:
    """``bipanto simulate --cycles/--history``: ``(result, status, plot title)``."""
    from ..cyclic import read_history, simulate_cycles, simulate_history
    from ..experiments.recordings import RecordingError
    from ..solver import ConvergenceError

    plastic = []
    if args.plastic_pins:
        plastic.append("pin")
        params = {**params, "M_y": args.plastic_pins[0], "H_p": args.plastic_pins[1]}
    if args.plastic_bars:
        plastic.append("bar")
        params = {**params, "N_y": args.plastic_bars[0], "H_e": args.plastic_bars[1]}
    try:
        if args.cycles is not None:
            res = simulate_cycles(exp, params, args.cycles, plastic=plastic, step=args.cycle_step)
        else:
            try:
                u, t = read_history(args.history)
            except RecordingError as err:
                raise CLIError(f"bipanto simulate: {err.one_line()}") from None
            res = simulate_history(exp, params, u, times=t, plastic=plastic)
        status = "complete"
    except ConvergenceError as err:
        res, status = err.result, f"INCOMPLETE: {err}"
    return res, status, f"{exp.name}: loading–unloading"
