"""Elimination versus Lagrange multipliers for the clamps (median wall time).

The A1 test's fixed left clamp is posed twice: eliminated (``Fixed``) and as
linear bilateral constraints ``g(q) = q_c - q0_c = 0`` with multipliers
(``Bilateral``), which makes the Newton system an indefinite saddle point that
SuperLU must factorise with pivoting. Both give the same curve; this prints
their times and the largest force difference.
Usage: ``python benchmarks/bench_constraints.py``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from _timing import median_time

import bipanto
from bipanto.constraints import Bilateral, Fixed, Prescribed
from bipanto.experiments import Experiment
from bipanto.solver import NewtonOptions


def multiplier_version(exp: Experiment) -> Experiment:
    """Same test with the Fixed clamp replaced by bilateral constraints."""
    net = exp.network
    conds = []
    for c in exp.conditions:
        if isinstance(c, Fixed):
            dofs = (2 * net.nodes(c.nodes)[:, None] + np.array(c.components)).ravel()
            q0 = net.q0[dofs]
            G = sp.csr_matrix(
                (np.ones(dofs.size), (np.arange(dofs.size), dofs)), shape=(dofs.size, net.n_dof)
            )
            conds.append(
                Bilateral(lambda q, d=dofs, q0=q0: q[d] - q0, lambda q, G=G: G, name="left clamp")
            )
        else:
            assert isinstance(c, Prescribed)
            conds.append(c)
    return Experiment(exp.name + "-multipliers", net, tuple(conds), exp.kind)


def main() -> None:
    u = np.linspace(2.5, 50, 20)
    P = bipanto.PAPER_PARAMS
    for solver in ("splu", "auto"):
        opt = NewtonOptions(linear_solver=solver)
        elim = bipanto.preset("A1")
        mult = multiplier_version(elim)
        r1 = bipanto.simulate(elim, P, u, opt)
        r2 = bipanto.simulate(mult, P, u, opt)
        t1 = median_time(lambda: bipanto.simulate(elim, P, u, opt), 5)[0]
        t2 = median_time(lambda: bipanto.simulate(mult, P, u, opt), 5)[0]
        print(
            f"[{solver}] elimination {t1:.3f} s ({r1.iterations.sum()} its), multipliers "
            f"{t2:.3f} s ({r2.iterations.sum()} its), ratio {t2 / t1:.2f}; "
            f"max |ΔF| = {np.abs(r1.force - r2.force).max():.2e} N"
        )


if __name__ == "__main__":
    main()
