"""The open-world data sets and their generator (``scripts/make_openworld.py``).

References: the recording format (every ``data/openworld-*`` set loads and
validates, says ``synthetic = true``, and its generating truth is kept outside
it, in ``tests/diagnosis/truth/openworld-*.json``); byte-identical regeneration
from the seeds; the generator's own constitutive laws and contact term are
checked against central differences of their energies (their forces are what
the records are made of), and its sudden event is a force drop in one test.
"""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from bipanto import PAPER_PARAMS, preset, simulate
from bipanto.experiments.recordings import load_dataset
from tests._helpers import assert_close, fd_gradient

ROOT = Path(__file__).resolve().parents[2]
SETS = sorted(p.name for p in (ROOT / "data").glob("openworld-*"))


def _generator():
    if "make_openworld" not in sys.modules:
        spec = importlib.util.spec_from_file_location(
            "make_openworld", ROOT / "scripts" / "make_openworld.py"
        )
        mod = importlib.util.module_from_spec(spec)
        sys.modules["make_openworld"] = mod  # dataclasses look their module up
        spec.loader.exec_module(mod)
    return sys.modules["make_openworld"]


def test_every_set_is_generated_and_valid():
    gen = _generator()
    assert SETS == sorted(f"openworld-{n}" for n in gen.SETS)
    for name in SETS:
        ds = load_dataset(ROOT / "data" / name)
        truth = json.loads((ROOT / "tests" / "diagnosis" / "truth" / f"{name}.json").read_text())
        assert [r.name for r in ds] == sorted(gen.EXPERIMENTS)
        assert set(truth["experiments"]) == set(gen.EXPERIMENTS)
        for r in ds:
            assert r.provenance["synthetic"] is True
            assert gen.SAMPLES[0] <= r.displacement.size <= gen.SAMPLES[1]
            assert r.displacement[0] == 0.0 and r.u_max == gen.U_MAX
            assert r.shapes is not None and set(r.shapes.displacement) == set(gen.SHAPE_AT_MM)
            # nothing of the truth leaks into the data set
            text = (r.path / "experiment.toml").read_text()
            assert all(e not in text for e in truth["effects"])
        # a set with an effect differs from its own baseline beyond the noise
        worst = max(e["effect_rms_N"] for e in truth["experiments"].values())
        assert (worst > 5 * truth["noise_N"]) == bool(truth["effects"]), name


@pytest.mark.parametrize("name", ["none", "event"])
def test_regeneration_is_byte_identical(name, tmp_path):
    gen = _generator()
    gen.main(["--sets", name, "--out", str(tmp_path / "data"), "--truth", str(tmp_path / "t")])
    ours = ROOT / "data" / f"openworld-{name}"
    for f in sorted(p.relative_to(ours) for p in ours.rglob("*") if p.is_file()):
        assert (tmp_path / "data" / f"openworld-{name}" / f).read_bytes() == (
            ours / f
        ).read_bytes(), f
    truth = ROOT / "tests" / "diagnosis" / "truth" / f"openworld-{name}.json"
    assert (tmp_path / "t" / truth.name).read_bytes() == truth.read_bytes()


def test_the_event_is_a_force_drop_in_one_test():
    truth = json.loads(
        (ROOT / "tests" / "diagnosis" / "truth" / "openworld-event.json").read_text()
    )
    (exp,) = [k for k, v in truth["experiments"].items() if "broken_bars" in v]
    e = truth["experiments"][exp]
    drop = e["force_before_break_N"] - e["force_after_break_N"]
    assert drop > 10 * truth["noise_N"]
    r = {r.name: r for r in load_dataset(ROOT / "data" / "openworld-event")}[exp]
    at = truth["settings"]["break"]["at_mm"]
    i = np.searchsorted(r.displacement, at)
    # the first sample after the break lies below the line through the last four before it
    line = np.polyfit(r.displacement[i - 4 : i], r.force[i - 4 : i], 1)
    assert np.polyval(line, r.displacement[i]) - r.force[i] > 0.5 * drop


@pytest.mark.parametrize("law", ["power", "tanh", "cosh"])
def test_generator_laws_are_consistent(law):
    gen = _generator()
    f = {
        "power": gen.PowerHardening(beta=0.6, s1=0.5),
        "tanh": gen.TanhSoftening(s1=0.45),
        "cosh": gen.CoshHardening(beta=0.8, s1=0.5),
    }[law]
    s = np.linspace(-1.2, 1.1, 41)
    k = np.full(s.size, 2.0)
    psi, psi_s, psi_ss = f(s, k)
    h = 1e-6
    assert_close(psi_s, (f(s + h, k)[0] - f(s - h, k)[0]) / (2 * h), what="psi_s")
    assert_close(psi_ss, (f(s + h, k)[1] - f(s - h, k)[1]) / (2 * h), what="psi_ss")
    small = f(np.array([1e-4]), np.array([2.0]))
    assert small[2][0] == pytest.approx(2.0, rel=1e-5)  # Hookean at small rotation


def test_generator_contact_force_and_tangent():
    """Sampled-point contact on a stretched state with touching bars: force = dE/dq (FD)."""
    gen = _generator()
    exp = preset("A1")
    res = simulate(exp, PAPER_PARAMS, [30.0])
    net = exp.network
    term = gen.SampledContact(net, thickness=0.75, k=60.0)
    q = res.positions[-1].ravel()
    vals = term.evaluate(q)
    assert vals.energy.size > 0, "no active contact pair on the test state"
    dofs = np.unique(vals.dofs)[:12]
    f = np.zeros(q.size)
    np.add.at(f, vals.dofs, vals.force)

    def energy(x):
        qq = q.copy()
        qq[dofs] = x
        return term.evaluate(qq, order=0).energy.sum()

    assert_close(f[dofs], fd_gradient(energy, q[dofs]), rtol=1e-5, atol_frac=1e-6, what="force")
    K = np.zeros((q.size, q.size))
    np.add.at(K, (vals.dofs[:, :, None], vals.dofs[:, None, :]), vals.tangent)

    def force(x):
        qq = q.copy()
        qq[dofs] = x
        v = term.evaluate(qq, order=1)
        out = np.zeros(q.size)
        np.add.at(out, v.dofs, v.force)
        return out[dofs]

    fd = np.stack([(force(q[dofs] + h) - force(q[dofs] - h)) / 2e-6 for h in 1e-6 * np.eye(12)])
    assert_close(K[np.ix_(dofs, dofs)], fd.T, rtol=1e-4, atol_frac=1e-5, what="tangent")
    assert math.isfinite(float(vals.energy.sum()))
