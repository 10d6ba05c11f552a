"""Scripting and command-line entry points for loading–unloading simulations.

:func:`simulate_cycles` (load to each level, unload to zero force, reload) and
:func:`simulate_history` (any displacement history) are to paths with memory
what :func:`bipanto.simulate` is to monotone paths. :func:`read_history` reads a
history file (``displacement_mm`` column, optional ``time_s``).
``bipanto simulate A1 --cycles 10,20,30,40,50`` and ``--history FILE.csv`` run
through :func:`add_arguments` and :func:`run_cli`.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from .experiments import Experiment
from .model import SpringModel
from .solver.history import CYCLE_STEP_MM, HistoryResult, check_levels, cycle_history
from .solver.history import solve_history as _solve_history
from .solver.newton import PathSolver
from .solver.options import NewtonOptions


def _model(exp: Experiment, params: Mapping[str, float], plastic: Sequence[str]) -> SpringModel:
    if plastic:
        from .physics.plasticity import plastic_model

        return plastic_model(exp.network, params, plastic)
    return SpringModel(exp.network, params)


def simulate_cycles(
    experiment: str | Experiment,
    params: Mapping[str, float],
    levels: Sequence[float],
    *,
    plastic: Sequence[str] = (),
    step: float = CYCLE_STEP_MM,
    options: NewtonOptions | None = None,
) -> HistoryResult:
    """Load to each of ``levels`` (mm), unload until the force crosses zero, reload.

    Parameters
    ----------
    experiment
        Preset name or :class:`~bipanto.experiments.Experiment`.
    params
        ``k_e``, ``k_r1``, ``k_r2`` and, for ``plastic`` families, ``M_y``,
        ``H_p`` (pins) / ``N_y``, ``H_e`` (bars).
    levels
        Increasing peak displacements, mm.
    plastic
        Spring families that yield (``"pin"``, ``"bar"``); empty: elastic.
    step
        Displacement step between recorded states, mm.
    options
        Newton options.
    """
    from .simulate import as_experiment

    exp = as_experiment(experiment)
    solver = PathSolver(_model(exp, params, plastic), exp.reduction(), options)
    return cycle_history(solver, levels, step, exp.name)


def simulate_history(
    experiment: str | Experiment,
    params: Mapping[str, float],
    displacements: Sequence[float] | np.ndarray,
    *,
    times: Sequence[float] | np.ndarray | None = None,
    plastic: Sequence[str] = (),
    options: NewtonOptions | None = None,
) -> HistoryResult:
    """Equilibria at each displacement of a history (mm, time order) from u = 0.

    Parameters as :func:`simulate_cycles`; ``times`` (s) label the states.
    """
    from .simulate import as_experiment

    exp = as_experiment(experiment)
    solver = PathSolver(_model(exp, params, plastic), exp.reduction(), options)
    return _solve_history(solver, displacements, times, exp.name)


def simulate_spec_history(
    spec,
    experiment: Experiment,
    params: Mapping[str, float],
    displacements: np.ndarray,
    sensitivities: bool = False,
    options: NewtonOptions | None = None,
) -> HistoryResult:
    """A model spec's machine force along a displacement history (unloading included).

    For specs without memory of their own (:class:`~bipanto.modelspec.BaseSpec`
    and the :class:`~bipanto.physics.spec_base.PhysicsSpec` candidates without
    a compliant clamp); :func:`~bipanto.identification.tasks.run_task` sends
    every path that reverses here.
    """
    from .modelspec import BASE_PARAMETERS, BaseSpec
    from .physics.spec_base import PhysicsSpec

    if isinstance(spec, BaseSpec):
        model = SpringModel(experiment.network, {k: params[k] for k in BASE_PARAMETERS})
    elif isinstance(spec, PhysicsSpec):
        sim, model, setup = spec.prepare(experiment, params)
        if setup is not None:
            raise ValueError(f"{spec.name}: a compliant clamp cannot follow an unloading path")
    else:
        raise TypeError(f"{getattr(spec, 'name', spec)!r} cannot follow an unloading path")
    solver = PathSolver(model, experiment.reduction(), options)
    return _solve_history(solver, displacements, None, experiment.name, sensitivities)


def read_history(path: str | Path) -> tuple[np.ndarray, np.ndarray | None]:
    """``(displacement, time)`` of a history CSV (``displacement_mm``, optional ``time_s``).

    Raises
    ------
    RecordingError
        Naming the file and line of the first problem.
    """
    from .experiments.validation import TIME_COLUMN, Problem, RecordingError, read_table

    P: list[Problem] = []
    got = read_table(Path(path), ("displacement_mm",), P, optional=(TIME_COLUMN,))
    if got is None:
        raise RecordingError(P)
    lines, a = got
    t = a[:, 1].copy() if a.shape[1] > 1 else None
    if t is not None:
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            k = int(bad[0])
            raise RecordingError(
                [
                    Problem(
                        str(path),
                        f"column {TIME_COLUMN}: {t[k + 1]:g} s after {t[k]:g} s "
                        "(time must increase strictly)",
                        line=int(lines[k + 1]),
                    )
                ]
            )
    return a[:, 0].copy(), t


# -- command line ------------------------------------------------------------------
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
        type=float,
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


def run_cli(args: argparse.Namespace, exp: Experiment, params: dict[str, float]) -> int:
    """``bipanto simulate --cycles/--history``: solve, write ``force.csv``, ``result.json``, PNG."""
    from .cli import CLIError
    from .experiments.recordings import RecordingError
    from .plotting.curves import plot_force_curves
    from .solver import ConvergenceError

    plastic = []
    if args.plastic_pins:
        plastic.append("pin")
        params = {**params, "M_y": args.plastic_pins[0], "H_p": args.plastic_pins[1]}
    if args.plastic_bars:
        plastic.append("bar")
        params = {**params, "N_y": args.plastic_bars[0], "H_e": args.plastic_bars[1]}
    if not (math.isfinite(args.cycle_step) and args.cycle_step > 0):
        raise CLIError(f"bipanto simulate: --cycle-step must be > 0 mm, got {args.cycle_step}")
    t0 = time.perf_counter()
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
    wall = time.perf_counter() - t0
    args.out.mkdir(parents=True, exist_ok=True)
    res.to_csv(args.out / "force.csv")
    res.to_json(args.out / "result.json")
    files = ["force.csv", "result.json"]
    if not args.no_plot and res.n_steps:
        plot_force_curves(
            {exp.name: (res.displacement, res.force)},
            args.out / "force.png",
            title=f"{exp.name}: loading–unloading",
        )
        files.append("force.png")
    if args.export and res.n_steps:
        from .io.mesh import export_result

        files += [p.name for p in export_result(args.out, exp.network, res, args.export)]
    print(res.report())
    print(f"  wall time {wall:.3f} s; wrote {', '.join(str(args.out / f) for f in files)}")
    if status != "complete":
        import sys

        print(status, file=sys.stderr)
        return 1
    return 0
