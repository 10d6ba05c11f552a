"""bipanto against a plain numpy/SuperLU implementation of the same model (ratio on A1).

The reference is what one writes without bipanto's solver engineering: numpy
kernels (the element kinematics of :mod:`bipanto.elements.kinematics`, Hookean
springs), a global tangent assembled per iteration with ``scipy.sparse.coo_matrix``
→ CSR, the free block taken by fancy indexing, ``scipy.sparse.linalg.spsolve``
(SuperLU) and full Newton from the last converged state, with bipanto's
convergence test (``‖r‖∞ ≤ 1e-8 · max reaction + 1e-9``). Both curves are
compared (they must agree to 1e-6 relative) before the times are.

Usage: ``python benchmarks/bench_reference.py [--case A1] [--repeats 7]``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from _timing import median_time

import bipanto
from bipanto.constraints import Fixed, Prescribed
from bipanto.elements.kinematics import bar_length_derivatives, turn_angle_derivatives
from bipanto.io.atomic import write_text
from bipanto.model import DEFAULT_FAMILY_PARAMETERS


def reference_curve(exp, params, u_path) -> tuple[np.ndarray, int]:
    """Force curve ``(n,)`` of ``exp`` by plain Newton with SuperLU; and the iterations."""
    net = exp.network
    n = net.n_dof
    fixed, pres, pdir = [], [], []
    for c in exp.conditions:
        ids = net.nodes(c.nodes)
        comps = np.asarray(c.components)
        dofs = (2 * ids[:, None] + comps[None, :]).ravel()
        if isinstance(c, Fixed):
            fixed.append(dofs)
        elif isinstance(c, Prescribed):
            pres.append(dofs)
            pdir.append(np.broadcast_to(np.asarray(c.direction)[comps], (ids.size, comps.size)))
        else:
            raise ValueError(f"reference handles Fixed/Prescribed only, not {type(c).__name__}")
    pres = np.concatenate(pres)
    qu = np.zeros(n)
    qu[pres] = np.concatenate([d.ravel() for d in pdir])
    cons = np.concatenate([*fixed, pres])
    free = np.setdiff1d(np.arange(n), cons)
    kb = np.array([params[DEFAULT_FAMILY_PARAMETERS[f]] for f in net.bar_family])
    kh = np.array([params[DEFAULT_FAMILY_PARAMETERS[f]] for f in net.hinge_family])
    bdofs = (2 * net.bars[:, :, None] + np.arange(2)).reshape(len(net.bars), -1)
    hdofs = (2 * net.hinges[:, :, None] + np.arange(2)).reshape(len(net.hinges), -1)

    def force_tangent(q):
        x = q.reshape(-1, 2)
        l, l_q, l_qq = bar_length_derivatives(x[net.bars])
        sb = kb * (l - net.l0)
        fb = sb[:, None] * l_q
        Kb = kb[:, None, None] * l_q[:, :, None] * l_q[:, None, :] + sb[:, None, None] * l_qq
        p, p_q, p_qq = turn_angle_derivatives(x[net.hinges])
        sh = kh * (p - net.phi0)
        fh = sh[:, None] * p_q
        Kh = kh[:, None, None] * p_q[:, :, None] * p_q[:, None, :] + sh[:, None, None] * p_qq
        f = np.bincount(bdofs.ravel(), fb.ravel(), n) + np.bincount(hdofs.ravel(), fh.ravel(), n)
        rows = np.concatenate([np.repeat(bdofs, 4, axis=1).ravel(), np.repeat(hdofs, 6, 1).ravel()])
        cols = np.concatenate([np.tile(bdofs, 4).ravel(), np.tile(hdofs, 6).ravel()])
        K = sp.coo_matrix((np.concatenate([Kb.ravel(), Kh.ravel()]), (rows, cols)), (n, n))
        return f, K.tocsr()

    q = net.q0.copy()
    out, its = [], 0
    for u in u_path:
        q[pres] = net.q0[pres] + u * qu[pres]
        for _ in range(50):
            f, K = force_tangent(q)
            r = f[free]
            if np.abs(r).max() <= 1e-8 * np.abs(f[cons]).max() + 1e-9:
                break
            q[free] -= spla.spsolve(K[free][:, free].tocsc(), r)
            its += 1
        else:
            raise RuntimeError(f"reference Newton did not converge at u = {u}")
        out.append(float(f @ qu))
    return np.asarray(out), its


def median_cpu_time(f, repeats: int) -> float:
    """Median CPU time of ``f()`` in this process, s (both codes run single-threaded here,
    so on a shared machine it is closer to the idle-machine wall time than wall time is)."""
    ts = []
    for _ in range(repeats):
        t = time.process_time()
        f()
        ts.append(time.process_time() - t)
    return float(np.median(ts))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="A1")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--json", help="write the result to this file")
    args = ap.parse_args()
    exp = bipanto.preset(args.case)
    P = bipanto.PAPER_PARAMS
    u = np.linspace(2.5, 50.0, 20)
    res = bipanto.simulate(exp, P, u)  # warm-up (compilation, analysis caches)
    F_ref, its_ref = reference_curve(exp, P, u)
    err = float(np.abs(res.force - F_ref).max() / np.abs(F_ref).max())
    if err > 1e-6:
        raise SystemExit(f"curves differ by {err:.2e} (relative): not the same model")
    t_b = median_time(lambda: bipanto.simulate(exp, P, u), args.repeats)[0]
    t_r = median_time(lambda: reference_curve(exp, P, u), args.repeats)[0]
    c_b = median_cpu_time(lambda: bipanto.simulate(exp, P, u), args.repeats)
    c_r = median_cpu_time(lambda: reference_curve(exp, P, u), args.repeats)
    from bipanto.solver.linear import Factorizer

    row = {
        "case": args.case,
        "bipanto_s": t_b,
        "reference_s": t_r,
        "ratio": t_r / t_b,
        "bipanto_cpu_s": c_b,
        "reference_cpu_s": c_r,
        "cpu_ratio": c_r / c_b,
        "linear_solver": Factorizer("auto").method,
        "bipanto_newton_iterations": int(res.iterations.sum()),
        "reference_newton_iterations": its_ref,
        "max_relative_force_difference": err,
    }
    print(
        f"{args.case}: bipanto {t_b:.4f} s ({row['linear_solver']}, "
        f"{row['bipanto_newton_iterations']} iterations), plain numpy/SuperLU {t_r:.4f} s "
        f"({its_ref} iterations): {t_r / t_b:.1f}x; CPU time {c_b:.4f} s vs {c_r:.4f} s: "
        f"{c_r / c_b:.1f}x; curves agree to {err:.1e}"
    )
    if args.json:
        write_text(args.json, json.dumps(row, indent=2) + "\n")


if __name__ == "__main__":
    main()
