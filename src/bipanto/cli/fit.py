"""``bipanto fit`` and ``bipanto loss-surface``.

Both commands validate the whole data set first, checkpoint every evaluation
in the output directory and resume from it when rerun with the same arguments
(Ctrl-C or ``kill`` loses no finished evaluation).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..experiments import PAPER_PARAMS, PAPER_START
from ..identification.optimize import PAPER_METHODS
from .args import CLIError, dataset_args, integer, listing, split_names, stiffnesses
from .run import guarded, make_out, prepare, share, show_progress, wrote

CHECKPOINT = "checkpoint.jsonl"
SURFACE_CHECKPOINT = "loss_surface.checkpoint.jsonl"


def common_args(p: argparse.ArgumentParser) -> None:
    """Data set, executor, full-field weight and output flags of the identification commands."""
    dataset_args(p)
    p.add_argument(
        "--shape-weight",
        type=float,
        default=0.0,
        help="weight of the full-field (shapes.csv) term (default 0: forces only)",
    )
    p.add_argument("--restart", action="store_true", help="ignore an existing checkpoint in --out")
    p.add_argument("--svg", action="store_true", help="also write SVG figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def register(subparsers) -> dict:
    """Add ``fit`` and ``loss-surface``; returns ``{name: handler}``."""
    f = subparsers.add_parser("fit", help="identify k_e, k_r1, k_r2 from a data set")
    common_args(f)
    f.add_argument(
        "--method",
        choices=PAPER_METHODS,
        default="least-squares",
        help="optimiser (paper: nelder-mead)",
    )
    f.add_argument(
        "--start",
        default=listing(PAPER_START),
        help="start values k_e,k_r1,k_r2 or name=value,... (default: the paper's start)",
    )
    f.add_argument("--fix", default="", help="parameters held at the start, e.g. k_r2")
    f.add_argument(
        "--train", default="", help="fit these experiments only (e.g. A1,B1); predict the others"
    )
    f.add_argument(
        "--max-evaluations",
        type=integer("--max-evaluations"),
        default=None,
        help="evaluation budget (exit code 1 when reached before convergence)",
    )
    f.add_argument("--out", type=Path, default=Path("fit-out"), help="output directory")
    s = subparsers.add_parser("loss-surface", help="cost on a ±span grid (paper Fig. 9)")
    common_args(s)
    s.add_argument(
        "--params",
        default=listing(PAPER_PARAMS),
        help="grid centre k_e,k_r1,k_r2 (default: the paper's optimum)",
    )
    s.add_argument("--span", type=float, default=0.3, help="relative half width (default 0.3)")
    s.add_argument("--n", type=int, default=9, help="points per axis (default 9)")
    s.add_argument("--pair", default="k_r1,k_r2", help="surface parameters (default k_r1,k_r2)")
    s.add_argument("--line", default="k_e", help="parameter of the 1-D curve (default k_e)")
    s.add_argument("--out", type=Path, default=Path("loss-surface-out"), help="output directory")
    return {"fit": run_fit, "loss-surface": run_surface}


def run_fit(args: argparse.Namespace) -> int:
    from ..identification.optimize import fit
    from ..identification.parameters import Parameters
    from ..modelspec import BaseSpec
    from ..plotting.fit import plot_fit_curves, plot_history

    ds, settings = prepare(args, "fit")
    spec = BaseSpec()
    start = stiffnesses(args.start, spec.parameters, "--start")
    train = split_names(args.train) or None
    if train:
        unknown = [n for n in train if n not in ds.names]
        if unknown:
            raise CLIError(
                f"bipanto fit: --train: unknown experiment(s) {', '.join(unknown)} "
                f"(data set has {', '.join(ds.names)})"
            )
    fixed = split_names(args.fix)
    if args.max_evaluations is not None and args.max_evaluations < 1:
        raise CLIError("bipanto fit: --max-evaluations must be >= 1")
    show = show_progress(args)

    def body() -> int:
        make_out(args.out, "fit")
        try:
            res = fit(
                ds,
                args.method,
                Parameters.for_spec(spec, start, fixed),
                spec=spec,
                settings=settings,
                train=train,
                workers=args.workers,
                dask=args.dask,
                checkpoint=args.out / CHECKPOINT,
                restart=args.restart,
                max_evaluations=args.max_evaluations,
                progress=show,
            )
        except ValueError as err:
            raise CLIError(f"bipanto fit: {err}") from None
        res.save(args.out / "fit.json")
        fmts = (".svg",) if args.svg else ()
        sims = {n: (e.u_mm, e.simulated_N) for n, e in res.per_experiment.items()}
        costs = {n: e.cost for n, e in res.per_experiment.items()}
        test = []
        if res.test:
            test = list(res.test["per_experiment"])
            sims.update({n: (e.u_mm, e.simulated_N) for n, e in res.test["per_experiment"].items()})
            costs.update({n: e.cost for n, e in res.test["per_experiment"].items()})
        measured = {r.name: (r.displacement, r.force) for r in ds}
        pv = ", ".join(f"{k}={v:.4g}" for k, v in res.values.items())
        files = ["fit.json"]
        files += plot_fit_curves(
            measured,
            sims,
            args.out / "fit_curves.png",
            f"{args.method}: {pv}, K={res.cost:.4g}",
            costs,
            test,
            fmts,
        )
        files += plot_history(res.history, args.out / "history.png", f"{args.method}", fmts)
        share(args.out, files)
        print(res.report())
        print(wrote(args.out, files))
        return 0 if res.success else 1

    return guarded("fit", args.out, CHECKPOINT, body)


def run_surface(args: argparse.Namespace) -> int:
    from ..identification.checkpoint import Checkpoint, problem_fingerprint
    from ..identification.evaluator import Evaluator
    from ..identification.executors import make_executor
    from ..identification.sensitivity import loss_surface
    from ..modelspec import BaseSpec
    from ..plotting.fit import plot_loss_surface

    ds, settings = prepare(args, "loss-surface")
    spec = BaseSpec()
    center = stiffnesses(args.params, spec.parameters, "--params")
    missing = [n for n in spec.parameters if n not in center]
    if missing:
        raise CLIError(f"bipanto loss-surface: --params lacks {', '.join(missing)}")
    pair = tuple(split_names(args.pair))
    if len(pair) != 2 or len(set(pair)) != 2 or not set(pair) <= set(spec.parameters):
        raise CLIError(f"bipanto loss-surface: --pair needs two of {', '.join(spec.parameters)}")
    if args.line not in spec.parameters:
        raise CLIError(f"bipanto loss-surface: --line must be one of {', '.join(spec.parameters)}")
    if not 0 < args.span < 1:
        raise CLIError(f"bipanto loss-surface: --span must lie in (0, 1), got {args.span}")
    if args.n < 2:
        raise CLIError(f"bipanto loss-surface: --n must be >= 2, got {args.n}")
    show = show_progress(args)

    def body() -> int:
        make_out(args.out, "loss-surface")
        cp = Checkpoint(
            args.out / SURFACE_CHECKPOINT,
            problem_fingerprint(ds, spec, settings),
            spec.parameters,
            args.restart,
        )
        bar = None
        if show:
            from tqdm.auto import tqdm

            bar = tqdm(total=args.n * args.n + args.n, desc="loss surface", unit="point")
        executor = make_executor(args.workers, args.dask)
        try:
            ev = Evaluator(
                ds,
                spec,
                settings,
                executor,
                cp,
                (lambda e: bar.update(1)) if bar is not None else None,
            )
            surf = loss_surface(
                ev, center, args.span, args.n, pair, args.line, batch=max(2 * args.workers, 4)
            )
        finally:
            executor.close()
            if bar is not None:
                bar.close()
        surf.to_json(args.out / "loss_surface.json")
        surf.to_csv(args.out / "loss_surface.csv")
        files = ["loss_surface.json", "loss_surface.csv"]
        files += plot_loss_surface(
            surf, args.out / "loss_surface.png", (".svg",) if args.svg else ()
        )
        share(args.out, files)
        finite = [
            (k, i, j)
            for i, row in enumerate(surf.cost)
            for j, k in enumerate(row)
            if math.isfinite(k)
        ]
        k, i, j = min(finite) if finite else (math.inf, 0, 0)
        nbad = (
            (args.n * args.n + args.n) - len(finite) - sum(math.isfinite(v) for v in surf.line_cost)
        )
        print(
            f"loss surface over {pair[0]} x {pair[1]} (±{args.span:.0%}, {args.n}x{args.n}) "
            f"around {center}: min K = {k:.5g} at {pair[0]}={surf.x[i]:.4g}, "
            f"{pair[1]}={surf.y[j]:.4g}; {ev.evaluations} evaluations ({ev.replayed} "
            f"replayed){f', {nbad} failed' if nbad else ''}"
        )
        print(wrote(args.out, files))
        return 0

    return guarded("loss-surface", args.out, SURFACE_CHECKPOINT, body)
