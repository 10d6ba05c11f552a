"""
Diagnose what the model misses
==============================

A data set whose records the paper's spring model cannot follow: where does
it miss, which physics is missing, and how good is the model once that physics
is added? We walk through one case, ``data/concealed-contact`` — synthetic
records (not measured; see its README) with one concealed effect — from the
mismatch plot to the improved fit, first by hand with the building blocks, then
with :func:`bipanto.diagnosis.diagnose`, which does all of it (for every
candidate, and for several effects at once) and decides only on evidence
beyond noise.

Units throughout: mm, N; ``k_e`` in N/mm, ``k_r1`` and ``k_r2`` in N·mm/rad.
"""

# %%
# Settings
# --------
# The tests (``BIPANTO_TUTORIAL_FAST=1``) use B1 and B2 and a coarser path;
# run as a script (or in the documentation) the tutorial uses A1 and B1.
# Files go to ``OUT`` (``_settings.py``).
from pathlib import Path

import matplotlib.pyplot as plt
from _settings import FAST, OUT, show

import bipanto
from bipanto.diagnosis import DiagnosisOptions, candidate_terms, dense, diagnose, locate
from bipanto.diagnosis.models import joint_spec
from bipanto.experiments.recordings import load_dataset
from bipanto.identification import estimate_noise, fit
from bipanto.modelspec import BaseSpec
from bipanto.physics import ContactSettings
from bipanto.plotting import diagnosis as plots

NAMES = ["B1", "B2"] if FAST else ["A1", "B1"]
STEPS = 40 if FAST else 60


# %%
# The records
# -----------
# A data set is a directory of recordings (``experiment.toml``, ``force.csv``,
# ``shapes.csv``); the provenance says the records are synthetic, not what
# was concealed.
DATA = Path(bipanto.__file__).resolve().parents[2] / "data" / "concealed-contact"
ds = load_dataset(DATA).subset(NAMES)
for r in ds:
    print(
        f"{r.name}: {r.kind}, {r.displacement.size} samples to {r.u_max:g} mm, "
        f"F_max = {r.f_max:.3g} N"
    )

# %%
# The baseline fit and where it misses
# ------------------------------------
# The paper's model fitted with the paper's cost (20 points per experiment),
# then compared with *every* recorded sample. The noise σ comes from the record
# itself (local cubic fits), so "beyond noise" needs no outside information.
base = fit(ds, "least-squares", spec=BaseSpec(), max_evaluations=15 if FAST else None)
print(base.report())
sigma = {r.name: estimate_noise(r.displacement, r.force) for r in ds}
ev = dense.evaluate(
    ds,
    BaseSpec(),
    base.values,
    sigma,
    steps=STEPS,
    flag=True,
    contact=ContactSettings(thickness=1.0),
)
fig, axes = plt.subplots(
    1, len(NAMES), figsize=(4.5 * len(NAMES), 3.2), squeeze=False, layout="constrained"
)
for ax, (name, e) in zip(axes[0], ev.experiments.items()):
    ax.fill_between(e.u, -2 * e.sigma, 2 * e.sigma, color="0.85", label="±2σ noise")
    ax.plot(e.u, e.residual, ".", ms=2, color="tab:red", label="measured − baseline")
    for m in locate(name, e.u, e.residual, e.sigma):
        print(f"{name} {m.from_mm:.3g}–{m.to_mm:.3g} mm: {m.signal} (p = {m.p_value:.2g})")
    ax.set_title(f"{name}: RMS residual {e.rms / e.sigma:.3g} σ")
    ax.set_xlabel("displacement u (mm)")
    ax.set_ylabel("residual (N)")
    ax.legend()
fig.savefig(OUT / "mismatch.png", dpi=120)

# %%
# The residual is no noise: it runs in long arcs over tens of millimetres.
# What does the baseline simulation do there? ``flag=True`` ran
# :func:`~bipanto.diagnosis.flag_states` on every state of the fine path: it
# flags unphysical configurations and where they begin.
for e in ev.experiments.values():
    for f in e.flags:
        print(f"{e.name}: {f.kind:12s} {f.from_mm:5.3g}–{f.to_mm:5.3g} mm  {f.signal}")
crossing = {
    e.name: next((f.from_mm for f in e.flags if f.kind == "crossing"), None)
    for e in ev.experiments.values()
}

# %%
# In the baseline the bars pass through each other — the self-contact the
# paper names as its model's main gap. Refitting must tell whether contact
# explains the records (and not, say, stiffening bars).

# %%
# The whole diagnosis
# -------------------
# :func:`~bipanto.diagnosis.diagnose` repeats the steps above as a forward
# selection: it screens each candidate by its force signature against the
# residual, refits the strongest on the dense records (a law in each of its
# forms), and adds the best by BIC only if the F test against the current model
# is significant at 1 % (Bonferroni over the candidates), its extra parameter
# differs from its null value, and it predicts the held-out largest
# displacements better; then it screens again at the joint fit, until the noise
# floor is reached or nothing more helps. Whatever stays systematic is listed,
# located, as ``unexplained``. Every setting is a field of
# :class:`~bipanto.diagnosis.DiagnosisOptions` (``start=base.values``: its
# baseline fit starts where ours ended).
opts = DiagnosisOptions(steps=STEPS, start=base.values, polish=3 if FAST else 6)
d = diagnose(ds, opts, candidates=["self_contact", "nonlinear_extension"], out=OUT / "diagnosis")
print(d.report())
print("forward steps:", [(s["added"], round(s["rms_ratio"], 3)) for s in d.steps])
print("unexplained:", d.unexplained)

# %%
# Before and after
# ----------------
# The records, the baseline and the improved fit; then the residuals of both,
# with the ±2σ noise band.
show(plots.force_curves(d, OUT / "force_curves.png"))
show(plots.residual_plot(d, OUT / "residuals.png"))

# %%
# The deformed sheet where the baseline misses most: crossing bars red, bars
# within the fitted contact distance orange.
terms = [t for t in candidate_terms(None) if t.name in d.verdict]
shape = plots.worst_shape(d, ds, [joint_spec(terms, ds.names)], OUT / "shape.png")
if shape is not None:
    show(shape)

# %%
# In words
# --------
print(d.conclusion)

# %%
# A defect in one cell
# --------------------
# A printed sheet can also be wrong in one place: powder sintered into the pin
# clearances of one cell fuses those pins shut. ``data/defect-fused`` is such a
# case (synthetic records, see its README; what is concealed and where is kept
# out of the data). No global candidate can say *where*; the DIC positions can.
# First the baseline on the dense records, then the map of vertex position
# residuals it leaves: RMS over the DIC frames of ``|x_sim − x|`` per vertex.
import numpy as np  # noqa: E402

from bipanto.diagnosis.defects import find_defects  # noqa: E402
from bipanto.identification.cost import DenseSettings  # noqa: E402
from bipanto.plotting.defects import defect_map  # noqa: E402

fused = load_dataset(DATA.parent / "defect-fused")
fsigma = {r.name: estimate_noise(r.displacement, r.force) for r in fused}
fbase = fit(
    fused, "levenberg-marquardt", dict(bipanto.PAPER_PARAMS), settings=DenseSettings(fsigma, STEPS)
)
print(f"baseline on the dense records: RMS/σ = {fbase.statistics.rms_ratio:.3g}")
search = find_defects(fused, fbase, fsigma)
rmap = search.residual_map["A1"]
worst = np.unravel_index(np.nanargmax(rmap), rmap.shape)
print(f"A1: largest vertex residual {rmap[worst]:.3g} mm at vertex row {worst[0]}, col {worst[1]}")

# %%
# The residual peaks at a corner of one cell. The search turns that into a
# located, modelled defect: the sensitivities of every force sample and DIC
# coordinate to a stiffness factor per cell and spring family (243 on this 9 × 9
# sheet) from one solve, a sparse selection of the cells the data demand, a refit
# of those factors with the shared base stiffnesses, and the test beyond noise
# (the ``docs`` page *Print defects and free-form laws*). :func:`diagnose` runs
# the same search on its final joint model and adds ``local_defect`` to the
# verdict.
for x in search.defects:
    print(x.describe(fused[x.experiment].rows, fused[x.experiment].columns))
located = search.defects[0].cell
show(defect_map(search, "A1", OUT / "defects_A1.png"))
