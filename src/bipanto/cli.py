"""Command-line interface: ``bipanto simulate ...`` (thin over the library).

Every user error ends with a one-line message on stderr and exit code 2;
nothing is written in that case.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from . import cyclic


class CLIError(Exception):
    """A user error to report in one line (exit code 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        raise CLIError(f"{self.prog}: {message}")


def _positive(name: str):
    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not (math.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(f"{name} must be a positive finite number, got {text}")
        return v

    return conv


def _count(name: str):
    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") from None
        if v < 1:
            raise argparse.ArgumentTypeError(f"{name} must be >= 1, got {v}")
        return v

    return conv


def _out_dir(text: str) -> Path:
    p = Path(text)
    if p.exists() and not p.is_dir():
        raise argparse.ArgumentTypeError(f"--out {text} exists and is not a directory")
    return p


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``bipanto`` command."""
    from . import PAPER_PARAMS
    from .experiments import PRESETS

    p = _Parser(prog="bipanto", description="Discrete spring models of bi-pantographic sheets.")
    p.add_argument("--version", action="store_true", help="print the version and exit")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)

    s = sub.add_parser("simulate", help="equilibrium path of one experiment")
    s.add_argument("experiment", help=f"preset name ({', '.join(PRESETS)})")
    s.add_argument(
        "--k-e",
        type=_positive("--k-e"),
        default=PAPER_PARAMS["k_e"],
        help="extensional stiffness, N/mm (default: paper value)",
    )
    s.add_argument(
        "--k-r1",
        type=_positive("--k-r1"),
        default=PAPER_PARAMS["k_r1"],
        help="pin stiffness, N·mm/rad",
    )
    s.add_argument(
        "--k-r2",
        type=_positive("--k-r2"),
        default=PAPER_PARAMS["k_r2"],
        help="fibre bending stiffness, N·mm/rad",
    )
    s.add_argument(
        "--max-displacement",
        type=_positive("--max-displacement"),
        default=50.0,
        help="largest displacement u, mm (default 50)",
    )
    s.add_argument(
        "--steps",
        type=_count("--steps"),
        default=20,
        help="equilibria at u = umax/steps ... umax (default 20)",
    )
    s.add_argument("--rows", type=_count("--rows"), help="override the preset's cell rows N")
    s.add_argument("--cols", type=_count("--cols"), help="override the preset's cell columns M")
    s.add_argument("--out", type=_out_dir, default=Path("out"), help="output directory")
    s.add_argument("--no-plot", action="store_true", help="skip the PNG")
    s.add_argument(
        "--export",
        choices=("vtu", "xdmf"),
        help="also write the path for ParaView (xdmf: <name>.xdmf + .h5; "
        "vtu: <name>_*.vtu + <name>.pvd)",
    )
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    cyclic.add_arguments(s)  # --cycles, --history (loading–unloading)
    s.add_argument(
        "--control",
        choices=("displacement", "arc-length"),
        default="displacement",
        help="displacement: one state per step; arc-length: follow the branch to "
        "--max-displacement through limit points and snap-backs, with stability",
    )
    for mod in _plugins():
        COMMANDS.update(mod.register(sub))
    return p


#: modules that add sub-commands: each has ``register(subparsers) -> {name: handler}``
#: where ``handler(args) -> exit code`` and raises :class:`CLIError` for user errors.
PLUGINS = (
    "bipanto.identification.cli",
    "bipanto.io.cli",
    "bipanto.diagnosis.cli",
    "bipanto.importers.command",
)


def _plugins():
    import importlib
    import importlib.util

    for name in PLUGINS:
        try:
            found = importlib.util.find_spec(name) is not None
        except ModuleNotFoundError:  # parent package not built
            found = False
        if found:
            yield importlib.import_module(name)


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .experiments import PRESETS, build, preset
    from .plotting.curves import plot_force_curves
    from .simulate import simulate
    from .solver import ConvergenceError, NewtonOptions

    name = args.experiment.upper()
    if name not in PRESETS:
        raise CLIError(
            f"bipanto simulate: unknown experiment {args.experiment!r}; "
            f"choose one of {', '.join(PRESETS)}"
        )
    exp = preset(name)
    if args.rows or args.cols:
        kind, rows, cols, reinf = PRESETS[name]
        exp = build(name, kind, args.rows or rows, args.cols or cols, reinforced=reinf)
    params = {"k_e": args.k_e, "k_r1": args.k_r1, "k_r2": args.k_r2}
    if cyclic.wants_history(args):
        return cyclic.run_cli(args, exp, params)
    u = args.max_displacement * np.arange(1, args.steps + 1) / args.steps
    t0 = time.perf_counter()
    show = not args.quiet and sys.stderr.isatty()
    try:
        res = simulate(
            exp, params, u, NewtonOptions(on_failure="raise"), progress=show, control=args.control
        )
    except ConvergenceError as err:
        res = err.result
        status = f"INCOMPLETE: {err}"
    else:
        status = "complete"
    wall = time.perf_counter() - t0
    args.out.mkdir(parents=True, exist_ok=True)
    res.to_csv(args.out / "force.csv")
    res.to_json(args.out / "result.json")
    files = ["force.csv", "result.json"]
    if not args.no_plot and res.n_steps:
        plot_force_curves(
            {name: (res.displacement, res.force)},
            args.out / "force.png",
            title=f"{name}: k_e={args.k_e:g}, k_r1={args.k_r1:g}, k_r2={args.k_r2:g}",
        )
        files.append("force.png")
    if args.export and res.n_steps:
        from .io.mesh import export_result

        files += [p.name for p in export_result(args.out, exp.network, res, args.export)]
    print(res.report())
    print(f"  wall time {wall:.3f} s; wrote {', '.join(str(args.out / f) for f in files)}")
    if not res.complete:
        print(status, file=sys.stderr)
        return 1
    return 0


def _run_simulate(args: argparse.Namespace) -> int:
    return _cmd_simulate(args)


COMMANDS: dict = {"simulate": _run_simulate}


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``bipanto`` console script; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.version:
            from . import __version__

            print(f"bipanto {__version__}")
            return 0
        if args.command is None:
            parser.print_help()
            return 2
        return COMMANDS[args.command](args)
    except CLIError as err:
        print(str(err), file=sys.stderr)
        return 2
    except (ValueError, KeyError, OSError) as err:
        msg = err.args[0] if isinstance(err, KeyError) and err.args else err
        print(f"bipanto {getattr(args, 'command', '')}: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("bipanto: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    # `python -m bipanto.cli`: run the imported module's main, so that plugins raise
    # the same CLIError class as the one caught there (not this __main__ copy's)
    from bipanto.cli import main as _main

    sys.exit(_main())
