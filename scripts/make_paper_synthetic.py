#!/usr/bin/env python3
"""Regenerate ``data/paper-synthetic``: the paper's five tests simulated at its optimum.

Model: bipanto's baseline spring model (``BaseSpec``) at the paper's identified
values k_e = 15.03 N/mm, k_r1 = 14.53, k_r2 = 22.10 N·mm/rad (Harsch et al.
2022, section 3.1, read in mm–N units; see docs/model.rst). Each force
record has 240 samples on a jittered grid from 0 to u_max (interior points
moved by up to ±0.4 spacings) with Gaussian load-cell noise σ = 25 mN (the
paper's load-cell precision); shapes.csv holds every cell vertex at
u_max/4, u_max/2, 3u_max/4 and u_max with σ = 0.02 mm DIC noise. The grid is
deliberately not the cost's 20 equilibria, so fits interpolate the record.

Seeded: ``python scripts/make_paper_synthetic.py`` rewrites identical files.
``--check`` also compares the dense record with a 20-step solve (branch check).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from bipanto.experiments import PAPER_PARAMS, PRESETS
from bipanto.experiments.presets import EPS
from bipanto.experiments.recordings import DataSet
from bipanto.synthetic import synthesize

#: largest displacement per test, mm (README.md explains the choice)
U_MAX = {"A1": 50.0, "B1": 50.0, "A2": 50.0, "B2": 50.0, "A3": 50.0}
SEED = 20221107
SAMPLES = 240
NOISE_N = 0.025
SHAPE_NOISE_MM = 0.02


def make(
    params: dict[str, float],
    noise: float,
    shape_noise: float,
    seed: int,
    samples: int,
    names: list[str],
) -> DataSet:
    """The data set (recordings in preset order)."""
    recs = []
    for k, name in enumerate(names):
        kind, rows, cols, reinforced = PRESETS[name]
        u_max = U_MAX[name]
        src = (
            f"synthetic, not measured: bipanto baseline model (BaseSpec) of test {name} at the "
            f"paper's optimum k_e={params['k_e']:g} N/mm, k_r1={params['k_r1']:g}, "
            f"k_r2={params['k_r2']:g} N*mm/rad; {samples} samples on a jittered grid "
            f"(±0.4 spacing) from 0 to {u_max:g} mm; Gaussian force noise sigma={noise:g} N; "
            f"all vertices at u_max/4..u_max with sigma={shape_noise:g} mm; seed {seed + k}; "
            "scripts/make_paper_synthetic.py"
        )
        recs.append(
            synthesize(
                name,
                kind,
                rows,
                cols,
                params,
                u_max,
                eps_mm=EPS,
                reinforced=reinforced,
                n_samples=samples,
                noise_N=noise,
                shape_displacements=[u_max * f for f in (0.25, 0.5, 0.75, 1.0)],
                shape_noise_mm=shape_noise,
                seed=seed + k,
                source=src,
            )
        )
    return DataSet(tuple(recs))


def check(ds: DataSet, params: dict[str, float]) -> list[str]:
    """Dense record vs a 20-step solve at the generating parameters (noise-free part)."""
    from bipanto.simulate import simulate

    lines = []
    for r in ds:
        u = r.u_max * np.arange(1, 21) / 20
        f20 = simulate(r.experiment(), params, u).force
        rel = np.abs(np.interp(u, r.displacement, r.force) - f20).max() / r.f_max
        lines.append(f"{r.name}: max |record(u_j) - F_20step(u_j)| / f_max = {rel:.3g}")
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--out", type=Path, default=Path(__file__).resolve().parents[1] / "data" / "paper-synthetic"
    )
    p.add_argument("--seed", type=int, default=SEED)
    p.add_argument("--samples", type=int, default=SAMPLES)
    p.add_argument("--noise", type=float, default=NOISE_N, help="force noise sigma, N")
    p.add_argument("--shape-noise", type=float, default=SHAPE_NOISE_MM, help="mm")
    p.add_argument("--experiments", default=",".join(PRESETS))
    p.add_argument("--check", action="store_true", help="branch check against a 20-step solve")
    a = p.parse_args(argv)
    names = [n.strip() for n in a.experiments.split(",") if n.strip()]
    ds = make(dict(PAPER_PARAMS), a.noise, a.shape_noise, a.seed, a.samples, names)
    ds.save(a.out)
    for r in ds:
        print(
            f"{r.name}: {r.displacement.size} samples to {r.u_max:g} mm, "
            f"F_max = {r.f_max:.4g} N, {r.shapes.displacement.size} shape rows"
        )
    if a.check:
        clean = make(dict(PAPER_PARAMS), 0.0, 0.0, a.seed, a.samples, names)
        print("\n".join(check(clean, dict(PAPER_PARAMS))))
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
