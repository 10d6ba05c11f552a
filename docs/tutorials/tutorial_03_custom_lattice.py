"""
Build your own lattice
======================

The model is not tied to the bi-pantographic sheet: any
:class:`~bipanto.lattice.network.SpringNetwork` — nodes, bars, hinges, family
labels and named node sets — can be loaded with the conditions of
:mod:`bipanto.constraints` and solved with
:class:`~bipanto.solver.PathSolver`.

First a network written by hand (a straight chain, whose answer we know), then
a plain pantographic sheet from :func:`bipanto.lattice.pantographic`.
"""

# %%
# Settings
# --------
# Files go to ``OUT`` (``_settings.py``); the tests use shorter paths.
import numpy as np
from _settings import FAST, OUT, show

import bipanto
from bipanto.constraints import Fixed, Prescribed, Reduction
from bipanto.io.mesh import write_state
from bipanto.lattice import SpringNetwork, pantographic
from bipanto.plotting import figures
from bipanto.solver import PathSolver

STEPS = 5 if FAST else 20


# %%
# A network by hand
# -----------------
# Five nodes on a line, four bars of 10 mm, a bending hinge ``(p, s, q)`` at
# every interior node. Rest lengths and rest angles are taken from the
# reference positions, so the network is stress-free there.
n = 4
X = np.column_stack([10.0 * np.arange(n + 1), np.zeros(n + 1)])
bars = np.column_stack([np.arange(n), np.arange(1, n + 1)])
hinges = np.column_stack([np.arange(n - 1), np.arange(1, n), np.arange(2, n + 1)])
chain = SpringNetwork(
    X=X,
    bars=bars,
    hinges=hinges,
    bar_family=["bar"] * n,
    hinge_family=["bend"] * (n - 1),
    node_sets={"first": [0], "last": [n]},
)
print(chain.families(), chain.l0, chain.phi0)

# %%
# Every family needs a stiffness parameter; the model maps families to names.
k_e = 15.0  # N/mm
model = bipanto.SpringModel(
    chain, {"k_e": k_e, "k_b": 20.0}, family_parameters={"bar": "k_e", "bend": "k_b"}
)

# %%
# Boundary conditions: node 0 fixed, node ``n`` moved by ``(u, 0)``. They are
# eliminated (``q = q(z, u)``); the reported force is the reaction on the
# driven node along the driving direction.
red = Reduction(chain, [Fixed("first"), Prescribed("last", direction=(1.0, 0.0))])
u_chain = np.linspace(1.0, 8.0, STEPS)
res_chain = PathSolver(model, red).solve_path(u_chain)
print("F =", res_chain.force, "N;  k_e u / n =", k_e * u_chain / n, "N")

# %%
# A pantographic sheet
# --------------------
# Two orthogonal fibre families at ±45°, pivots at the crossings (``pin``
# hinges) and straight fibres (``bend`` hinges). The generator names the two
# opposite fibre edges ``left`` and ``right``: hold one and pull the other.
sheet = pantographic(6, 12, spacing=10.0)
print(f"{sheet.n_nodes} nodes, {len(sheet.bars)} bars; families {sheet.families()}")
sheet_params = {"k_e": 15.0, "k_r1": 14.5, "k_r2": 22.1}
sheet_model = bipanto.SpringModel(
    sheet, sheet_params, family_parameters={"bar": "k_e", "pin": "k_r1", "bend": "k_r2"}
)
sheet_red = Reduction(sheet, [Fixed("left"), Prescribed("right", (1.0, 0.0))])
u_sheet = np.linspace(1.0, 20.0, 4 * STEPS)
res_sheet = PathSolver(sheet_model, sheet_red).solve_path(u_sheet)
print(res_sheet.report())

# %%
# Fields, figures and exports work on any network. ``energy`` needs the
# model here, because these families are not the bi-pantographic ones.
files = figures.spring_maps(
    [(sheet, res_sheet.positions[-1], f"u = {u_sheet[-1]:g} mm")],
    OUT / "sheet_energy",
    field="energy",
    model=sheet_model,
)
show(files[0])
files = write_state(OUT / "sheet.vtu", sheet, res_sheet.positions[-1], model=sheet_model)
print("wrote", *files)
