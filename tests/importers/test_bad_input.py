"""Bad input: one clear line naming the file and what to give."""

from __future__ import annotations

import numpy as np
import pytest

from bipanto.cli import main
from bipanto.importers import ImportFormatError, read_dic, read_machine

from . import fixtures as fx


def _one_line(err) -> str:
    msg = str(err.value)
    assert "\n" not in msg
    return msg


def test_unrecognised_file_names_first_lines_and_layouts(tmp_path):
    p = tmp_path / "notes.txt"
    p.write_text("Dear colleague,\nthe test ran fine.\nRegards\n")
    with pytest.raises(ImportFormatError) as err:
        read_machine(p)
    msg = _one_line(err)
    assert str(p) in msg and "'Dear colleague,'" in msg
    for layout in ("Instron Bluehill", "ZwickRoell testXpert", "MTS 793", "MTS TestSuite"):
        assert layout in msg


def test_unrecognised_dic_file(tmp_path):
    p = tmp_path / "frame_001.txt"
    p.write_text("x y\n1 2\n")
    with pytest.raises(ImportFormatError) as err:
        read_dic(p)
    msg = _one_line(err)
    assert str(p) in msg and "DICe" in msg and "VIC" in msg and "ARAMIS" in msg


def test_binary_file(tmp_path):
    p = tmp_path / "raw.dat"
    p.write_bytes(b"\x00\x01\x02" * 100)
    with pytest.raises(ImportFormatError, match="binary"):
        read_machine(p)


def test_units_row_contradicting_magnitudes(tmp_path):
    # the crosshead labelled m while the values are mm: 3 m of travel
    p = tmp_path / "run.txt"
    p.write_bytes(fx.mts_testsuite().replace(b"\nmm\tN\tsec", b"\nm\tN\tsec"))
    with pytest.raises(ImportFormatError) as err:
        read_machine(p)
    msg = _one_line(err)
    assert "'Crosshead'" in msg and "labelled m" in msg and "--columns" in msg


def test_force_unit_contradicting_stated_maximum(tmp_path):
    # the curve's load labelled kN while the preamble states the maximum in N
    p = tmp_path / "Specimen_RawData_1.csv"
    p.write_bytes(fx.bluehill2().replace(b"(sec),(mm),(N)", b"(sec),(mm),(kN)"))
    with pytest.raises(ImportFormatError, match="Maximum Load.*--columns force="):
        read_machine(p)


def test_time_unit_contradicting_rate(tmp_path):
    p = tmp_path / "run.txt"
    p.write_bytes(fx.mts_testsuite().replace(b"\nmm\tN\tsec", b"\nmm\tN\tms"))
    with pytest.raises(ImportFormatError, match="crosshead rate .* --columns"):
        read_machine(p)


def test_time_going_backwards_names_line(tmp_path):
    text = fx.mts_testsuite().decode("utf-8-sig").split("\r\n")
    k = 20  # swap the time of two rows
    a, b = text[k].split("\t"), text[k + 1].split("\t")
    a[2], b[2] = b[2], a[2]
    text[k], text[k + 1] = "\t".join(a), "\t".join(b)
    p = tmp_path / "run.txt"
    p.write_bytes("\r\n".join(text).encode("utf-8"))
    with pytest.raises(ImportFormatError) as err:
        read_machine(p)
    msg = _one_line(err)
    assert f"line {k + 2}: time goes backwards" in msg and "--columns" in msg


def test_bad_column_map(tmp_path):
    p = tmp_path / "log.csv"
    p.write_bytes(fx.generic())
    with pytest.raises(ImportFormatError, match="no such column"):
        read_machine(p, "time=zeit_ms:ms,displacement=stroke,force=3:kN")
    with pytest.raises(ImportFormatError, match="role=column"):
        read_machine(p, "speed=2")
    with pytest.raises(ImportFormatError, match="no unit"):
        read_machine(p, "time=1,displacement=2,force=3")


def _cli(tmp_path, capsys, *extra):
    machine = tmp_path / "run.txt"
    machine.write_bytes(fx.mts_testsuite())
    code = main(["import", "--machine", str(machine), "--specimen", "rows=9,columns=9",
                 "--test", "extension", "--out", str(tmp_path / "set" / "A1"), *extra])  # fmt: skip
    return code, capsys.readouterr()


def test_cli_machine_only_writes_a_loadable_recording(tmp_path, capsys):
    from bipanto.experiments import load_dataset

    code, out = _cli(tmp_path, capsys)
    assert code == 0
    assert "MTS TestSuite/TestWorks" in out.out and "displacement = 'Crosshead' [mm]" in out.out
    rec = load_dataset(tmp_path / "set")["A1"]
    assert np.allclose(rec.displacement, fx.U - fx.U[0])
    assert rec.provenance["synthetic"] is False and len(rec.provenance["machine_sha256"]) == 64
    toml = (tmp_path / "set" / "A1" / "experiment.toml").read_text()
    assert "[provenance]" in toml and "synthetic = false" in toml


def test_cli_dic_without_frame_times_names_frame_interval(tmp_path, capsys):
    from . import _render as R

    net_V = np.array([[17.0 * j, 17.0 * i] for i in range(10) for j in range(10)])
    R.write_dice(tmp_path / "dic", net_V, [net_V, net_V * [1.01, 1]], [])
    code, out = _cli(tmp_path, capsys, "--dic", str(tmp_path / "dic"))
    assert code == 2
    err = out.err.strip()
    assert "\n" not in err and "--frame-interval" in err and "DICe_solution_000.txt" in err


def test_cli_bad_specimen(tmp_path, capsys):
    code, out = _cli(tmp_path, capsys, "--specimen", "rows=9")
    assert code == 2 and "rows=N,columns=M" in out.err
