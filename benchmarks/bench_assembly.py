"""Assembly benchmark: skfem COOData → CSR versus a refilled sparsity pattern.

Times the global tangent of a bi-pantographic sheet's spring blocks three ways
(median of repeats): skfem ``COOData`` summed and converted with ``tocsr()``,
the full-size :class:`~bipanto.assembly.Pattern` refilled with ``bincount``,
and the :class:`~bipanto.assembly.ReducedPattern` that fills ``J^T K J``
directly. Usage: ``python benchmarks/bench_assembly.py [--cells 100]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _timing import median_time

import bipanto
from bipanto.assembly import Pattern, ReducedPattern, assemble_coo


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cells", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    exp = bipanto.experiments.build("s", "extension", args.cells, args.cells)
    model = bipanto.SpringModel(exp.network, bipanto.PAPER_PARAMS)
    red = exp.reduction()
    rng = np.random.default_rng(0)
    q = exp.network.q0 + 0.05 * rng.standard_normal(exp.network.n_dof)
    vals, _ = model.element_values(q)
    dofs, blocks = [v.dofs for v in vals], [v.tangent for v in vals]
    nb = sum(len(d) for d in dofs)
    t_pat0 = time.perf_counter()
    pat = Pattern(dofs, exp.network.n_dof)
    t_pat0 = time.perf_counter() - t_pat0
    rpat = ReducedPattern(dofs, red.index, red.nz)
    t_coo = median_time(lambda: assemble_coo(dofs, blocks, exp.network.n_dof), args.repeats)[0]
    t_pat = median_time(lambda: pat.fill(blocks), args.repeats)[0]
    t_red = median_time(lambda: rpat.fill(blocks), args.repeats)[0]
    K1, K2 = assemble_coo(dofs, blocks, exp.network.n_dof), pat.fill(blocks)
    err = abs(K1 - K2).max()
    print(f"{args.cells}x{args.cells} cells, {exp.network.n_dof} dofs, {nb} element blocks")
    print(f"skfem COOData -> CSR      {t_coo * 1e3:9.1f} ms")
    print(
        f"Pattern.fill (bincount)   {t_pat * 1e3:9.1f} ms  ({t_coo / t_pat:.1f}x faster; "
        f"pattern built once in {t_pat0 * 1e3:.0f} ms)"
    )
    print(f"ReducedPattern.fill J^TKJ {t_red * 1e3:9.1f} ms")
    print(f"max |COOData - Pattern| = {err:.2e}")


if __name__ == "__main__":
    main()
