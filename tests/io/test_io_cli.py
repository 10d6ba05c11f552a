"""``bipanto export`` and ``bipanto simulate --export``."""

from __future__ import annotations

import numpy as np
import pytest

from bipanto.cli import main

pytest.importorskip("meshio")


def test_export_xdmf_with_reference(tmp_path, capsys):
    assert (
        main(
            [
                "export",
                "A1",
                "--max-displacement",
                "25",
                "--steps",
                "5",
                "--out",
                str(tmp_path),
                "--reference",
            ]
        )
        == 0
    )
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["A1.h5", "A1.xdmf", "A1_hinges.h5", "A1_hinges.xdmf", "A1_reference.vtu"]
    from bipanto.io.xdmf import read_xdmf_series

    t, pts, cells, steps = read_xdmf_series(tmp_path / "A1.xdmf")
    np.testing.assert_allclose(t, [0, 5, 10, 15, 20, 25])
    assert len(pts) == 829 and len(cells[0].data) == 1296
    assert "wrote" in capsys.readouterr().out


def test_export_vtu_series(tmp_path):
    assert (
        main(
            [
                "export",
                "b1",
                "--steps",
                "2",
                "--max-displacement",
                "10",
                "--format",
                "vtu",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    assert (tmp_path / "B1.pvd").exists()
    assert sorted(p.name for p in tmp_path.glob("B1_*.vtu")) == [
        "B1_0000.vtu",
        "B1_0001.vtu",
        "B1_0002.vtu",
    ]


def test_simulate_export(tmp_path):
    assert (
        main(
            [
                "simulate",
                "A1",
                "--steps",
                "2",
                "--max-displacement",
                "10",
                "--no-plot",
                "--quiet",
                "--export",
                "xdmf",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    assert (tmp_path / "A1.xdmf").exists() and (tmp_path / "A1.h5").exists()
    assert (tmp_path / "force.csv").exists()


@pytest.mark.parametrize(
    "argv,msg",
    [
        (["export", "Z1"], "unknown experiment"),
        (["export", "A1", "--format", "stl"], "invalid choice"),
        (["simulate", "A1", "--export", "obj"], "invalid choice"),
    ],
)
def test_user_errors_are_one_line_exit_2(argv, msg, tmp_path, capsys):
    assert main([*argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert msg in err and "\n" not in err
    assert not (tmp_path / "o").exists()


def test_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("")
    assert main(["export", "A1", "--out", str(f)]) == 2
    assert "not a directory" in capsys.readouterr().err
