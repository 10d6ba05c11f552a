"""Long work loses nothing, and the same inputs give the same results.

Every command runs in a fresh interpreter (the console entry point) on the small
valid data set of :mod:`.conftest`:

* Determinism: two uninterrupted runs of ``fit``, ``loss-surface``, ``multistart``
  and ``bootstrap`` give identical JSON apart from the wall-time keys (``wall_s``,
  at any depth), which are removed before comparing; ``loss_surface.json`` holds
  no wall time and is compared byte for byte. Synthetic data generation
  (``synthesize`` + ``DataSet.save``) writes byte-identical files.
* Resume: a run killed with SIGKILL in mid-sweep and rerun with the same command
  reaches the JSON of the uninterrupted run (again apart from ``wall_s``).
* Atomic outputs: a write killed half way leaves the old file (or none), never a
  partial one; a killed ``--restart`` sweep leaves the previous result intact.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

psutil = pytest.importorskip("psutil")

BIPANTO = [sys.executable, "-c", "import sys; from bipanto.cli import main; sys.exit(main())"]
ENV = {**os.environ, "PYTHONHASHSEED": "0"}
COMMANDS = {
    "fit": (["fit"], "fit.json"),
    "loss-surface": (["loss-surface", "--params", "12,18,30", "--n", "8"], "loss_surface.json"),
    "multistart": (["multistart", "--n", "6", "--seed", "3", "--workers", "2"], "multistart.json"),
    "bootstrap": (
        ["bootstrap", "--n", "6", "--seed", "1", "--params", "12,18,30"],
        "bootstrap.json",
    ),
}
CHECKPOINTS = {
    "loss-surface": "loss_surface.checkpoint.jsonl",
    "multistart": "multistart.checkpoint.jsonl",
    "bootstrap": "bootstrap.checkpoint.jsonl",
}

pytestmark = pytest.mark.slow


def _cmd(name: str, data: Path, out: Path) -> list[str]:
    args, _ = COMMANDS[name]
    return [*BIPANTO, args[0], str(data), *args[1:], "--out", str(out), "--quiet"]


def _run(name: str, data: Path, out: Path) -> dict:
    p = subprocess.run(_cmd(name, data, out), capture_output=True, text=True, env=ENV, timeout=300)
    assert p.returncode == 0, p.stderr
    return _load(out / COMMANDS[name][1])


def _load(path: Path) -> dict:
    return json.loads(path.read_text())


def no_wall(d):
    """``d`` without ``wall_s`` keys at any depth."""
    if isinstance(d, dict):
        return {k: no_wall(v) for k, v in d.items() if k != "wall_s"}
    if isinstance(d, list):
        return [no_wall(v) for v in d]
    return d


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    from .conftest import make_valid

    return make_valid().save(tmp_path_factory.mktemp("long") / "set")


@pytest.fixture(scope="module")
def reference(data: Path, tmp_path_factory) -> dict[str, tuple[Path, Path]]:
    """Two uninterrupted fresh-process runs of every command: name -> (out 1, out 2)."""
    root = tmp_path_factory.mktemp("reference")
    out = {}
    for name in COMMANDS:
        a, b = root / f"{name}-1", root / f"{name}-2"
        _run(name, data, a)
        _run(name, data, b)
        out[name] = (a, b)
    return out


@pytest.mark.parametrize("name", list(COMMANDS))
def test_two_fresh_runs_give_the_same_json(reference, name: str) -> None:
    """Identical JSON apart from the ``wall_s`` keys (removed before comparing)."""
    a, b = (o / COMMANDS[name][1] for o in reference[name])
    assert no_wall(_load(a)) == no_wall(_load(b))
    if name == "loss-surface":
        assert a.read_bytes() == b.read_bytes()
        assert (a.parent / "loss_surface.csv").read_bytes() == (
            b.parent / "loss_surface.csv"
        ).read_bytes()


def test_synthetic_data_generation_is_byte_identical(tmp_path: Path) -> None:
    code = (
        "import sys; from bipanto.experiments.recordings import DataSet; "
        "from bipanto.synthetic import synthesize; "
        "DataSet((synthesize('P', 'point', 2, 2, {'k_e': 12, 'k_r1': 18, 'k_r2': 30}, 10.0, "
        "n_samples=60, noise_N=0.03, shape_displacements=[5, 10], shape_noise_mm=0.02, "
        "seed=11),)).save(sys.argv[1])"
    )
    for k in (1, 2):
        subprocess.run(
            [sys.executable, "-c", code, str(tmp_path / f"s{k}")], check=True, env=ENV, timeout=120
        )
    files = sorted(p.relative_to(tmp_path / "s1") for p in (tmp_path / "s1").rglob("*.*"))
    assert [str(f) for f in files] == ["P/experiment.toml", "P/force.csv", "P/shapes.csv"]
    for f in files:
        assert (tmp_path / "s1" / f).read_bytes() == (tmp_path / "s2" / f).read_bytes(), f


def _lines(path: Path) -> int:
    try:
        return len(path.read_text().splitlines()) - 1
    except FileNotFoundError:
        return 0


def _kill_when(cmd: list[str], ready, timeout: float = 120.0) -> None:
    """Start ``cmd``, SIGKILL it (and then its orphaned workers, by pid) once ``ready()``."""
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ENV)
    deadline = time.monotonic() + timeout
    while not ready() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    assert proc.poll() is None, "the run finished before it could be killed"
    children = psutil.Process(proc.pid).children(recursive=True)
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    for c in children:  # worker processes started by this run
        try:
            c.kill()
        except psutil.NoSuchProcess:
            pass


@pytest.mark.parametrize("name", list(CHECKPOINTS))
def test_sigkill_mid_run_then_rerun_reaches_the_uninterrupted_result(
    data: Path, reference, tmp_path: Path, name: str
) -> None:
    out = tmp_path / "out"
    cp = out / CHECKPOINTS[name]
    need = 8 if name == "loss-surface" else 2  # evaluations / finished fits
    _kill_when(_cmd(name, data, out), lambda: _lines(cp) >= need)
    done = _lines(cp)
    assert need <= done and not (out / COMMANDS[name][1]).exists()
    for line in cp.read_text().splitlines():
        json.loads(line)  # the checkpoint is never torn
    resumed = _run(name, data, out)
    ref = _load(reference[name][0] / COMMANDS[name][1])
    assert no_wall(resumed) == no_wall(ref)


def test_killed_restart_leaves_the_previous_result_intact(
    data: Path, reference, tmp_path: Path
) -> None:
    """``--restart`` recomputes from scratch; killed half way, the old JSON, CSV and PNG
    are untouched, and the same command without ``--restart`` then completes."""
    import shutil

    out = Path(shutil.copytree(reference["bootstrap"][0], tmp_path / "out"))
    old = {p.name: p.read_bytes() for p in out.iterdir() if p.suffix in (".json", ".csv", ".png")}
    cp = out / CHECKPOINTS["bootstrap"]
    start = cp.stat().st_mtime_ns
    _kill_when(
        [*_cmd("bootstrap", data, out), "--restart"],
        lambda: cp.stat().st_mtime_ns != start and _lines(cp) >= 1,
    )
    for name, content in old.items():
        assert (out / name).read_bytes() == content, name
    assert no_wall(_run("bootstrap", data, out)) == no_wall(json.loads(old["bootstrap.json"]))


WRITER = """
import sys, time
from bipanto.io.atomic import atomic_open, write_text
path = sys.argv[1]
if sys.argv[2] == "old":
    write_text(path, "old content\\n")
with atomic_open(path) as fh:
    fh.write("new content, first half ")
    fh.flush()
    print("writing", flush=True)
    time.sleep(60)
    fh.write("second half\\n")
"""


@pytest.mark.parametrize("before", ["old", "none"])
def test_a_write_killed_half_way_leaves_the_old_file_or_none(tmp_path: Path, before: str) -> None:
    target = tmp_path / "result.json"
    proc = subprocess.Popen(
        [sys.executable, "-c", WRITER, str(target), before],
        stdout=subprocess.PIPE,
        text=True,
        env=ENV,
    )
    assert proc.stdout.readline().strip() == "writing"
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    proc.stdout.close()
    if before == "old":
        assert target.read_text() == "old content\n"
    else:
        assert not target.exists()
    # the torn data sit in a hidden temporary file beside it, never under the target name
    tmp = [p for p in tmp_path.iterdir() if p != target]
    assert len(tmp) == 1 and tmp[0].name.startswith(".result.") and ".tmp" in tmp[0].name
    assert tmp[0].read_text() == "new content, first half "
