"""
Loading–unloading cycles: from the hysteresis loops to the plastic fit
======================================================================

A test that unloads tells what a monotone test cannot: whether the sheet comes
back. We walk one cyclic record — ``data/cyclic-plastic-pins``, synthetic (its
generator, ``scripts/make_cyclic.py``, uses a smooth Bouc–Wen hysteresis, not
the law fitted here) — from its branches and loops to a fit of elastoplastic
pins (yield moment ``M_y``, kinematic hardening ``H_p``) through the
identification engine, and close the energy balance of the fitted model.

Units: mm, N, N·mm = mJ; ``k_e`` in N/mm, ``k_r1``, ``k_r2``, ``H_p`` in N·mm/rad.
"""

# %%
# Settings
# --------
# The tests (``BIPANTO_TUTORIAL_FAST=1``) use A1 alone on a coarser path.
from pathlib import Path

import matplotlib.pyplot as plt
from _settings import FAST, OUT, show

import bipanto
from bipanto.cyclic import simulate_cycles
from bipanto.diagnosis.cyclic import signatures
from bipanto.experiments.cycles import cycle_noise
from bipanto.experiments.recordings import load_dataset
from bipanto.identification import fit
from bipanto.identification.cost import CycleSettings
from bipanto.identification.optimize import LMOptions
from bipanto.physics.plasticity import PlasticitySpec

NAMES = ["A1"] if FAST else ["A1", "A2"]
N_POINTS = 35 if FAST else 50

# %%
# Branches and turning points
# ---------------------------
# ``force.csv`` has a ``time_s`` column, so the displacement may go down and up
# again. The record is split into branches at reversals beyond the noise.
DATA = Path(bipanto.__file__).resolve().parents[2] / "data" / "cyclic-plastic-pins"
ds = load_dataset(DATA).subset(NAMES)
for r in ds:
    br = r.branches
    peaks = r.displacement[br.turning_points[::2]]
    print(f"{r.name}: {r.displacement.size} samples, {len(br)} branches, peaks {peaks.round(1)}")

# %%
# What the loops say
# ------------------
# Per cycle: the displacement left at zero force, the loop area ``∫F du`` and
# the unloading slope over the loading slope at the peak. An elastic sheet
# returns to zero along its loading curve (0 mm, 0 mJ, ratio 1).
for r in ds:
    for s in signatures(r.displacement, r.force, r.branches):
        print(
            f"{r.name} peak {s.peak_mm:5.1f} mm: residual {s.residual_mm:5.2f} mm, "
            f"loop {s.loop_mJ:6.1f} mJ, unloading/loading slope {s.slope_ratio:.2f}"
        )

# %%
# Fit elastoplastic pins
# ----------------------
# The one identification engine with the dense χ² along branches: every sample
# against the model on its own branch, whitened by the record's noise σ; the
# model follows the record's history and its path sensitivities (exact, the
# plastic strains' derivatives carried along the path) feed Levenberg–Marquardt.
sigma = {r.name: cycle_noise(r) for r in ds}
spec = PlasticitySpec("pin")
start = {**bipanto.PAPER_PARAMS, "M_y": 1.5, "H_p": 5.0}
res = fit(
    ds,
    "levenberg-marquardt",
    start,
    spec=spec,
    settings=CycleSettings(sigma, N_POINTS),
    lm=LMOptions(max_iterations=10),
)
fitted = res.values
print(res.report())

# %%
# Measured and fitted loops
# -------------------------
fig, axes = plt.subplots(1, len(NAMES), figsize=(4.5 * len(NAMES), 3.4), squeeze=False)
for ax, r in zip(axes[0], ds):
    e = res.per_experiment[r.name]
    ax.plot(r.displacement, r.force, ".", ms=1.5, color="0.4", label="record")
    ax.plot(e.u_mm, e.simulated_N, "-", lw=1, color="tab:blue", label="elastoplastic pins")
    ax.set(title=r.name, xlabel="displacement (mm)", ylabel="force (N)")
    ax.legend()
fig.tight_layout()
fig.savefig(OUT / "loops.png", dpi=120)
show(OUT / "loops.png")

# %%
# Energy per cycle of the fitted model
# ------------------------------------
# The laboratory protocol with the fitted parameters: load to each level,
# unload until the force crosses zero. The work of the machine over a cycle is
# what the pins dissipated plus the change of stored energy (hardening and
# residual stresses remain at zero force).
cyc = simulate_cycles("A1", fitted, [10, 20, 30, 40, 50], plastic=("pin",))
stored0 = 0.0
for c in cyc.cycles:
    print(
        f"peak {c.peak_mm:4.0f} mm: work {c.work_mJ:7.2f} mJ = dissipated {c.dissipated_mJ:7.2f}"
        f" + Δstored {c.stored_mJ - stored0:6.2f} mJ; residual {c.residual_mm:5.2f} mm"
    )
    stored0 = c.stored_mJ
