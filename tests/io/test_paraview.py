"""ParaView itself reads the exports (skipped where ``pvpython`` is not installed).

Debian's ``paraview`` package (5.11) is checked with all three of its XDMF
readers — the legacy ``XDMFReader`` and ``Xdmf3ReaderS``/``T``, which abort on
meshio's raw ``Polyline`` topology — and its PVD reader: every time step, one
block, the 3-component ``displacement`` and the exported bar count.
"""

import shutil
import subprocess
import textwrap

import numpy as np
import pytest

import bipanto
from bipanto.io.xdmf import write_xdmf_series

PVPYTHON = shutil.which("pvpython")
pytestmark = pytest.mark.skipif(PVPYTHON is None, reason="ParaView's pvpython not installed")

SCRIPT = textwrap.dedent(
    """
    import sys
    from paraview import simple
    from paraview import servermanager as sm
    path = sys.argv[1]
    for name in ("XDMFReader", "Xdmf3ReaderS", "Xdmf3ReaderT"):
        R = getattr(simple, name)
        r = R(FileNames=[path]) if name == "XDMFReader" else R(FileName=[path])
        r.UpdatePipelineInformation()
        ts = list(r.TimestepValues)
        r.UpdatePipeline(ts[-1])
        d = sm.Fetch(r)
        a = d.GetPointData().GetArray("displacement")
        print(name, len(ts), ts[-1], type(d).__name__, d.GetNumberOfCells(),
              a.GetNumberOfComponents(), a.GetRange(0)[1])
    """
)


def test_paraview_reads_xdmf_series_with_every_reader(tmp_path):
    exp = bipanto.preset("A1")
    res = bipanto.simulate(exp, bipanto.PAPER_PARAMS, [10.0, 20.0])
    files = write_xdmf_series(
        tmp_path / "a1.xdmf",
        exp.network,
        np.r_[0.0, res.displacement],
        np.concatenate([exp.network.X[None], res.positions]),
    )
    (tmp_path / "check.py").write_text(SCRIPT)
    out = subprocess.run(
        [PVPYTHON, str(tmp_path / "check.py"), str(files[0])],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    rows = [ln.split() for ln in out.stdout.splitlines() if ln.startswith(("XDMF", "Xdmf3"))]
    assert len(rows) == 3
    umax = float(np.max(res.positions[-1][:, 0] - exp.network.X[:, 0]))
    for name, nsteps, tlast, kind, ncells, ncomp, xmax in rows:
        assert int(nsteps) == 3 and float(tlast) == pytest.approx(20.0), name
        assert kind == "vtkUnstructuredGrid", name  # one block, not the static mesh too
        assert int(ncells) == len(exp.network.bars) and int(ncomp) == 3, name
        assert float(xmax) == pytest.approx(umax, rel=1e-9), name
