"""The tutorials of ``docs/tutorials/`` run top to bottom and compute the right physics.

Each tutorial is a plain script; it runs exactly once here (one module-scoped
fixture each), with its short settings (``BIPANTO_TUTORIAL_FAST=1``), in a
subprocess (``run_tutorial.py``: a GL crash in a render fails a test, not the
run; where pyvista cannot render off-screen, the tests of the rendering tutorial
are skipped), writing into a temporary directory. The fixture returns the script's
globals; the tests check the physical quantities each tutorial computes
against a reference whose source is named in the test.
"""

from __future__ import annotations

import json
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests._system import needs_offscreen_gl, offscreen_env

ROOT = Path(__file__).resolve().parents[2]
TUTORIALS = ROOT / "docs" / "tutorials"
RUNNER = Path(__file__).with_name("run_tutorial.py")


def run_tutorial(name: str, out: Path) -> dict:
    """Run ``docs/tutorials/<name>.py`` as a script; its globals, plus ``OUT`` and ``stdout``."""
    env = dict(
        offscreen_env(), BIPANTO_TUTORIAL_FAST="1", BIPANTO_TUTORIAL_OUT=str(out), MPLBACKEND="Agg"
    )
    results = out / "globals.pickle"
    p = subprocess.run(
        [sys.executable, str(RUNNER), str(TUTORIALS / f"{name}.py"), str(results)],
        env=env,
        capture_output=True,
        text=True,
        timeout=1800,
        cwd=out,
    )
    assert p.returncode == 0, f"{name}.py failed:\n{(p.stdout + p.stderr)[-4000:]}"
    with open(results, "rb") as fh:
        ns = pickle.load(fh)
    return {**ns, "OUT": out, "stdout": p.stdout}


def _fixture(name: str):
    @pytest.fixture(scope="module")
    def tutorial(tmp_path_factory):
        return run_tutorial(name, tmp_path_factory.mktemp(name))

    return tutorial


#: the parallel suite's work units are the tutorials (tests/conftest.py), not this module
UNITS_BY_FIXTURE = True
RUN = {
    "tutorial_01_bias_extension": "t01",
    "tutorial_02_paraview_overlay": "t02",
    "tutorial_03_custom_lattice": "t03",
    "tutorial_04_identification": "t04",
    "tutorial_diagnose": "tdiag",
    "tutorial_cycles": "tcyc",
}
t01 = _fixture("tutorial_01_bias_extension")
t02 = _fixture("tutorial_02_paraview_overlay")
t03 = _fixture("tutorial_03_custom_lattice")
t04 = _fixture("tutorial_04_identification")
tdiag = _fixture("tutorial_diagnose")
tcyc = _fixture("tutorial_cycles")


def test_every_tutorial_is_run_here():
    """A new tutorial cannot be left out: every docs/tutorials/tutorial_*.py has a fixture."""
    assert sorted(p.stem for p in TUTORIALS.glob("tutorial_*.py")) == sorted(RUN)
    assert all(name in globals() for name in RUN.values())


# -- 01: bias extension ----------------------------------------------------------
def test_01_force_at_25_and_50_mm(t01):
    """The physical quantity: A1's force at 25 and 50 mm at the paper's stiffnesses.

    Reference: about 15.3 N and 58.6 N (docs/model.rst, "Units"; values of an
    independent implementation of the same model, kept as the project's reference).
    """
    res = t01["res"]
    f = dict(zip(np.round(res.displacement, 6), res.force))
    assert abs(f[25.0] - 15.3) < 0.2
    assert abs(f[50.0] - 58.6) < 0.5


def test_01_sheet_stays_mirror_symmetric(t01):
    """A1 is symmetric about its horizontal mid-line, and so is its deformed shape."""
    net, res = t01["net"], t01["res"]
    n_rows = net.vertex_ids.shape[0] - 1
    x = res.positions[-1]
    top = x[net.vertex_ids[n_rows]]
    bottom = x[net.vertex_ids[0]]
    mid = 0.5 * n_rows * np.sqrt(2.0) * (17.0 / np.sqrt(2.0))
    np.testing.assert_allclose(top[:, 0], bottom[:, 0], atol=1e-6)
    np.testing.assert_allclose(top[:, 1] - mid, mid - bottom[:, 1], atol=1e-6)


def test_01_matches_the_synthetic_record(t01):
    """data/paper-synthetic/A1 was made with this model at these stiffnesses: only
    load-cell noise remains (σ = 25 mN, its README). Pure noise gives
    K ≈ ½ sqrt(n) σ / F_max, 4e-4 at the n = 4 points of the short run."""
    assert t01["K"] is not None, "data/paper-synthetic is not next to the package"
    assert t01["K"] < 2e-3


def test_01_energy_equals_work(t01):
    """Conservative springs: ∫F du matches the stored energy (trapezoid error shrinks
    with more steps, so a finer path than the tutorial's is solved here)."""
    import bipanto

    fine = bipanto.simulate(t01["exp"], t01["params"], np.linspace(2.5, 25.0, 10))
    w = np.trapezoid(np.r_[0.0, fine.force], np.r_[0.0, fine.displacement])
    assert abs(w - fine.energy[-1]) < 0.01 * fine.energy[-1]


# -- 02: export and renders (the tutorial renders: skipped without off-screen GL) ----
@needs_offscreen_gl
def test_02_export_round_trip(t02):
    """The physical quantity: the right clamp's displacement read back from the XDMF
    series is the imposed u = 50 mm (the load case, docs/model.rst), and the spring
    energies in the files add up to the simulated energy."""
    from bipanto.io.xdmf import read_xdmf_series

    times, disp, right, res = t02["times"], t02["disp"], t02["right"], t02["res"]
    out = t02["OUT"]
    assert times[0] == 0.0 and times[-1] == 50.0
    np.testing.assert_allclose(disp[right, 0], 50.0, atol=1e-9)
    np.testing.assert_allclose(disp[:, 2], 0.0)
    _, _, _, hsteps = read_xdmf_series(out / "A1_hinges.xdmf")
    steps = t02["steps"]
    e = np.nansum(steps[-1][1]["energy"][0]) + np.nansum(hsteps[-1][1]["energy"][0])
    assert abs(e - res.energy[-1]) < 1e-8 * res.energy[-1]
    assert (out / "A1.h5").is_file()  # beside the .xdmf, not in the working directory


@needs_offscreen_gl
def test_02_renders(t02):
    """The overlay has the requested size and content; the tracked points were the
    simulated vertices shifted by 0.3 mm (the tutorial's synthetic recording), so
    their RMS distance to the vertices is 0.300 mm."""
    import matplotlib.pyplot as plt

    out = t02["OUT"]
    img = plt.imread(out / "overlay_50.png")
    assert img.shape[:2] == (900, 1200)
    assert np.ptp(img[..., :3]) > 0.5  # not blank
    assert plt.imread(out / "fig10.png").shape[:2] == (840, 1120)
    assert t02["info"].panels[0]["rms_mm"] == pytest.approx(0.3, abs=5e-4)
    assert "RMS distance" in t02["stdout"] and "0.300 mm" in t02["stdout"]


# -- 03: custom lattice -----------------------------------------------------------
def test_03_chain_force_is_k_e_u_over_n(t03):
    """The physical quantity: the force of n bars in series pulled by u.

    Reference: each bar stretches by u / n, so F = k_e u / n exactly (analytic).
    """
    n, k_e, u, res = t03["n"], t03["k_e"], t03["u_chain"], t03["res_chain"]
    np.testing.assert_allclose(res.force, k_e * u / n, rtol=1e-9)
    np.testing.assert_allclose(res.positions[-1][:, 1], 0.0, atol=1e-12)


def test_03_sheet_energy_equals_work(t03):
    """Conservative springs: E(u) = ∫ F du along the path."""
    res = t03["res_sheet"]
    work = np.trapezoid(np.r_[0.0, res.force], np.r_[0.0, res.displacement])
    assert res.force[-1] > res.force[0] > 0
    assert abs(work - res.energy[-1]) < 0.01 * res.energy[-1]


def test_03_exported_energy_matches_the_model(t03):
    """The energies in the tutorial's ``sheet.vtu`` add up to the simulated energy."""
    meshio = pytest.importorskip("meshio")

    m = meshio.read(t03["OUT"] / "sheet.vtu")
    total = sum(np.nansum(b) for b in m.cell_data["energy"])
    energy = t03["res_sheet"].energy[-1]
    assert abs(total - energy) < 1e-9 * energy


# -- 04: identification -----------------------------------------------------------
def test_04_recovers_the_generating_stiffnesses(t04):
    """The physical quantity: the fitted stiffnesses.

    Reference: data/paper-synthetic was generated at k_e = 15.03 N/mm,
    k_r1 = 14.53 and k_r2 = 22.10 N·mm/rad with 25 mN noise (its README); the fit
    recovers them within 2 %.
    """
    import bipanto

    ls = t04["ls"]
    for name, true in bipanto.PAPER_PARAMS.items():
        assert abs(ls.values[name] / true - 1) < 0.02, (name, ls.values[name])


def test_04_prediction_cost_is_at_noise_level(t04):
    """The records differ from the model only by noise (data/paper-synthetic/README.md),
    so a fit on two tests predicts the others almost as well as it fits (K well below 1 %)."""
    assert t04["tt"].test["cost"] < 0.01


# -- diagnose ---------------------------------------------------------------------
#: the generating truth of data/concealed-contact, kept out of the data directory:
#: penalty contact with a 0.7 mm contact distance at k_e = 13.8 N/mm, k_r1 = 16.2 and
#: k_r2 = 19.6 N·mm/rad
CONTACT_TRUTH = json.loads((ROOT / "tests/diagnosis/truth/contact.json").read_text("utf-8"))


def test_diagnose_names_contact_and_fits_to_noise(tdiag):
    """The concealed effect is self-contact: it is named, and the refit reaches the noise."""
    d = tdiag["d"]
    assert CONTACT_TRUTH["effect"] == "self_contact"
    assert d.verdict == [CONTACT_TRUTH["effect"]]
    assert d.baseline.stats.rms_ratio > 10  # the baseline misses by far
    assert d.improved.stats.rms_ratio < 1.3  # the refit is at the noise floor


def test_diagnose_refit_recovers_the_sheet(tdiag):
    """The physical quantities: k_e and the contact distance of the refit.

    Reference: tests/diagnosis/truth/contact.json (k_e = 13.8 N/mm, contact distance
    0.7 mm).
    """
    p = tdiag["d"].improved.params
    assert abs(p["k_e"] / CONTACT_TRUTH["base"]["k_e"] - 1) < 0.05
    # penalty contact generated the records, the candidate is a barrier: 15 %
    assert abs(p["t_c"] / CONTACT_TRUTH["settings"]["thickness"] - 1) < 0.15


def test_diagnose_bars_cross_in_the_baseline(tdiag):
    """Without contact, B1's bars pass through each other under extension (the paper;
    docs/model.rst, "What the model leaves out"), here between 20 and 45 mm."""
    crossing = tdiag["crossing"]
    assert crossing["B1"] is not None and 20 < crossing["B1"] < 45


def test_diagnose_defect_from_the_residual_map_to_the_cell(tdiag):
    """The tutorial's defect case finds the fused pins of A1 in their cell.

    Reference: tests/diagnosis/truth/defect-fused.json (fused pins in cell [5, 3] of
    A1, generated by struts across the rhombi, not by the fitted factors); the
    largest vertex residual of the baseline is a corner of the located cell.
    """
    truth = json.loads((ROOT / "tests/diagnosis/truth/defect-fused.json").read_text("utf-8"))
    (t,) = truth["defects"]
    (x,) = [x for x in tdiag["search"].defects if x.experiment == t["experiment"]]
    assert tuple(tdiag["located"]) == tuple(t["cell"]) == x.cell
    assert x.family == "pin" and x.factor > 2
    i, j = tdiag["worst"]
    assert i - x.cell[0] in (0, 1) and j - x.cell[1] in (0, 1)
    assert (tdiag["OUT"] / "defects_A1.png").stat().st_size > 0
    assert "row 6 of 9 counted from the bottom edge" in tdiag["stdout"]


# -- cycles: loading–unloading, elastoplastic pins -------------------------------------
def test_cycles_recovers_the_yield_moment(tcyc):
    """The physical quantity: the pins' yield moment and hardening.

    Reference: tests/diagnosis/truth/cyclic-plastic-pins.json (the generator's
    M_y = 2 N·mm, H_p = 3 N·mm/rad in a Bouc–Wen law, not the fitted one):
    within 15 % and 30 % (issue 14)."""
    truth = json.loads((ROOT / "tests/diagnosis/truth/cyclic-plastic-pins.json").read_text())
    for name, tol in (("M_y", 0.15), ("H_p", 0.30)):
        assert abs(tcyc["fitted"][name] / truth["params"][name] - 1) < tol, name


def test_cycles_energy_balance(tcyc):
    """Work of the machine over each cycle = dissipation + change of stored energy
    (energy conservation; trapezoidal work on 0.5 mm steps, 1 % of the work), and
    the dissipation grows with the level (the loops widen)."""
    s0 = 0.0
    for c in tcyc["cyc"].cycles:
        assert abs(c.work_mJ - c.dissipated_mJ - (c.stored_mJ - s0)) < 0.01 * c.work_mJ + 0.01
        s0 = c.stored_mJ
    d = [c.dissipated_mJ for c in tcyc["cyc"].cycles]
    assert all(b > a > 0 for a, b in zip(d, d[1:]))
