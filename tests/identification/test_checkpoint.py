"""Checkpoint/resume: cached evaluations are replayed bit for bit."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bipanto.experiments.recordings import load_dataset
from bipanto.identification import FitResult, fit
from bipanto.identification.checkpoint import CheckpointMismatch

from ._data import with_noise


def test_rerun_replays_everything_and_gives_the_same_result(tiny, tmp_path: Path) -> None:
    cp = tmp_path / "cp.jsonl"
    a = fit(tiny, "least-squares", checkpoint=cp)
    lines = cp.read_text().splitlines()
    assert json.loads(lines[0])["format"] == "bipanto-checkpoint/1"
    assert len(lines) - 1 == a.evaluations - a.replayed  # one line per computed evaluation
    b = fit(tiny, "least-squares", checkpoint=cp)
    assert b.params == a.params and b.cost == a.cost  # bitwise
    assert b.solves == 0 and b.replayed == b.evaluations == a.evaluations


def test_checkpoint_of_another_problem_is_refused(tiny, tmp_path: Path) -> None:
    cp = tmp_path / "cp.jsonl"
    fit(tiny, "least-squares", checkpoint=cp, max_evaluations=2)
    other = with_noise(tiny, 0.025, 0.0, seed=1)
    with pytest.raises(CheckpointMismatch, match="different fit.*data"):
        fit(other, "least-squares", checkpoint=cp)
    r = fit(other, "least-squares", checkpoint=cp, restart=True, max_evaluations=2)
    assert r.solves > 0  # nothing reused from the other problem
    again = fit(other, "least-squares", checkpoint=cp, max_evaluations=2)  # now it resumes
    assert again.solves == 0 and again.params == r.params


def _lines(path: Path) -> int:
    try:
        return len(path.read_text().splitlines()) - 1
    except FileNotFoundError:
        return 0


@pytest.mark.slow
def test_sigkill_mid_fit_then_rerun_reaches_the_same_result(tiny_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    cmd = [
        sys.executable,
        "-m",
        "bipanto.cli",
        "fit",
        str(tiny_dir),
        "--method",
        "nelder-mead",
        "--max-evaluations",
        "60",
        "--out",
        str(out),
        "--quiet",
    ]
    env = {**os.environ, "PYTHONHASHSEED": "0"}
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    cp = out / "checkpoint.jsonl"
    deadline = time.monotonic() + 120
    while _lines(cp) < 20 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert proc.poll() is None, "the fit finished before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    done_before = _lines(cp)
    assert 20 <= done_before < 60 and not (out / "fit.json").exists()
    rerun = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert rerun.returncode in (0, 1), rerun.stderr  # 1: budget of 60 reached, not converged
    resumed = json.loads((out / "fit.json").read_text())
    # reference: the same fit uninterrupted, in this process, on the same files
    ref = fit(load_dataset(tiny_dir), "nelder-mead", max_evaluations=60)
    assert (
        FitResult.from_dict(resumed).params == ref.params
    )  # bitwise equal (JSON floats round-trip)
    assert resumed["evaluations"] == ref.evaluations
    assert resumed["replayed"] >= done_before
    assert resumed["solves"] < ref.solves


@pytest.mark.slow
def test_sigterm_stops_cleanly_and_keeps_the_checkpoint(tiny_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    cmd = [
        sys.executable,
        "-m",
        "bipanto.cli",
        "fit",
        str(tiny_dir),
        "--method",
        "nelder-mead",
        "--max-evaluations",
        "60",
        "--out",
        str(out),
        "--quiet",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    cp = out / "checkpoint.jsonl"
    deadline = time.monotonic() + 120
    while _lines(cp) < 5 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert proc.poll() is None
    proc.send_signal(signal.SIGTERM)
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == 130, err
    assert "interrupted" in err and "rerun the same command to resume" in err
    assert _lines(cp) >= 5 and not list(out.glob(".*tmp*"))  # no torn temporary files
