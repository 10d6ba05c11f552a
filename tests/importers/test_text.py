"""Encodings, separators, decimal marks and tables of exported text."""

from __future__ import annotations

import math

import pytest

from bipanto.importers.channels import pick
from bipanto.importers.text import decode, sniff, tables, to_number
from bipanto.importers.units import parse_unit, split_name_unit


@pytest.mark.parametrize(
    ("data", "enc", "text"),
    [
        ("Obciążenie;Przemieszczenie".encode("cp1250"), "cp1250", "Obciążenie;Przemieszczenie"),
        ("Prüfzeit;Standardkraft;µm".encode("latin-1"), "latin-1", "Prüfzeit;Standardkraft;µm"),
        (b"\xef\xbb\xbfCrosshead \tLoad", "utf-8-sig", "Crosshead \tLoad"),
        ("Proprietà".encode(), "utf-8", "Proprietà"),
        ("Zeit\tKraft".encode("utf-16"), "utf-16", "Zeit\tKraft"),
    ],
)
def test_decode(data, enc, text):
    assert decode(data, "f") == (text, enc)


@pytest.mark.parametrize(
    ("cell", "decimal", "value"),
    [
        ("1,234.5", ".", 1234.5),
        ("1.234,5", ",", 1234.5),
        ("1,5E-03", ",", 1.5e-3),
        ("-2,000000E+01", ",", -20.0),
        ("0.0863599707372487", ".", 0.0863599707372487),
        ("-5.38021004103939E-06", ".", -5.38021004103939e-06),
        ("12,5", ".", None),  # a comma is no decimal mark in a comma-decimal-free file
        ("abc", ".", None),
    ],
)
def test_to_number(cell, decimal, value):
    got = to_number(cell, decimal)
    assert got == value if value is not None else got is None


@pytest.mark.parametrize("cell", ["-----", "", "n/a"])
def test_missing_markers_are_nan(cell):
    assert math.isnan(to_number(cell, "."))


def test_sniff_semicolon_decimal_comma():
    lines = ["a;b", "s;N", "0,1;2,5", "0,2;3,5E-01"]
    assert sniff(lines) == (";", ",")
    assert sniff(["a,b", "1.5,2", "2.5,3"]) == (",", ".")


def test_table_names_units_and_repeats():
    lines = ["Key: v", "", "Time\tLoad", "s\tkN", "0\t1", "1\t2", "Time\tLoad", "s\tkN", "2\t3"]
    (t,) = tables(lines, "\t", ".")
    assert t.names == ["Time", "Load"] and t.units == ["s", "kN"]
    assert t.data.tolist() == [[0, 1], [1, 2], [2, 3]] and t.repeats == 1
    assert t.lines.tolist() == [5, 6, 9] and t.preamble == ["Key: v"]


def test_units_and_names():
    assert parse_unit("(kN)") == ("force", 1e3)
    assert parse_unit("[min]") == ("time", 60.0)
    assert parse_unit("mm/mm") == ("other", 1.0)
    assert parse_unit("Crosshead") is None
    assert split_name_unit("Standardkraft [N]") == ("Standardkraft", "N")
    assert split_name_unit("Zeit in s") == ("Zeit", "s")


def test_channel_pick_prefers_crosshead_and_skips_strain():
    names = ["Time", "Strain 1", "Tensile displacement", "Displacement", "Load at Maximum", "Force"]
    units = ["(s)", "(mm/mm)", "(mm)", "(mm)", "(N)", "(kN)"]
    assert pick(names, units) == {"time": 0, "displacement": 3, "force": 5}
