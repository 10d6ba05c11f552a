"""Wall and CPU time of the presets and of one cost evaluation, for comparing installs.

On a shared machine the wall time of a single-threaded process mostly measures waiting
for a core; its CPU time (``time.process_time``) is what the work costs. Run the same
script with two environments (e.g. a fresh ``pip install bipanto`` and one with CHOLMOD)
in the same minutes and compare. Usage::

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_plain.py [--solver auto] [--json f.json]

``--calibrate N`` also times N rounds of the plain numpy/SuperLU reference of
``bench_reference.py`` (A1, 20 steps) interleaved with one call of each row, and states
each row as a fraction of the reference measured in the same round: a machine's speed
(which on a shared VM changed 1.7x within minutes) cancels, and the issue's targets,
set where the reference took 0.91 s, become fractions of it (``TARGETS``).

``--phases N`` also splits N cost evaluations into PARDISO factorisations and solves, the
compiled element and refill kernels and the rest (Python, numpy, scipy), by timing those
calls (they get a few µs of timer overhead each).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

import bipanto
from bipanto.io.atomic import write_text
from bipanto.solver import NewtonOptions
from bipanto.solver.linear import Factorizer

try:
    from bipanto.solver.linear import METHODS
except ImportError:  # an older bipanto (for the comparison this script is for)
    METHODS = ("auto", "splu", "cholmod")

PRESETS = ("A1", "B1", "A2", "B2", "A3")

#: issue 16's targets, s, and the reference's time on the machine they were set on (the
#: issue: "0.91 s for a plain numpy/SuperLU reference implementation in the same process")
TARGETS = {"A1": 0.06, "five": 0.3, "cost": 0.2, "cost_jacobian": 0.3}
REFERENCE_THERE_S = 0.91


def median_wall_cpu(f, repeats: int) -> tuple[float, float]:
    """Median wall and CPU time of ``f()``, s."""
    w, c = [], []
    for _ in range(repeats):
        t0, p0 = time.perf_counter(), time.process_time()
        f()
        c.append(time.process_time() - p0)
        w.append(time.perf_counter() - t0)
    return float(np.median(w)), float(np.median(c))


def calibrated(calls: dict, rounds: int) -> dict[str, dict[str, float]]:
    """Each call's median time as a fraction of the plain reference timed beside it.

    Every round times the reference's A1 curve, then each call once; the fraction is the
    median over the rounds of call / reference of the same round.
    """
    from bench_reference import reference_curve

    exp = bipanto.preset("A1")
    P = bipanto.PAPER_PARAMS
    u = np.linspace(2.5, 50.0, 20)
    reference_curve(exp, P, u)  # warm-up
    ref, frac = [], {k: [] for k in calls}
    for _ in range(rounds):
        t0 = time.perf_counter()
        reference_curve(exp, P, u)
        ref.append(time.perf_counter() - t0)
        for k, f in calls.items():
            t0 = time.perf_counter()
            f()
            frac[k].append((time.perf_counter() - t0) / ref[-1])
    r = float(np.median(ref))
    return {
        k: {
            "fraction": float(np.median(v)),
            "reference_s": r,
            "target_fraction": TARGETS[k] / REFERENCE_THERE_S,
            "target_here_s": TARGETS[k] / REFERENCE_THERE_S * r,
        }
        for k, v in frac.items()
    }


def phases(ev, params, n: int) -> dict[str, tuple[float, int]]:
    """Wall time (s) and calls per cost evaluation of PARDISO, the kernels and the rest."""
    from bipanto.elements import compiled
    from bipanto.solver import pardiso

    acc: dict[str, list] = {}

    def timed(f, key):
        def g(*a, **k):
            t0 = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                d = acc.setdefault(key, [0.0, 0])
                d[0] += time.perf_counter() - t0
                d[1] += 1

        return g

    call = pardiso.PardisoLDL._call

    def pardiso_call(self, phase, data, b=None):
        key = {22: "PARDISO factorisation", 33: "PARDISO solve"}.get(phase, "PARDISO other")
        return timed(call, key)(self, phase, data, b)

    import bipanto.model as model

    saved = []

    def patch(obj, name, key):
        if hasattr(obj, name):
            saved.append((obj, name, getattr(obj, name)))
            setattr(obj, name, timed(getattr(obj, name), key))

    saved.append((pardiso.PardisoLDL, "_call", call))
    pardiso.PardisoLDL._call = pardiso_call
    if hasattr(model, "_hookean_term"):  # one call per term evaluates and assembles
        patch(model, "_hookean_term", "element kernels (+ force assembly)")
    else:
        kernels = "element kernels"
        import bipanto.solver.state as state

        for name in ("truss_strain", "truss_force_tangent", "rotation_strain"):
            patch(compiled, name, kernels)
        patch(compiled, "rotation_force_tangent", kernels)
        patch(state, "assemble_vector", "force assembly (bincount)")
    patch(compiled, "scatter_block", "refill kernel")
    try:
        t0 = time.perf_counter()
        for _ in range(n):
            ev.evaluate(params)
        total = (time.perf_counter() - t0) / n
    finally:
        for obj, name, f in reversed(saved):
            setattr(obj, name, f)
    out = {k: (v[0] / n, v[1] // n) for k, v in sorted(acc.items(), key=lambda x: -x[1][0])}
    out["rest (Python, numpy, scipy)"] = (total - sum(v[0] for v in out.values()), 0)
    out["total"] = (total, 0)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--solver", default="auto", choices=list(METHODS))
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--no-cost", action="store_true", help="skip the cost evaluation")
    ap.add_argument("--json", help="write the rows to this file")
    ap.add_argument("--phases", type=int, default=0, help="split this many cost evaluations")
    ap.add_argument(
        "--calibrate", type=int, default=0, help="rounds of rows against the plain reference"
    )
    ap.add_argument("--predictor", help="NewtonOptions.predictor (default: the options' own)")
    args = ap.parse_args()
    kw = {"predictor": args.predictor} if args.predictor else {}
    o = NewtonOptions(linear_solver=args.solver, **kw)
    u = np.linspace(2.5, 50.0, 20)
    P = bipanto.PAPER_PARAMS

    def five():
        for e in PRESETS:
            bipanto.simulate(e, P, u, o)

    five()  # warm-up: compilation, caches
    calls = {"A1": lambda: bipanto.simulate("A1", P, u, o), "five": five}
    rows = {
        "python": sys.executable,
        "linear_solver": Factorizer(args.solver).method,
        "A1": median_wall_cpu(calls["A1"], args.repeats),
        "five": median_wall_cpu(five, max(3, args.repeats // 2)),
    }
    if args.no_cost and args.calibrate:
        rows["calibrated"] = calibrated(calls, args.calibrate)
    if not args.no_cost:
        from pathlib import Path

        from bipanto import PAPER_START
        from bipanto.experiments.recordings import load_dataset
        from bipanto.identification import Evaluator
        from bipanto.identification.executors import make_executor

        ds = load_dataset(Path(__file__).resolve().parents[1] / "data" / "paper-synthetic")
        ex = make_executor(1)
        try:
            settings = None
            if args.predictor:  # the cost's simulations with the same options
                from bipanto.identification.cost import CostSettings

                settings = CostSettings(options=o)
            ev = Evaluator(ds, settings=settings, executor=ex)
            ev.evaluate(PAPER_START)
            reps = max(3, args.repeats // 2)
            rows["cost"] = median_wall_cpu(lambda: ev.evaluate(P), reps)
            names = ("k_e", "k_r1", "k_r2")
            rows["cost_jacobian"] = median_wall_cpu(lambda: ev.evaluate(P, names), reps)
            if args.phases:
                rows["phases"] = phases(ev, P, args.phases)
            if args.calibrate:
                calls["cost"] = lambda: ev.evaluate(P)
                calls["cost_jacobian"] = lambda: ev.evaluate(P, names)
                rows["calibrated"] = calibrated(calls, args.calibrate)
        finally:
            ex.close()
    for k, v in rows.items():
        if isinstance(v, tuple):
            print(f"{k:14s} wall {v[0]:8.4f} s   CPU {v[1]:8.4f} s")
    print(f"linear solver: {rows['linear_solver']}")
    for k, c in rows.get("calibrated", {}).items():
        verdict = "met" if c["fraction"] <= c["target_fraction"] else "not met"
        print(
            f"{k:14s} {c['fraction']:.4f} of the reference ({c['reference_s']:.3f} s in its "
            f"rounds), target {c['target_fraction']:.4f} ({TARGETS[k]} s / "
            f"{REFERENCE_THERE_S} s): {verdict}; here that target is {c['target_here_s']:.3f} s"
        )
    for k, (t, calls) in rows.get("phases", {}).items():
        per = f"{calls:6d} calls  {t / calls * 1e6:7.1f} µs each" if calls else ""
        print(f"  {k:36s} {t * 1e3:7.1f} ms  {per}")
    if args.json:
        write_text(args.json, json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
