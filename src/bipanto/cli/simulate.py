"""``bipanto simulate``, ``bipanto export`` and ``bipanto render``: one experiment's path.

``bipanto simulate A1`` writes the force curve (CSV, JSON, PNG);
``bipanto export A1 --format xdmf`` writes the path for ParaView (``--reference``
adds the reference mesh); ``bipanto render A1 B1 --at 25 50 --data DIR`` draws
the simulated deformed shapes over the recordings (paper Fig. 10).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from . import cycles
from .args import (
    CLIError,
    integer,
    number,
    out_dir,
    path_args,
    size,
    stiffness_args,
    stiffness_values,
)


def register(subparsers) -> dict:
    """Add ``simulate``, ``export`` and ``render``; returns ``{name: handler}``."""
    from ..experiments import PRESETS

    s = subparsers.add_parser("simulate", help="equilibrium path of one experiment")
    s.add_argument("experiment", help=f"preset name ({', '.join(PRESETS)})")
    stiffness_args(s)
    path_args(s)
    s.add_argument("--rows", type=integer("--rows"), help="override the preset's cell rows N")
    s.add_argument("--cols", type=integer("--cols"), help="override the preset's cell columns M")
    s.add_argument("--out", type=out_dir, default=Path("out"), help="output directory")
    s.add_argument("--no-plot", action="store_true", help="skip the PNG")
    s.add_argument(
        "--export",
        choices=("vtu", "xdmf"),
        help="also write the path for ParaView (xdmf: <name>.xdmf + .h5; "
        "vtu: <name>_*.vtu + <name>.pvd)",
    )
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.add_argument(
        "--control",
        choices=("displacement", "arc-length"),
        default="displacement",
        help="displacement: one state per step; arc-length: follow the branch to "
        "--max-displacement through limit points and snap-backs, with stability",
    )
    cycles.add_arguments(s)  # --cycles, --history (loading–unloading)

    e = subparsers.add_parser("export", help="simulate a load path and export it for ParaView")
    e.add_argument("experiment", help=f"preset name ({', '.join(PRESETS)})")
    stiffness_args(e)
    path_args(e)
    e.add_argument(
        "--format",
        choices=("xdmf", "vtu"),
        default="xdmf",
        help="xdmf: <name>.xdmf + .h5 time series (default); vtu: one .vtu per state + <name>.pvd",
    )
    e.add_argument(
        "--reference",
        action="store_true",
        help="also write the reference mesh <name>_reference.vtu",
    )
    e.add_argument("--out", type=out_dir, default=Path("out"), help="output directory")

    r = subparsers.add_parser("render", help="deformed shapes over the experiment (Fig. 10)")
    r.add_argument("experiments", nargs="+", help="preset names, one row each")
    r.add_argument(
        "--at",
        type=number("--at"),
        nargs="+",
        required=True,
        metavar="U",
        help="displacements to show, mm, one column each",
    )
    r.add_argument(
        "--data",
        type=Path,
        help="data set directory with <experiment>/shapes.csv and image_<u>.png (optional)",
    )
    r.add_argument(
        "--field",
        default="stretch",
        choices=("stretch", "strain", "energy", "layer", "family"),
        help="bar field to colour by (default stretch)",
    )
    stiffness_args(r)
    r.add_argument(
        "--steps",
        type=integer("--steps"),
        default=20,
        help="equilibria on the simulated path up to the largest --at",
    )
    r.add_argument(
        "--panel-size",
        type=size,
        default=(800, 600),
        metavar="WxH",
        help="pixels per panel (default 800x600)",
    )
    r.add_argument("--out", type=out_dir, default=Path("out"), help="output directory")
    r.add_argument("--name", default="deformed_shapes.png", help="output file name")
    return {"simulate": run_simulate, "export": run_export, "render": run_render}


def _experiment(name: str, command: str):
    from ..experiments import PRESETS, preset

    key = name.upper()
    if key not in PRESETS:
        raise CLIError(
            f"bipanto {command}: unknown experiment {name!r}; choose one of {', '.join(PRESETS)}"
        )
    return preset(key)


def _path(exp, args: argparse.Namespace, progress: bool = False):
    """The solved path up to ``--max-displacement`` and a status line."""
    from ..simulate import simulate
    from ..solver import ConvergenceError, NewtonOptions

    u = args.max_displacement * np.arange(1, args.steps + 1) / args.steps
    try:
        res = simulate(
            exp,
            stiffness_values(args),
            u,
            NewtonOptions(on_failure="raise"),
            progress=progress,
            control=getattr(args, "control", "displacement"),
        )
    except ConvergenceError as err:
        return err.result, f"INCOMPLETE: {err}"
    return res, "complete"


def run_simulate(args: argparse.Namespace) -> int:
    """Handler of ``bipanto simulate``."""
    from ..experiments import PRESETS, build
    from ..plotting.curves import plot_force_curves

    exp = _experiment(args.experiment, "simulate")
    name = exp.name
    if args.rows or args.cols:
        kind, rows, cols, reinf = PRESETS[name]
        exp = build(name, kind, args.rows or rows, args.cols or cols, reinforced=reinf)
    t0 = time.perf_counter()
    if cycles.wants_history(args):
        res, status, title = cycles.solve(args, exp, stiffness_values(args))
    else:
        res, status = _path(exp, args, not args.quiet and sys.stderr.isatty())
        title = f"{name}: k_e={args.k_e:g}, k_r1={args.k_r1:g}, k_r2={args.k_r2:g}"
    wall = time.perf_counter() - t0
    args.out.mkdir(parents=True, exist_ok=True)
    res.to_csv(args.out / "force.csv")
    res.to_json(args.out / "result.json")
    files = ["force.csv", "result.json"]
    if not args.no_plot and res.n_steps:
        plot_force_curves(
            {name: (res.displacement, res.force)},
            args.out / "force.png",
            title=title,
        )
        files.append("force.png")
    if args.export and res.n_steps:
        from ..io.mesh import export_result

        files += [p.name for p in export_result(args.out, exp.network, res, args.export)]
    print(res.report())
    print(f"  wall time {wall:.3f} s; wrote {', '.join(str(args.out / f) for f in files)}")
    if status != "complete":
        print(status, file=sys.stderr)
        return 1
    return 0


def run_export(args: argparse.Namespace) -> int:
    """Handler of ``bipanto export``."""
    from ..io.mesh import export_result

    exp = _experiment(args.experiment, "export")
    res, status = _path(exp, args)
    if status != "complete":
        print(status, file=sys.stderr)
    if res is None or res.n_steps == 0:
        print("bipanto export: no equilibrium converged; nothing written", file=sys.stderr)
        return 1
    args.out.mkdir(parents=True, exist_ok=True)
    files = export_result(args.out, exp.network, res, args.format, reference=args.reference)
    print(
        f"{exp.name}: {res.n_steps} states, u = {res.displacement[0]:.4g} … "
        f"{res.displacement[-1]:.4g} mm"
    )
    print(f"  wrote {', '.join(str(f) for f in files)}")
    return 0 if res.complete else 1


def run_render(args: argparse.Namespace) -> int:
    """Handler of ``bipanto render``."""
    from ..plotting.render import deformed_shapes

    exps = [_experiment(n, "render").name for n in args.experiments]
    if args.data is not None and not args.data.is_dir():
        raise CLIError(f"bipanto render: --data {args.data} is not a directory")
    if Path(args.name).name != args.name or not args.name.lower().endswith(".png"):
        raise CLIError(
            f"bipanto render: --name must be a plain file name ending in .png, got {args.name!r}"
        )
    args.out.mkdir(parents=True, exist_ok=True)
    info = deformed_shapes(
        exps,
        args.at,
        args.out / args.name,
        params=stiffness_values(args),
        data=args.data,
        field=args.field,
        steps=args.steps,
        panel_size=args.panel_size,
    )
    for p in info.panels:
        extra = []
        if p.get("points"):
            extra.append(f"{p['points']} tracked points, RMS distance {p['rms_mm']:.3g} mm")
        if p.get("image"):
            extra.append(f"photo {Path(p['image']).name}")
        print(
            f"{p['title']}: F = {p['force_N']:.4g} N" + (f"; {'; '.join(extra)}" if extra else "")
        )
    print(f"  wrote {info.path} ({info.size[0]}x{info.size[1]} px, {info.seconds:.2f} s)")
    return 0
