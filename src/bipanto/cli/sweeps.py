"""Command-line sweeps: ``bipanto multistart`` and ``bipanto bootstrap``.

Both validate the whole data set and every argument before writing anything,
run their fits serially, on ``--workers`` processes or on Dask (``--dask local|ADDRESS``),
checkpoint every finished fit (and every evaluation of the fits in progress)
in ``--out`` and resume from there when rerun with the same command.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..experiments import PAPER_START
from ..identification.optimize import PAPER_METHODS
from .args import CLIError, integer, listing, split_names, stiffnesses
from .fit import common_args
from .run import guarded, make_out, prepare, share, show_progress, wrote

MULTISTART_CHECKPOINT = "multistart.checkpoint.jsonl"
BOOTSTRAP_CHECKPOINT = "bootstrap.checkpoint.jsonl"
FIT_CHECKPOINT = "fit.checkpoint.jsonl"


def _fit_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--n", type=integer("--n", 1), default=None, help="number of fits")
    p.add_argument("--seed", type=integer("--seed", 0), default=0, help="random seed (default 0)")
    p.add_argument(
        "--method",
        choices=PAPER_METHODS,
        default="least-squares",
        help="optimiser of every fit",
    )
    p.add_argument("--fix", default="", help="parameters held fixed, e.g. k_r2")
    p.add_argument(
        "--max-evaluations",
        type=integer("--max-evaluations", 1),
        default=None,
        help="evaluation budget of each fit",
    )


def register(subparsers) -> dict:
    """Add ``multistart`` and ``bootstrap``; returns ``{name: handler}``."""
    m = subparsers.add_parser("multistart", help="fits from random starts (local minima)")
    common_args(m)
    _fit_options(m)
    m.add_argument(
        "--center",
        default=listing(PAPER_START),
        help="centre of the start box k_e,k_r1,k_r2 (default: paper start)",
    )
    m.add_argument(
        "--box",
        type=float,
        default=4.0,
        help="starts drawn log-uniformly in [centre/box, centre*box] (default 4)",
    )
    m.add_argument("--out", type=Path, default=Path("multistart-out"), help="output directory")
    b = subparsers.add_parser("bootstrap", help="parametric noise bootstrap of a fit")
    common_args(b)
    _fit_options(b)
    b.add_argument(
        "--params",
        default="",
        help="fitted k_e,k_r1,k_r2 to resample (default: fit the data set first)",
    )
    b.add_argument(
        "--start",
        default=listing(PAPER_START),
        help="start of the first fit when --params is not given (default: paper start)",
    )
    b.add_argument(
        "--noise",
        default="estimated",
        help="'estimated' (each record's noise) or a standard deviation in N",
    )
    b.add_argument("--out", type=Path, default=Path("bootstrap-out"), help="output directory")
    return {"multistart": run_multistart, "bootstrap": run_bootstrap}


def _fit_options_of(args, spec, settings):
    from ..identification.sweeps import FitOptions

    return FitOptions(args.method, spec, settings, args.max_evaluations)


def _fixed(args, names: tuple[str, ...], cmd: str) -> list[str]:
    fixed = split_names(args.fix)
    bad = [n for n in fixed if n not in names]
    if bad:
        raise CLIError(
            f"bipanto {cmd}: --fix: unknown parameter(s) {', '.join(bad)} "
            f"(known: {', '.join(names)})"
        )
    return fixed


def _write(args, result, stem: str, plot) -> list[str]:
    result.save(args.out / f"{stem}.json")
    result.to_csv(args.out / f"{stem}.csv")
    files = [f"{stem}.json", f"{stem}.csv"]
    files += plot(result, args.out / f"{stem}.png", (".svg",) if args.svg else ())
    share(args.out, files)
    return files


def run_multistart(args: argparse.Namespace) -> int:
    from ..identification.parameters import Parameters
    from ..identification.sweeps import RunOptions, multistart
    from ..modelspec import BaseSpec
    from ..plotting.sweeps import plot_multistart

    spec = BaseSpec()
    n = args.n or 8
    if not (math.isfinite(args.box) and args.box > 1):
        raise CLIError(f"bipanto multistart: --box must be a finite factor > 1, got {args.box}")
    center = stiffnesses(args.center, spec.parameters, "--center")
    fixed = _fixed(args, spec.parameters, "multistart")
    ds, settings = prepare(args, "multistart")
    show = show_progress(args)

    def body() -> int:
        make_out(args.out, "multistart")
        try:
            res = multistart(
                ds,
                n,
                args.seed,
                params=Parameters.for_spec(spec, center, fixed),
                box=args.box,
                options=_fit_options_of(args, spec, settings),
                run=RunOptions(
                    args.workers,
                    args.dask,
                    checkpoint=args.out / MULTISTART_CHECKPOINT,
                    restart=args.restart,
                    progress=show,
                ),
            )
        except ValueError as err:
            raise CLIError(f"bipanto multistart: {err}") from None
        files = _write(args, res, "multistart", plot_multistart)
        print(res.report())
        print(wrote(args.out, files))
        return 0 if any(f is not None and f.success for f in res.fits) else 1

    return guarded("multistart", args.out, MULTISTART_CHECKPOINT, body)


def _noise(text: str) -> str | float:
    if text == "estimated":
        return text
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v >= 0):
        raise CLIError(
            f"bipanto bootstrap: --noise must be 'estimated' or a standard deviation "
            f">= 0 in N, got {text!r}"
        )
    return v


def run_bootstrap(args: argparse.Namespace) -> int:
    from ..identification.executors import make_executor
    from ..identification.optimize import fit
    from ..identification.parameters import Parameters
    from ..identification.sweeps import RunOptions, bootstrap
    from ..modelspec import BaseSpec
    from ..plotting.sweeps import plot_bootstrap

    spec = BaseSpec()
    n = args.n or 20
    noise = _noise(args.noise)
    params = stiffnesses(args.params, spec.parameters, "--params") if args.params else None
    if params is not None and len(params) != len(spec.parameters):
        missing = [p for p in spec.parameters if p not in params]
        raise CLIError(f"bipanto bootstrap: --params lacks {', '.join(missing)}")
    start = stiffnesses(args.start, spec.parameters, "--start")
    fixed = _fixed(args, spec.parameters, "bootstrap")
    if args.shape_weight:
        raise CLIError(
            "bipanto bootstrap: the bootstrap resamples force records only; "
            "--shape-weight must be 0"
        )
    ds, settings = prepare(args, "bootstrap")
    show = show_progress(args)

    def body() -> int:
        make_out(args.out, "bootstrap")
        centre = None if params is None else Parameters.for_spec(spec, params, fixed)
        ex = make_executor(args.workers, args.dask)  # one pool or cluster for both stages
        try:
            if centre is None:
                first = fit(
                    ds,
                    args.method,
                    Parameters.for_spec(spec, start, fixed),
                    spec=spec,
                    settings=settings,
                    executor=ex,
                    checkpoint=args.out / FIT_CHECKPOINT,
                    restart=args.restart,
                    max_evaluations=args.max_evaluations,
                    progress=show,
                )
                first.save(args.out / "fit.json")
                share(args.out, ["fit.json"])
                print(first.report())
                centre = first.params
            res = bootstrap(
                ds,
                centre,
                n,
                args.seed,
                noise=noise,
                options=_fit_options_of(args, spec, settings),
                run=RunOptions(
                    executor=ex,
                    checkpoint=args.out / BOOTSTRAP_CHECKPOINT,
                    restart=args.restart,
                    progress=show,
                ),
            )
        except ValueError as err:
            raise CLIError(f"bipanto bootstrap: {err}") from None
        finally:
            ex.close()
        files = _write(args, res, "bootstrap", plot_bootstrap)
        print(res.report())
        print(wrote(args.out, files))
        return 0 if not any(res.errors) and len(res.used) >= 2 else 1

    return guarded("bootstrap", args.out, BOOTSTRAP_CHECKPOINT, body)
