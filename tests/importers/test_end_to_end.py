"""End to end: a synthetic A1 test rendered as machine + DIC exports, imported, fitted.

The truth is the paper's model at its optimum (k_e = 15.03 N/mm, k_r1 =
14.53, k_r2 = 22.10 N·mm/rad, Harsch et al. 2022) with load-cell noise
σ = 25 mN and DIC noise σ = 0.02 mm; the exports are rendered by
``_render`` (camera rotated 3.5°, 0.125 mm/px, y down, its own clock 1.7 s
behind the machine's, lost points), so the importer must estimate scale,
rotation, mirror, offset and time offset to get the data set back.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from bipanto.cli import main
from bipanto.experiments import PAPER_PARAMS, load_dataset
from bipanto.synthetic import synthesize

from . import _render as R

U_MAX = 20.0  # mm: a coarse path keeps the fit fast
LOST = [(2, 5), (3, 40), (3, 41), (4, 99)]


@pytest.fixture(scope="module")
def truth():
    su = R.frame_displacements(U_MAX)
    return synthesize(
        "A1", "extension", 9, 9, PAPER_PARAMS, U_MAX, n_samples=120, noise_N=0.025,
        shape_displacements=su[su > 0], shape_noise_mm=0.02, seed=7,
    )  # fmt: skip


@pytest.fixture(scope="module")
def imported(truth, tmp_path_factory):
    rng = np.random.default_rng(11)
    d = tmp_path_factory.mktemp("lab")
    R.write_mts(d / "DAQ- Crosshead, … - (Timed).txt", truth.displacement, truth.force, rng)
    net = truth.experiment().network
    V = net.X[net.vertex_ids.ravel()]
    su, frames = R.frame_displacements(U_MAX), []
    for u in su:
        if u == 0:
            frames.append(V + rng.normal(0, 0.02, V.shape))
            continue
        s = truth.shapes
        at = np.isclose(s.displacement, u)
        order = np.lexsort((s.col[at], s.row[at]))
        frames.append(s.xy[at][order])
    R.write_dice(d / "dic", V + rng.normal(0, 0.02, V.shape), frames, LOST)
    out = d / "set" / "A1"
    code = main(
        [
            "import",
            "--machine", str(d / "DAQ- Crosshead, … - (Timed).txt"),
            "--dic", str(d / "dic"),
            "--specimen", "rows=9,columns=9",
            "--test", "extension",
            "--frame-interval", str(R.FRAME_INTERVAL),
            "--out", str(out),
        ]
    )  # fmt: skip
    assert code == 0
    rec = load_dataset(d / "set")["A1"]
    return rec, su


def test_force_record_recovered(truth, imported, capsys):
    rec, _ = imported
    # the preload pause collapses to its first sample (u = 0); then every loading sample
    # of the truth, in N (written in kN with 9 digits), crosshead zeroed at the start
    assert rec.displacement.size == truth.displacement.size
    assert rec.displacement[0] == 0.0 and abs(rec.force[0]) < 0.1
    assert np.allclose(rec.displacement[1:], truth.displacement[1:], rtol=0, atol=1e-8)
    assert np.allclose(rec.force[1:], truth.force[1:], rtol=0, atol=1e-5)
    assert rec.provenance["synthetic"] is False
    assert rec.provenance["machine_layout"] == "MTS TestSuite/TestWorks"


def test_shapes_recovered_within_dic_noise(truth, imported):
    rec, su = imported
    s, t = rec.shapes, truth.shapes
    assert s is not None
    got_u = np.unique(s.displacement)
    assert got_u.size == int((su > 0).sum())
    # frame displacements from the estimated time offset: the truth's within 0.02 s x rate
    true_u = np.unique(t.displacement)
    assert np.abs(got_u - true_u).max() < 0.02 * R.RATE
    err = []
    for u, u0 in zip(got_u, true_u):
        a = s.displacement == u
        b = t.displacement == u0
        truth_xy = {(i, j): xy for i, j, xy in zip(t.row[b], t.col[b], t.xy[b])}
        for i, j, xy in zip(s.row[a], s.col[a], s.xy[a]):
            err.append(np.linalg.norm(xy - truth_xy[(i, j)]))
    err = np.array(err)
    # DIC noise 0.02 mm per coordinate in the frame and in the reference: |e| ~ 0.02·√2·√2
    assert np.sqrt(np.mean(err**2)) < 0.06
    assert err.max() < 0.2
    # lost points are left out, not guessed: frame 3 lost points 40 and 41
    assert (s.displacement == got_u[2]).sum() == 100 - 2


def test_fit_runs_on_the_import(imported, tmp_path):
    """``bipanto fit`` on the import: converges to the noise level and, with the pin and
    bending stiffnesses held at the truth, recovers k_e (a wrong kN->N conversion or a
    wrong displacement zero would move it far off)."""
    rec, _ = imported
    free, fixed = tmp_path / "free", tmp_path / "fixed"
    args = ["fit", str(rec.path.parent), "--method", "least-squares", "--quiet"]
    assert main([*args, "--out", str(free)]) == 0
    res = json.loads((free / "fit.json").read_text())
    assert res["success"]
    # A1 alone does not separate k_r1 from k_r2 (their correlation is ~ -1), but the curve
    # is reproduced to the load-cell noise
    assert res["residual_ratio"] < 1.5
    start = f"20,{PAPER_PARAMS['k_r1']},{PAPER_PARAMS['k_r2']}"
    assert main([*args, "--start", start, "--fix", "k_r1,k_r2", "--out", str(fixed)]) == 0
    k_e = json.loads((fixed / "fit.json").read_text())["params"]["k_e"]
    assert abs(k_e - PAPER_PARAMS["k_e"]) / PAPER_PARAMS["k_e"] < 0.02


def test_given_time_offset_puts_frames_on_the_truth(truth, imported, tmp_path, capsys):
    rec, su = imported
    lab = rec.path.parents[1]
    out = tmp_path / "set" / "A1"
    args = ["import", "--machine", str(lab / "DAQ- Crosshead, … - (Timed).txt"),
            "--dic", str(lab / "dic"), "--specimen", "rows=9,columns=9", "--test", "extension",
            "--frame-interval", str(R.FRAME_INTERVAL), "--out", str(out)]  # fmt: skip
    assert main([*args, "--time-offset", str(R.CAMERA_START)]) == 0
    assert "offset 1.3 s (given)" in capsys.readouterr().out
    got = np.unique(load_dataset(out.parent)["A1"].shapes.displacement)
    # frame displacement = RATE * (k * interval + offset - LOAD_START), interpolated exactly
    assert np.allclose(got, np.unique(truth.shapes.displacement), rtol=0, atol=1e-6)
