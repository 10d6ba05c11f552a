"""
Identify the stiffnesses from the five experiments
==================================================

The paper's identification (section 3.1): one parameter set
``β = (k_e, k_r1, k_r2)`` fitted to the force–displacement records of all
five tests at once, by minimising

``K(β) = ½ sqrt( Σ_i Σ_j δ_ij² / N )``,  ``δ_ij = (f_ij − f̄_ij) / f̄_i,max``

over 20 equilibria per experiment. We fit the bundled **synthetic** records
``data/paper-synthetic`` (made with this model at the paper's values
k_e = 15.03 N/mm, k_r1 = 14.53, k_r2 = 22.10 N·mm/rad plus 25 mN load-cell
noise — see its README; not measured data) from the paper's start
(20, 10, 50), look at the uncertainty, and check how well a fit on some tests
predicts the others.
"""

# %%
# Settings
# --------
# As a script: all five experiments, the paper's Nelder–Mead as well as the
# gradient-based least-squares fit, and a loss surface. In the tests
# (``BIPANTO_TUTORIAL_FAST=1``): the least-squares fit on three experiments
# only. Files go to ``OUT`` (``_settings.py``).
from pathlib import Path

from _settings import FAST, OUT, show

import bipanto
from bipanto.experiments.recordings import load_dataset
from bipanto.identification import Evaluator, fit, loss_surface, train_test
from bipanto.plotting.fit import plot_fit_curves, plot_loss_surface

DATA = Path(bipanto.__file__).resolve().parents[2] / "data" / "paper-synthetic"


# %%
# The recordings
# --------------
# A data set is a directory of experiment directories, each with an
# ``experiment.toml`` (specimen and test) and a ``force.csv``
# (``displacement_mm,force_N``). Loading validates every file first: a bad
# recording is reported with its file and line before anything is fitted.
data = load_dataset(DATA)
if FAST:
    data = data.subset(["A1", "B1", "A3"])
for rec in data.recordings:
    print(
        f"{rec.name}: {rec.kind}, {len(rec.displacement)} samples up to "
        f"{rec.displacement.max():g} mm, synthetic={rec.provenance.get('synthetic')}"
    )

# %%
# Least squares with exact sensitivities
# --------------------------------------
# ``method="least-squares"`` runs scipy's trust-region least squares on the
# residual vector δ, in log-parameters (so stiffnesses stay positive), with the
# Jacobian from implicit differentiation of the equilibria: one extra solve
# with the factorised tangent per equilibrium instead of finite differences.
ls = fit(data, "least-squares", bipanto.PAPER_START)
print(ls.report())
files = plot_fit_curves(
    {r.name: (r.displacement, r.force) for r in data.recordings},
    {n: (e.u_mm, e.simulated_N) for n, e in ls.per_experiment.items()},
    OUT / "fit_curves.png",
    title="least-squares fit",
    costs={n: e.cost for n, e in ls.per_experiment.items()},
)
show(files[0])

# %%
# The paper's Nelder–Mead
# -----------------------
# The same cost, minimised without derivatives from the same start; it needs
# many more cost evaluations (each one path solve per experiment).
if not FAST:
    nm = fit(data, "nelder-mead", bipanto.PAPER_START)
    print(
        f"Nelder–Mead: {nm.evaluations} evaluations, {nm.wall_s:.1f} s, K = {nm.cost:.5f}; "
        f"least squares: {ls.evaluations} evaluations, {ls.wall_s:.1f} s, K = {ls.cost:.5f}"
    )

# %%
# How far to trust the parameters
# -------------------------------
# Standard errors come from the Jacobian at the optimum and the noise level
# estimated from the residuals; strongly correlated parameters are pinned down
# only in combination.
for name in ls.varied:
    print(f"{name} = {ls.values[name]:.3f} ± {ls.stderr[name]:.3f}")

# %%
# Prediction: fit on some tests, predict the others
# -------------------------------------------------
# How *predictive* is one parameter set? Fit on the extension tests and
# predict the remaining ones with the fitted values.
train = ["A1", "B1"]
tt = train_test(data, train, params=bipanto.PAPER_START)
print(
    f"fitted on {train}: K = {tt.cost:.5f}; predicted {tt.test['experiments']}: "
    f"K = {tt.test['cost']:.5f}"
)

# %%
# The loss surface (paper Fig. 9)
# -------------------------------
# ``K`` over ``k_r1 × k_r2`` at the fitted ``k_e`` (±30 %) and over ``k_e``.
if not FAST:
    surf = loss_surface(Evaluator(data), ls.values, span=0.3, n=5)
    files = plot_loss_surface(surf, OUT / "loss_surface.png")
    show(files[0])
