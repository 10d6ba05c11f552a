"""Core benchmark: wall time (median) and peak memory of the path solver.

Cases (issue 2): one 20-step curve of each preset, the five curves together,
a 30×30- and a 100×100-cell bias extension (10 steps). Each case runs in a
fresh subprocess (so peak RSS is the case's own); timed repeats follow one
warm-up run. Usage::

    python benchmarks/bench_core.py [--repeats 5] [--big] [--json out.json]

Targets on a 2-core machine: A1 ≤ 0.1 s, all five ≤ 0.5 s, 100×100 ≤ 60 s.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import textwrap

from bipanto.io.atomic import write_text
from bipanto.solver.linear import METHODS

CHILD = textwrap.dedent(
    """
    import json, resource, sys, time
    import numpy as np
    import bipanto
    from bipanto.experiments import build
    from bipanto.solver import NewtonOptions, PathSolver
    from bipanto.model import SpringModel

    case, repeats, solver = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    opt = NewtonOptions(linear_solver=solver)
    P = bipanto.PAPER_PARAMS
    u20 = np.linspace(2.5, 50.0, 20)

    def run():
        its = 0
        if case == "five":
            for e in ("A1", "B1", "A2", "B2", "A3"):
                its += int(bipanto.simulate(e, P, u20, opt).iterations.sum())
        elif case.startswith("sheet"):
            n = int(case[5:])
            exp = build("sheet", "extension", n, n)
            # 10 steps to 10 % nominal strain of the sheet width (17 mm cells)
            r = bipanto.simulate(exp, P, np.linspace(0.1, 1.0, 10) * 1.7 * n, opt)
            its = int(r.iterations.sum())
        else:
            its = int(bipanto.simulate(case, P, u20, opt).iterations.sum())
        return its

    times = []
    its = run() if not case.startswith("sheet") else None  # warm-up
    for _ in range(repeats):
        t = time.perf_counter()
        its = run()
        times.append(time.perf_counter() - t)
    n_dof = build("x", "extension", int(case[5:]), int(case[5:])).network.n_dof \
        if case.startswith("sheet") else None
    print(json.dumps({"case": case, "times_s": times, "median_s": float(np.median(times)),
                      "newton_iterations": its, "n_dof": n_dof,
                      "peak_rss_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
    """
)


def run_case(case: str, repeats: int, solver: str) -> dict:
    """Run one case in a subprocess and return its measurements."""
    out = subprocess.run(
        [sys.executable, "-c", CHILD, case, str(repeats), solver],
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--big", action="store_true", help="include the 100×100 sheet")
    ap.add_argument("--solver", default="auto", choices=list(METHODS))
    ap.add_argument("--json", help="write all results to this file")
    args = ap.parse_args()
    cases = ["A1", "B1", "A2", "B2", "A3", "five", "sheet30"] + (["sheet100"] if args.big else [])
    rows = []
    print(f"{'case':10s} {'median s':>10s} {'iters':>6s} {'dof':>8s} {'peak MB':>8s}")
    for c in cases:
        reps = 1 if c == "sheet100" else (3 if c == "sheet30" else args.repeats)
        r = run_case(c, reps, args.solver)
        rows.append(r)
        print(
            f"{c:10s} {r['median_s']:10.3f} {r['newton_iterations']:6d} "
            f"{r['n_dof'] or '':>8} {r['peak_rss_MB']:8.0f}",
            flush=True,
        )
    if args.json:
        write_text(args.json, json.dumps({"solver": args.solver, "results": rows}, indent=2) + "\n")


if __name__ == "__main__":
    main()
