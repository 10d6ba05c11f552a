"""Command-line plugin: ``bipanto fit``, ``bipanto loss-surface`` (and the sweeps of
:mod:`.cli_sweeps`: ``bipanto multistart``, ``bipanto bootstrap``).

Registered by :mod:`bipanto.cli` (``PLUGINS``). Both commands validate the whole
data set first, checkpoint every evaluation in the output directory and resume
from it when rerun with the same arguments (Ctrl-C or ``kill`` loses no
finished evaluation).
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
from pathlib import Path

from ..cli import CLIError

CHECKPOINT = "checkpoint.jsonl"
SURFACE_CHECKPOINT = "loss_surface.checkpoint.jsonl"


def _names(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def _numbers(text: str, names: tuple[str, ...], flag: str) -> dict[str, float]:
    """``"20,10,50"`` (in ``names`` order) or ``"k_e=20,k_r2=50"``."""
    out: dict[str, float] = {}
    parts = _names(text)
    for k, part in enumerate(parts):
        name, _, val = part.rpartition("=")
        if not name:
            if k >= len(names):
                raise CLIError(f"bipanto: {flag}: more values than parameters ({', '.join(names)})")
            name = names[k]
        if name not in names:
            raise CLIError(
                f"bipanto: {flag}: unknown parameter {name!r} (known: {', '.join(names)})"
            )
        try:
            v = float(val)
        except ValueError:
            raise CLIError(f"bipanto: {flag}: {val!r} is not a number") from None
        if not (math.isfinite(v) and v > 0):
            raise CLIError(f"bipanto: {flag}: {name} must be a positive finite number, got {val}")
        out[name] = v
    return out


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("dataset", type=Path, help="data set directory (one subdirectory per test)")
    p.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    p.add_argument(
        "--dask",
        metavar="local|ADDRESS",
        help="run on Dask: 'local' starts a LocalCluster of --workers processes "
        "(closed after), anything else is a scheduler address (tcp://host:port)",
    )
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
    _common(f)
    f.add_argument(
        "--method",
        choices=("nelder-mead", "least-squares"),
        default="least-squares",
        help="optimiser (paper: nelder-mead)",
    )
    f.add_argument(
        "--start",
        default="20,10,50",
        help="start values k_e,k_r1,k_r2 or name=value,... (default: paper 20,10,50)",
    )
    f.add_argument("--fix", default="", help="parameters held at the start, e.g. k_r2")
    f.add_argument(
        "--train", default="", help="fit these experiments only (e.g. A1,B1); predict the others"
    )
    f.add_argument(
        "--max-evaluations",
        type=int,
        default=None,
        help="evaluation budget (exit code 1 when reached before convergence)",
    )
    f.add_argument("--out", type=Path, default=Path("fit-out"), help="output directory")
    s = subparsers.add_parser("loss-surface", help="cost on a ±span grid (paper Fig. 9)")
    _common(s)
    s.add_argument(
        "--params",
        default="15.03,14.53,22.10",
        help="grid centre k_e,k_r1,k_r2 (default: the paper's optimum)",
    )
    s.add_argument("--span", type=float, default=0.3, help="relative half width (default 0.3)")
    s.add_argument("--n", type=int, default=9, help="points per axis (default 9)")
    s.add_argument("--pair", default="k_r1,k_r2", help="surface parameters (default k_r1,k_r2)")
    s.add_argument("--line", default="k_e", help="parameter of the 1-D curve (default k_e)")
    s.add_argument("--out", type=Path, default=Path("loss-surface-out"), help="output directory")
    from . import cli_sweeps

    return {"fit": _run_fit, "loss-surface": _run_surface, **cli_sweeps.register(subparsers)}


def _prepare(args: argparse.Namespace, cmd: str):
    from ..experiments.recordings import RecordingError, load_dataset
    from .cost import CostSettings

    if args.workers < 1:
        raise CLIError(f"bipanto {cmd}: --workers must be >= 1, got {args.workers}")
    if args.out.exists() and not args.out.is_dir():
        raise CLIError(f"bipanto {cmd}: --out {args.out} exists and is not a directory")
    try:
        settings = CostSettings(shape_weight=args.shape_weight)
    except ValueError as err:
        raise CLIError(f"bipanto {cmd}: {err}") from None
    try:
        ds = load_dataset(args.dataset)
    except RecordingError as err:
        msg = err.one_line().replace("\n", " ")
        raise CLIError(f"bipanto {cmd}: invalid data set: {msg}") from None
    return ds, settings


def make_out(out: Path, cmd: str) -> None:
    """Create the output directory (after every argument and the data set were validated)."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise CLIError(f"bipanto {cmd}: cannot create --out {out}: {err}") from None


def _share(out: Path, files: list[str]) -> None:
    from ..experiments.recordings import share

    for f in files:
        share(out / Path(f).name)


def _terminate_as_interrupt(signum, frame):  # pragma: no cover - signal path
    raise KeyboardInterrupt


def _caused_by_interrupt(err: BaseException | None) -> bool:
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


def _guarded(cmd: str, out: Path, checkpoint: str, body) -> int:
    from .checkpoint import CheckpointMismatch
    from .executors import WorkerError
    from .optimize import FitError

    old = signal.signal(signal.SIGTERM, _terminate_as_interrupt)
    try:
        return body()
    except BaseException as err:
        if isinstance(err, WorkerError):  # not a user error: exit 1, a rerun resumes
            print(f"bipanto {cmd}: {err}".replace("\n", " "), file=sys.stderr)
            return 1
        if _caused_by_interrupt(err):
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


def _run_fit(args: argparse.Namespace) -> int:
    from ..modelspec import BaseSpec
    from ..plotting.fit import plot_fit_curves, plot_history
    from .optimize import fit

    ds, settings = _prepare(args, "fit")
    spec = BaseSpec()
    start = _numbers(args.start, spec.parameters, "--start")
    train = _names(args.train) or None
    if train:
        unknown = [n for n in train if n not in ds.names]
        if unknown:
            raise CLIError(
                f"bipanto fit: --train: unknown experiment(s) {', '.join(unknown)} "
                f"(data set has {', '.join(ds.names)})"
            )
    fixed = _names(args.fix)
    if args.max_evaluations is not None and args.max_evaluations < 1:
        raise CLIError("bipanto fit: --max-evaluations must be >= 1")
    show = not args.quiet and sys.stderr.isatty()

    def body() -> int:
        make_out(args.out, "fit")
        try:
            res = fit(
                ds,
                args.method,
                start,
                spec=spec,
                settings=settings,
                train=train,
                fixed=fixed,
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
        pv = ", ".join(f"{k}={v:.4g}" for k, v in res.params.items())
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
        _share(args.out, files)
        print(res.report())
        print(f"wrote {', '.join(str(args.out / Path(f).name) for f in files)}")
        return 0 if res.success else 1

    return _guarded("fit", args.out, CHECKPOINT, body)


def _run_surface(args: argparse.Namespace) -> int:
    from ..modelspec import BaseSpec
    from ..plotting.fit import plot_loss_surface
    from .checkpoint import Checkpoint
    from .evaluator import Evaluator
    from .executors import make_executor
    from .fingerprint import problem_fingerprint
    from .sensitivity import loss_surface

    ds, settings = _prepare(args, "loss-surface")
    spec = BaseSpec()
    center = _numbers(args.params, spec.parameters, "--params")
    missing = [n for n in spec.parameters if n not in center]
    if missing:
        raise CLIError(f"bipanto loss-surface: --params lacks {', '.join(missing)}")
    pair = tuple(_names(args.pair))
    if len(pair) != 2 or len(set(pair)) != 2 or not set(pair) <= set(spec.parameters):
        raise CLIError(f"bipanto loss-surface: --pair needs two of {', '.join(spec.parameters)}")
    if args.line not in spec.parameters:
        raise CLIError(f"bipanto loss-surface: --line must be one of {', '.join(spec.parameters)}")
    if not 0 < args.span < 1:
        raise CLIError(f"bipanto loss-surface: --span must lie in (0, 1), got {args.span}")
    if args.n < 2:
        raise CLIError(f"bipanto loss-surface: --n must be >= 2, got {args.n}")
    show = not args.quiet and sys.stderr.isatty()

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
        _share(args.out, files)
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
        print(f"wrote {', '.join(str(args.out / Path(f).name) for f in files)}")
        return 0

    return _guarded("loss-surface", args.out, SURFACE_CHECKPOINT, body)
