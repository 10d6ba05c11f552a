"""``bipanto export`` and ``bipanto render`` (a plugin of :mod:`bipanto.cli`).

``bipanto export A1 --max-displacement 50 --steps 20 --format xdmf --out DIR``
simulates the load path and writes it for ParaView (``--reference`` adds the
reference mesh). ``bipanto render A1 B1 --at 25 50 --data DIR --out DIR``
draws the simulated deformed shapes over the recordings (paper Fig. 10).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like 800x600, got {text!r}") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise argparse.ArgumentTypeError(f"size must be 16..8192 pixels per side, got {text}")
    return w, h


def _stiffness_args(p, positive) -> None:
    from ..experiments import PAPER_PARAMS

    p.add_argument(
        "--k-e",
        type=positive("--k-e"),
        default=PAPER_PARAMS["k_e"],
        help="extensional stiffness, N/mm (default: paper value)",
    )
    p.add_argument(
        "--k-r1",
        type=positive("--k-r1"),
        default=PAPER_PARAMS["k_r1"],
        help="pin stiffness, N·mm/rad",
    )
    p.add_argument(
        "--k-r2",
        type=positive("--k-r2"),
        default=PAPER_PARAMS["k_r2"],
        help="fibre bending stiffness, N·mm/rad",
    )


def register(subparsers) -> dict:
    """Add the ``export`` and ``render`` sub-commands; returns ``{name: handler}``."""
    from ..cli import _count, _out_dir, _positive
    from ..experiments import PRESETS

    e = subparsers.add_parser("export", help="simulate a load path and export it for ParaView")
    e.add_argument("experiment", help=f"preset name ({', '.join(PRESETS)})")
    _stiffness_args(e, _positive)
    e.add_argument(
        "--max-displacement",
        type=_positive("--max-displacement"),
        default=50.0,
        help="largest displacement u, mm (default 50)",
    )
    e.add_argument(
        "--steps",
        type=_count("--steps"),
        default=20,
        help="equilibria at u = umax/steps ... umax (default 20)",
    )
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
    e.add_argument("--out", type=_out_dir, default=Path("out"), help="output directory")

    r = subparsers.add_parser("render", help="deformed shapes over the experiment (Fig. 10)")
    r.add_argument("experiments", nargs="+", help="preset names, one row each")
    r.add_argument(
        "--at",
        type=_positive("--at"),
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
    _stiffness_args(r, _positive)
    r.add_argument(
        "--steps",
        type=_count("--steps"),
        default=20,
        help="equilibria on the simulated path up to the largest --at",
    )
    r.add_argument(
        "--panel-size",
        type=_size,
        default=(800, 600),
        metavar="WxH",
        help="pixels per panel (default 800x600)",
    )
    r.add_argument("--out", type=_out_dir, default=Path("out"), help="output directory")
    r.add_argument("--name", default="deformed_shapes.png", help="output file name")
    return {"export": _cmd_export, "render": _cmd_render}


def _params(args) -> dict[str, float]:
    return {"k_e": args.k_e, "k_r1": args.k_r1, "k_r2": args.k_r2}


def _experiment(name: str, command: str):
    from ..cli import CLIError
    from ..experiments import PRESETS, preset

    key = name.upper()
    if key not in PRESETS:
        raise CLIError(
            f"bipanto {command}: unknown experiment {name!r}; choose one of {', '.join(PRESETS)}"
        )
    return preset(key)


def _cmd_export(args: argparse.Namespace) -> int:
    from ..simulate import simulate
    from ..solver import ConvergenceError, NewtonOptions
    from .mesh import export_result

    exp = _experiment(args.experiment, "export")
    u = args.max_displacement * np.arange(1, args.steps + 1) / args.steps
    try:
        res = simulate(exp, _params(args), u, NewtonOptions(on_failure="raise"))
    except ConvergenceError as err:
        res = err.result
        print(f"INCOMPLETE: {err}", file=sys.stderr)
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


def _cmd_render(args: argparse.Namespace) -> int:
    from ..cli import CLIError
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
        params=_params(args),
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
