"""``bipanto diagnose DATASET --out DIR``.

Validates the data set, runs :func:`~bipanto.diagnosis.pipeline.diagnose` with
one progress line per stage on stderr, writes ``diagnosis.json``, ``report.md``
and figures into ``--out`` and prints the report. Exit 0 when the diagnosis
ran (also when the baseline already fits to noise, which it says), 2 for user
errors.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .args import CLIError, dataset_args, number, split_names


def register(subparsers) -> dict:
    """Add ``diagnose``; returns ``{"diagnose": handler}``."""
    p = subparsers.add_parser(
        "diagnose",
        help="find what the baseline model misses in a data set",
        description="Fit the baseline, locate the mismatch, screen and refit candidate "
        "physics, accept only improvements beyond noise.",
    )
    dataset_args(p, "Dask scheduler address (tcp://host:port)")
    p.add_argument(
        "--out",
        type=Path,
        default=Path("diagnosis-out"),
        help="output directory (default diagnosis-out)",
    )
    p.add_argument(
        "--candidates",
        default=None,
        help="comma-separated candidate physics (default all that apply: "
        f"{', '.join(known_candidates())})",
    )
    p.add_argument(
        "--method",
        choices=("least-squares", "nelder-mead"),
        default="least-squares",
        help="optimiser of the baseline fit (default least-squares; candidate "
        "refits use Levenberg–Marquardt on the dense records)",
    )
    p.add_argument(
        "--alpha",
        type=number("--alpha", 0.0, 1.0, open_high=True),
        default=0.01,
        help="family-wise significance level (default 0.01, Bonferroni)",
    )
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument(
        "--no-defects",
        action="store_true",
        help="skip the search for print defects located to the cell (local_defect)",
    )
    p.add_argument("--no-freeform", action="store_true", help="skip the free-form spring laws")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    return {"diagnose": run}


def known_candidates() -> tuple[str, ...]:
    """Candidate names of monotone (then cyclic) diagnoses."""
    from ..diagnosis.cyclic import CYCLIC_CANDIDATES
    from ..diagnosis.models import CANDIDATE_NAMES

    return (*CANDIDATE_NAMES, *CYCLIC_CANDIDATES)


def run(args: argparse.Namespace) -> int:
    """Handler of ``bipanto diagnose``."""
    from ..diagnosis.pipeline import DiagnosisError, DiagnosisOptions, diagnose
    from ..diagnosis.result import NO_PHYSICS_NEEDED
    from ..experiments.recordings import RecordingError, load_dataset

    names = None if args.candidates is None else split_names(args.candidates)
    known = known_candidates()
    unknown = [n for n in names or () if n not in known]
    if unknown or names == []:
        raise CLIError(
            f"bipanto diagnose: unknown candidate(s) {', '.join(unknown) or '(none)'};"
            f" choose from {', '.join(known)}"
        )
    if args.out.exists() and not args.out.is_dir():
        raise CLIError(f"bipanto diagnose: --out {args.out} exists and is not a directory")
    try:
        ds = load_dataset(args.dataset)
    except RecordingError as err:
        raise CLIError(f"bipanto diagnose: {err.one_line()}") from None

    def say(line: str) -> None:
        if not args.quiet:
            print(f"[diagnose] {line}", file=sys.stderr, flush=True)

    try:
        opts = DiagnosisOptions(
            args.method, alpha=args.alpha, figures=not args.no_figures,
            defects=not args.no_defects, freeform=not args.no_freeform,
        )  # fmt: skip
        d = diagnose(
            ds, opts, candidates=names, workers=args.workers, dask=args.dask, out=args.out,
            progress=say,
        )  # fmt: skip
    except DiagnosisError as err:
        raise CLIError(f"bipanto diagnose: {err}") from None
    print(d.report())
    if d.fits_to_noise:
        print(NO_PHYSICS_NEEDED)
    elif d.verdict:
        print(f"missing physics: {', '.join(d.verdict)}")
    print(f"wrote {args.out / 'diagnosis.json'} and {args.out / 'report.md'}")
    return 0
