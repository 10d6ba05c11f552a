"""
Simulate a bias-extension test
==============================

The paper's experiment **A1**: a 9 × 9-cell bi-pantographic sheet, left clamp
fixed, right clamp pulled by ``u`` up to 50 mm. We compute the equilibrium
path with the paper's identified stiffnesses, look at the force–displacement
curve, and colour the deformed sheet by the bar stretch ``l / l0``.

Units throughout: mm, N, N·mm; ``k_e`` in N/mm, ``k_r1`` and ``k_r2`` in
N·mm/rad.
"""

# %%
# Settings
# --------
# Run as a script (or in the documentation) the tutorial uses 20 equilibria;
# the tests run it with a shorter path (``BIPANTO_TUTORIAL_FAST=1``). Files go
# to ``OUT``; ``show`` displays a saved figure (both from ``_settings.py``).
from pathlib import Path

import numpy as np
from _settings import FAST, OUT, show

import bipanto
from bipanto.plotting import figures

STEPS = 4 if FAST else 20


# %%
# The experiment and its parameters
# ---------------------------------
# :func:`bipanto.preset` returns the specimen (a
# :class:`~bipanto.lattice.network.SpringNetwork`) with its boundary conditions.
exp = bipanto.preset("A1")
net = exp.network
print(exp.description)
print(
    f"{net.n_nodes} nodes, {len(net.bars)} bars, {len(net.hinges)} hinges, "
    f"{net.n_dof} generalised coordinates"
)
params = bipanto.PAPER_PARAMS  # k_e = 15.03 N/mm, k_r1 = 14.53, k_r2 = 22.10 N·mm/rad

# %%
# The equilibrium path
# --------------------
# Equilibria at ``u = 50/STEPS, …, 50`` mm; Newton–Raphson from an extrapolated
# guess, step cutting when needed.
u = 50.0 * np.arange(1, STEPS + 1) / STEPS
res = bipanto.simulate(exp, params, u)
print(res.report())

# %%
# Force–displacement curve
# ------------------------
# The reported force is the reaction on the driven clamp along the pulling
# direction. Without a recording we plot the simulation alone; pass
# ``measured={"A1": (u, F)}`` to compare with a test.
files = figures.force_displacement({"A1": res}, OUT / "a1_force", title="A1, paper parameters")
print("wrote", *files)
show(files[0])

# %%
# Against a recording
# -------------------
# ``data/paper-synthetic`` holds synthetic stand-ins for the paper's records
# (made with this model at the paper's stiffnesses plus load-cell noise, see
# its README; not measured data). ``force.csv`` has the columns
# ``displacement_mm,force_N``. The residuals are the paper's
# ``δ_j = (F_sim − F_meas) / max F_meas``, the cost ``K = ½ sqrt(Σ δ² / N)``.
DATA = Path(bipanto.__file__).resolve().parents[2] / "data" / "paper-synthetic"
K = None
if (DATA / "A1" / "force.csv").is_file():
    record = np.loadtxt(DATA / "A1" / "force.csv", delimiter=",", skiprows=1)
    measured = {"A1": (record[:, 0], record[:, 1])}
    figures.force_displacement({"A1": res}, OUT / "a1_vs_record", measured)
    files, deltas, K = figures.residuals({"A1": res}, measured, OUT / "a1_residuals")
    print(f"K = {K:.2e}; largest |δ| = {np.abs(deltas['A1']).max():.2e}")
    show(files[0])

# %%
# Stretch on the deformed sheet
# -----------------------------
# Each bar is coloured by ``l / l0``; the reference sheet is drawn in grey.
# The bars at the four clamped corners carry the largest stretch.
files = figures.spring_maps(
    [
        (net, res.positions[len(u) // 2 - 1], f"u = {u[len(u) // 2 - 1]:g} mm"),
        (net, res.positions[-1], f"u = {u[-1]:g} mm"),
    ],
    OUT / "a1_stretch",
    field="stretch",
)
show(files[0])

# %%
# Energy balance
# --------------
# The system is conservative: the stored energy equals the work of the
# reaction force, ``E(u) = ∫ F du`` (here with the trapezoidal rule).
work = np.trapezoid(np.r_[0.0, res.force], np.r_[0.0, res.displacement])
print(f"stored energy {res.energy[-1]:.1f} N·mm, work of the clamp force {work:.1f} N·mm")
