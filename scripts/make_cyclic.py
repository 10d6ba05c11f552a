#!/usr/bin/env python3
"""Regenerate ``data/cyclic-*``: loading–unloading recordings with and without plasticity.

Three data sets of two tests each (A1 bias extension, A2 shear; cycles to 10, 20,
30, 40, 50 mm, each unloaded until the force crosses zero; crosshead at 1 mm/s):

* ``cyclic-plastic-pins`` — pins yield (smooth hysteresis, below);
* ``cyclic-plastic-bars`` — bars yield;
* ``cyclic-elastic``      — the paper's elastic model (control).

The plastic law is NOT the one a fit uses (:mod:`bipanto.physics.plasticity`,
closed-form return mapping of bilinear kinematic hardening). It is a Bouc–Wen
hysteresis ``σ = α k s + (1 − α) k z``, ``dz/ds = 1 − |z/z_y|^n (β sgn(ds·z) + γ)``
with ``β = γ = 1/2`` and ``n = 6``, integrated explicitly (forward Euler in
sub-steps of at most ``z_y/200``, tangent by forward differentiation of the
sub-steps). With ``α = H/(k + H)`` and ``z_y = σ_y/k`` it tends to linear
kinematic hardening with yield value ``σ_y`` and hardening ``H`` as ``n → ∞``
(yield at ``σ_y``, post-yield slope ``kH/(k + H)``, elastic range ``2σ_y``); at
``n = 6`` the yield is rounded. The truth values written are those ``σ_y``, ``H``.

Records: the equilibrium path at 0.25 mm steps (zero-force points by the solver)
is sampled at irregular times (intervals uniform in [0.1, 0.3] s), displacement
quantised to 0.001 mm, Gaussian force noise σ = 25 mN; values rounded (time 1 ms,
force 0.1 mN) so that solver round-off cannot change a byte. The data directories
say ``synthetic = true``; the truth is in ``tests/diagnosis/truth/cyclic-*.json``.
Seeded and deterministic: rerunning rewrites identical files.

Usage: ``python scripts/make_cyclic.py [--sets plastic-pins,elastic] [--out DIR]``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bipanto.experiments import PRESETS, preset
from bipanto.experiments.presets import EPS
from bipanto.experiments.recordings import Recording
from bipanto.io.atomic import write_text
from bipanto.model import SpringModel
from bipanto.solver import NewtonOptions, PathSolver
from bipanto.solver.history import cycle_history

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENTS = ("A1", "A2")
LEVELS = (10.0, 20.0, 30.0, 40.0, 50.0)
STEP_MM = 0.25
SPEED_MM_S = 1.0
NOISE_N = 0.025
QUANTUM_MM = 0.001
BW_N = 6  # Bouc–Wen sharpness
SUBSTEP = 1 / 200  # Euler sub-step, fraction of z_y


@dataclass(frozen=True)
class Truth:
    """What generates one data set."""

    effect: str  # "plasticity" (pins), "plasticity_bars" or "none"
    base: dict
    plastic: dict  # family -> {"yield": σ_y, "hardening": H} with parameter names
    seed: int


SETS = {
    "plastic-pins": Truth(
        "plasticity",
        {"k_e": 14.6, "k_r1": 15.2, "k_r2": 21.4},
        {"pin": {"M_y": 2.0, "H_p": 3.0}},
        seed=404,
    ),
    "plastic-bars": Truth(
        "plasticity_bars",
        {"k_e": 15.8, "k_r1": 13.9, "k_r2": 23.1},
        {"bar": {"N_y": 2.0, "H_e": 5.0}},
        seed=505,
    ),
    "elastic": Truth("none", {"k_e": 14.9, "k_r1": 14.1, "k_r2": 22.7}, {}, seed=606),
}


class BoucWenLaw:
    """Smooth hysteresis with committed state ``(s, z)`` per spring (see module docstring)."""

    def __init__(self, yield_value: float, hardening: float, k: float, m: int) -> None:
        self.alpha = hardening / (k + hardening)
        self.zy = yield_value / k
        self.s = np.zeros(m)
        self.z = np.zeros(m)

    def _integrate(self, s: np.ndarray):
        ds = s - self.s
        n = max(1, math.ceil(float(np.abs(ds).max()) / (SUBSTEP * self.zy)))
        h = ds / n
        sgn = np.sign(ds)
        z = self.z.copy()
        z_s = np.zeros_like(z)  # dz/ds (forward differentiation through the sub-steps)
        for _ in range(n):  # a loop over sub-steps, vectorised over springs
            a = np.abs(z / self.zy)
            w = 0.5 * sgn * np.sign(z) + 0.5
            g = 1.0 - a**BW_N * w
            g_z = -BW_N * a ** (BW_N - 1) * np.sign(z) / self.zy * w
            z_s = z_s * (1.0 + h * g_z) + g / n
            z = z + h * g
        return z, z_s

    def __call__(self, s: np.ndarray, k: np.ndarray):
        z, z_s = self._integrate(s)
        sig = self.alpha * k * s + (1 - self.alpha) * k * z
        tan = self.alpha * k + (1 - self.alpha) * k * z_s
        # reported energy only (the solver uses force and tangent): the elastic part
        psi = 0.5 * self.alpha * k * s * s + 0.5 * (1 - self.alpha) * k * z * z
        return psi, sig, tan

    def commit(self, s: np.ndarray) -> None:
        self.z, _ = self._integrate(s)
        self.s = s.copy()


class BoucWenModel(SpringModel):
    """Spring model with Bouc–Wen families and the history protocol of the solver."""

    def __init__(self, network, params: dict, plastic: dict) -> None:
        laws = {}
        for fam, pp in plastic.items():
            sy, hh = pp.values()
            k = params["k_r1"] if fam == "pin" else params["k_e"]
            labels = network.hinge_family if fam == "pin" else network.bar_family
            laws[fam] = BoucWenLaw(sy, hh, k, int(np.sum(labels == fam)))
        super().__init__(network, params, laws=laws)

    def _bw(self):
        return [t for t in self.terms if isinstance(t.law, BoucWenLaw)]

    def commit(self, q):
        for t in self._bw():
            t.law.commit(t.strain(q))

    def history(self):
        return [(t.law.s.copy(), t.law.z.copy()) for t in self._bw()]

    def restore(self, state):
        for t, (s, z) in zip(self._bw(), state):
            t.law.s, t.law.z = s.copy(), z.copy()


def record(name: str, truth: Truth, rng: np.random.Generator) -> tuple[Recording, dict]:
    exp = preset(name)
    model = BoucWenModel(exp.network, dict(truth.base), truth.plastic)
    # equilibria and zero-force points far tighter than the rounding of the record, so
    # that solver round-off (another predictor, another linear solver) cannot flip a digit
    opts = NewtonOptions(rtol=1e-12, atol=1e-11)
    sv = PathSolver(model, exp.reduction(), opts)
    res = cycle_history(sv, LEVELS, STEP_MM, name, zero_tol=1e-11)
    t_end = float(res.time[-1]) / SPEED_MM_S
    gaps = rng.uniform(0.1, 0.3, int(t_end / 0.1) + 2)
    t = np.r_[0.0, np.cumsum(gaps)]
    t = t[t <= t_end]
    tt = np.r_[0.0, res.time / SPEED_MM_S]
    u = np.interp(t, tt, np.r_[0.0, res.displacement])
    f = np.interp(t, tt, np.r_[0.0, res.force]) + rng.normal(0.0, NOISE_N, t.size)
    u = np.round(u / QUANTUM_MM) * QUANTUM_MM
    kind, rows, cols, reinforced = PRESETS[name]
    rec = Recording(
        name,
        kind,
        rows,
        cols,
        EPS,
        np.round(u, 3),
        np.round(f, 4),
        reinforced=reinforced,
        provenance={
            "source": (
                f"synthetic, not measured: scripts/make_cyclic.py, seed {truth.seed}; cycles to "
                f"{', '.join(f'{v:g}' for v in LEVELS)} mm unloaded to zero force at "
                f"{SPEED_MM_S:g} mm/s, {t.size} samples at irregular times, displacement "
                f"quantised to {QUANTUM_MM:g} mm, Gaussian force noise sigma={NOISE_N:g} N. "
                "The generating model is concealed (for testing model diagnosis)."
            ),
            "synthetic": True,
        },
        time=np.round(t, 3),
    )
    summary = {
        "residual_mm": [round(c.residual_mm, 4) for c in res.cycles],
        "peak_force_N": [round(c.peak_force_N, 4) for c in res.cycles],
    }
    return rec, summary


def make(set_name: str, out: Path) -> None:
    truth = SETS[set_name]
    rng = np.random.default_rng(truth.seed)
    d = out / "data" / f"cyclic-{set_name}"
    cycles = {}
    for name in EXPERIMENTS:
        rec, cycles[name] = record(name, truth, rng)
        rec.save(d / name)
        print(f"  {d / name}: {rec.displacement.size} samples", file=sys.stderr)
    params = {k: v for pp in truth.plastic.values() for k, v in pp.items()}
    doc = {
        "effect": truth.effect,
        "base": truth.base,
        "params": params,
        "law": (
            f"Bouc-Wen, n = {BW_N}, beta = gamma = 1/2, alpha = H/(k + H), z_y = yield/k; "
            f"explicit Euler sub-steps of z_y/{round(1 / SUBSTEP)}"
        ),
        "experiments": list(EXPERIMENTS),
        "levels_mm": list(LEVELS),
        "step_mm": STEP_MM,
        "seed": truth.seed,
        "noise_N": NOISE_N,
        "quantum_mm": QUANTUM_MM,
        "cycles": cycles,
    }
    (out / "tests" / "diagnosis" / "truth").mkdir(parents=True, exist_ok=True)
    write_text(
        out / "tests" / "diagnosis" / "truth" / f"cyclic-{set_name}.json",
        json.dumps(doc, indent=1) + "\n",
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sets", default=",".join(SETS), help=f"comma list of {', '.join(SETS)}")
    ap.add_argument("--out", type=Path, default=ROOT, help="repository root to write into")
    args = ap.parse_args(argv)
    names = [s for s in args.sets.split(",") if s]
    bad = [s for s in names if s not in SETS]
    if bad:
        ap.error(f"unknown set(s) {bad}; choose from {', '.join(SETS)}")
    for s in names:
        print(f"cyclic-{s}", file=sys.stderr)
        make(s, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
