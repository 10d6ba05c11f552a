"""Machine exports: genuine excerpts and byte-for-byte rebuilt layouts."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bipanto.importers import ImportFormatError, read_machine

from . import fixtures as fx

LAB = Path(__file__).resolve().parents[1] / "data" / "lab"


def _write(tmp_path, data: bytes, name: str = "export.txt") -> Path:
    p = tmp_path / name
    p.write_bytes(data)
    return p


def _exact(r, force_tol=1e-4):
    """The converted record is the fixtures' curve u = RATE t, F = STIFF u + 0.01."""
    assert np.allclose(r.time, fx.T, atol=1e-4)
    assert np.allclose(r.displacement, fx.U, atol=1e-4)
    assert np.allclose(r.force, fx.F, atol=force_tol)


def test_genuine_bluehill_results_table_kn_empty_first_column():
    # javierlinero/gradient-optimized-joints (MIT): a results table precedes the curve,
    # the curve's names row starts with "1", its cells with an empty quoted column, force kN
    r = read_machine(LAB / "bluehill" / "firstsample_1.csv")
    assert r.layout == "Instron Bluehill"
    assert r.columns["force"] == ("Force", "kN")
    assert r.columns["displacement"][0] == "Displacement"
    assert r.displacement.size == 50
    # first curve rows of the file: "0.0000","0.0000","0.0005" and "0.0200","0.0004","0.0005"
    assert r.time[:2].tolist() == [0.0, 0.02]
    assert r.displacement[1] == pytest.approx(0.0004)
    assert r.force[0] == pytest.approx(0.5)  # 0.0005 kN
    assert r.separator == "," and r.encoding == "utf-8"


@pytest.mark.parametrize("sep", ["\t", ","])
def test_mts_testsuite(tmp_path, sep):
    r = read_machine(_write(tmp_path, fx.mts_testsuite(sep=sep)))
    assert r.layout == "MTS TestSuite/TestWorks"
    assert r.encoding == "utf-8-sig" and r.separator == sep
    assert r.columns == {"time": ("Time", "sec"), "displacement": ("Crosshead", "mm"),
                         "force": ("Load", "N")}  # fmt: skip
    _exact(r)


def test_mts_testsuite_decimal_comma(tmp_path):
    r = read_machine(_write(tmp_path, fx.mts_testsuite(decimal=",")))
    assert r.decimal == ","
    _exact(r)


def test_mts_793_header_repeated(tmp_path):
    r = read_machine(_write(tmp_path, fx.mts_793(), "specimen.dat"))
    assert r.layout.startswith("MTS 793")
    assert r.displacement.size == 2500  # 3 headers (0, 1024, 2048) are not data
    assert any("repeated 2 times" in n for n in r.notes)
    assert np.all(np.diff(r.time) > 0)
    # kN -> N: F = STIFF * RATE * t
    assert np.allclose(r.force, fx.STIFF * fx.RATE * r.time, atol=1e-5)


def test_bluehill2(tmp_path):
    r = read_machine(_write(tmp_path, fx.bluehill2(), "Specimen_RawData_1.csv"))
    assert r.layout == "Instron Bluehill"
    assert r.columns["displacement"] == ("Extension", "mm")
    _exact(r, force_tol=0.01)


@pytest.mark.parametrize(("unit", "thousands"), [("N", False), ("kN", False), ("N", True)])
def test_bluehill3_sections_quoted_missing(tmp_path, unit, thousands):
    # thousands=True writes the force in mN-scaled values with "1,234.56" separators: the
    # reader must strip them; values in N are STIFF*u*1000 then
    r = read_machine(_write(tmp_path, fx.bluehill3(unit, thousands)))
    assert r.layout == "Instron Bluehill"
    want = fx.F * (1000 if thousands else 1)
    assert np.allclose(r.force, want, rtol=1e-5, atol=1e-3)
    assert np.allclose(r.displacement, fx.U, atol=1e-5)


def test_bluehill_polish_cp1250(tmp_path):
    r = read_machine(_write(tmp_path, fx.bluehill_polish()))
    assert r.encoding == "cp1250" and r.separator == ";" and r.decimal == ","
    assert r.columns["force"] == ("Obciążenie", "N")
    assert r.columns["displacement"] == ("Przemieszczenie", "mm")
    assert r.columns["time"] == ("Godzina", "s")
    _exact(r)


LOCALISED = [
    ("it", ("Tempo", "Corsa traversa", "Carico")),
    ("de", ("Zeit", "Traversenweg", "Kraft")),
]


@pytest.mark.parametrize(("lang", "names"), LOCALISED)
def test_bluehill_italian_german(tmp_path, lang, names):
    r = read_machine(_write(tmp_path, fx.bluehill_localised(lang)))
    assert r.layout == "Instron Bluehill" and r.encoding == "latin-1"
    assert tuple(r.columns[k][0] for k in ("time", "displacement", "force")) == names
    _exact(r)


@pytest.mark.parametrize("brackets", [False, True])
def test_testxpert(tmp_path, brackets):
    r = read_machine(_write(tmp_path, fx.testxpert(brackets), "probe.TRA"))
    assert r.layout == "ZwickRoell testXpert"
    assert r.encoding == "latin-1" and r.decimal == ","
    assert r.columns["time"][0] == "Prüfzeit"
    assert r.columns["displacement"][0] == "Traversenweg absolut"  # not the strain channel
    _exact(r)


def test_generic_needs_and_uses_column_map(tmp_path):
    p = _write(tmp_path, fx.generic(), "log.csv")
    with pytest.raises(ImportFormatError, match="--columns"):
        read_machine(p)
    r = read_machine(p, "time=zeit_ms:ms,displacement=weg:mm,force=3:kN")
    assert r.layout.startswith("generic")
    _exact(r)


def test_layout_from_content_not_name(tmp_path):
    # a testXpert export named like an Instron one, an MTS one named .csv
    a = read_machine(_write(tmp_path, fx.testxpert(), "Specimen_RawData_1.csv"))
    b = read_machine(_write(tmp_path, fx.mts_testsuite(), "probe.TRA"))
    assert a.layout == "ZwickRoell testXpert" and b.layout == "MTS TestSuite/TestWorks"


def test_missing_value_in_a_used_column_is_skipped(tmp_path):
    data = fx.bluehill3().decode().split("\r\n")
    cells = data[20].split(",")
    cells[2] = '"-----"'  # the load of one sample
    data[20] = ",".join(cells)
    r = read_machine(_write(tmp_path, "\r\n".join(data).encode()))
    assert r.displacement.size == fx.N - 1
    assert "1 rows with missing values skipped" in r.notes
    assert 21 not in r.lines.tolist()  # the file line of the skipped sample
