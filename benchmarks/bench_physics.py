"""Physics-extension benchmark: contact evaluation cost, curves with and without contact.

1. Contact term evaluation (energy, force, 6×6 tangents of the active
   point–edge pairs) on a deformed A1/B1 state and on a large sheet, split into
   broad phase (k-d tree) and the rest; optionally the same work with ipctk
   (``pip install ipctk``: collisions build + barrier value, gradient, Hessian).
2. B1 and A1 extension curves (paper parameters) without contact, with contact
   (barrier and penalty, several ``k_c``), with a compliant clamp (eliminated:
   one ``Translating`` amplitude, Cholesky) and with a law on one spring family
   (pins, bending; hardening and softening): wall time, Newton iterations, step
   cuts, forces at a few displacements.
3. The instrument map (grip slack, load-cell offset) of a simulated record with
   its derivatives: time per call on the 20-point cost path.

Usage: ``python benchmarks/bench_physics.py [--repeats 5] [--cells 40]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _timing import median_time

import bipanto
from bipanto.experiments import build
from bipanto.modelspec import BaseSpec
from bipanto.physics import (
    ClampComplianceSpec,
    ContactSettings,
    ContactTerm,
    Instrument,
    NonlinearBendingSpec,
    NonlinearPinsSpec,
    SelfContactSpec,
)
from bipanto.physics.geometry import candidate_pairs


def contact_cost(name: str, exp, x: np.ndarray, repeats: int) -> None:
    """Time one contact evaluation at positions ``x`` (n_nodes, 2)."""
    net = exp.network
    term = ContactTerm.build(net, ContactSettings(thickness=1.0), {"k_c": 10.0})
    q = x.ravel()
    v = term.evaluate(q, 2)
    t_all = median_time(lambda: term.evaluate(q, 2), repeats)[0]
    t_f = median_time(lambda: term.evaluate(q, 1), repeats)[0]
    t_bp = median_time(lambda: candidate_pairs(x, net.bars, 1.0), repeats)[0]
    n_cand = len(candidate_pairs(x, net.bars, 1.0))
    print(
        f"{name:>10}: {len(net.bars):6d} bars, {n_cand:6d} candidate pairs, "
        f"{len(v.energy):5d} active  | evaluate(order 2) {1e3 * t_all:7.2f} ms, "
        f"order 1 {1e3 * t_f:7.2f} ms, broad phase {1e3 * t_bp:6.2f} ms"
    )
    try:
        import ipctk
    except ImportError:
        return
    V = np.asfortranarray(x)
    mesh = ipctk.CollisionMesh(
        V, np.asfortranarray(net.bars.astype(np.int32)), np.zeros((0, 3), np.int32)
    )
    barrier = ipctk.BarrierPotential(1.0, 10.0)

    def ipc():
        col = ipctk.NormalCollisions()
        col.build(mesh, V, 1.0)
        barrier(col, mesh, V)
        barrier.gradient(col, mesh, V)
        barrier.hessian(col, mesh, V)
        return col

    col = ipc()
    t_ipc = median_time(ipc, repeats)[0]
    print(
        f"{'ipctk':>10}: same state, dhat 1 mm: {len(col):5d} collisions | build + value + "
        f"gradient + Hessian {1e3 * t_ipc:7.2f} ms (no same-node/layer filter)"
    )


def curve(label: str, spec, exp, params, u, opts) -> bipanto.PathResult:
    """Solve and print one path."""
    t = time.perf_counter()
    res = spec.simulate(exp, params, u, options=opts)
    dt = time.perf_counter() - t
    pick = [int(np.argmin(abs(res.displacement - v))) for v in (20.0, 30.0, 40.0, 50.0)]
    forces = " ".join(f"{res.force[k]:7.3f}" for k in pick)
    print(
        f"{label:>34}: {dt:6.2f} s, Newton its {int(res.iterations.sum()):4d}, "
        f"cuts {int(res.cuts.sum()):2d}, complete {res.complete!s:5} | F(20,30,40,50) {forces}"
    )
    return res


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--cells", type=int, default=40)
    args = ap.parse_args()
    P = bipanto.PAPER_PARAMS
    u = np.arange(2.5, 50.01, 2.5)
    opts = bipanto.NewtonOptions(on_failure="return")
    print("== contact evaluation (deformed states at 37.5 mm, contact model k_c = 10) ==")
    for name in ("A1", "B1"):
        exp = bipanto.preset(name)
        res = SelfContactSpec().simulate(exp, {**P, "k_c": 10.0}, [37.5])
        contact_cost(name, exp, res.positions[-1], args.repeats)
    big = build("big", "extension", args.cells, args.cells)
    rng = np.random.default_rng(0)
    contact_cost(
        f"{args.cells}x{args.cells}",
        big,
        big.network.X + 0.3 * rng.standard_normal(big.network.X.shape),
        args.repeats,
    )
    print("== extension curves, paper parameters ==")
    for name in ("B1", "A1"):
        exp = bipanto.preset(name)
        curve(f"{name} baseline", BaseSpec(), exp, P, u, opts)
        for pot in ("barrier", "penalty"):
            for kc in (0.1, 10.0, 1000.0):
                curve(
                    f"{name} contact {pot} k_c={kc:g}",
                    SelfContactSpec(potential=pot),
                    exp,
                    {**P, "k_c": kc},
                    u,
                    opts,
                )
        for kcl in (5.0, 50.0):
            curve(
                f"{name} clamp k_clamp={kcl:g}",
                ClampComplianceSpec(),
                exp,
                {**P, "k_clamp": kcl},
                u,
                opts,
            )
        for label, spec, c in (
            ("pins cubic c_r1=2", NonlinearPinsSpec(), 2.0),
            ("pins saturating c_r1=-3", NonlinearPinsSpec(form="saturating"), -3.0),
            ("bending cubic c_r2=2", NonlinearBendingSpec(), 2.0),
            ("bending saturating c_r2=0.1", NonlinearBendingSpec(form="saturating"), 0.1),
        ):
            curve(f"{name} {label}", spec, exp, {**P, spec.parameter: c}, u, opts)
    print("== instrument map on the 20-point cost path (A1, with sensitivities) ==")
    inst = Instrument(u_slack=0.8, f_offset=0.05)
    path = bipanto.simulate(bipanto.preset("A1"), P, inst.simulation_path(u), sensitivities=True)
    t_inst = median_time(lambda: inst.response(u, path), args.repeats)[0]
    print(f"{'Instrument.response':>34}: {1e6 * t_inst:8.1f} µs per call")


if __name__ == "__main__":
    main()
