"""The numbers and tables quoted on the docs pages are what the code does.

The pages ``docs/model.rst``, ``docs/geometry.rst`` and ``docs/recordings.rst``
quote counts, presets and file examples; these tests read them from the pages
and compare with the code, so the pages cannot drift from it.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

import bipanto
from bipanto.experiments import build
from bipanto.experiments.presets import PRESETS
from bipanto.experiments.recordings import RecordingError, load_recording
from bipanto.lattice import bipantographic

DOCS = Path(__file__).resolve().parents[2] / "docs"


def page(name: str) -> str:
    return (DOCS / name).read_text(encoding="utf-8")


def test_geometry_counts_table():
    """Rows ``N × M  nodes dofs bars pins bends-in-cells bends-across`` of the table."""
    rows = re.findall(
        r"^(\d+) × (\d+)\s+(\d+)\s+(\d+)\s+(\d+)\s+(\d+)\s+(\d+)\s+(\d+)\s*$",
        page("geometry.rst"),
        re.M,
    )
    assert len(rows) == 2
    for row in rows:
        N, M, nodes, dofs, bars, pins, bend_cell, bend_vertex = map(int, row)
        net = bipantographic(N, M)
        fam = list(net.hinge_family)
        assert (net.n_nodes, net.n_dof, len(net.bars)) == (nodes, dofs, bars)
        assert (fam.count("pin"), fam.count("bend_cell"), fam.count("bend_vertex")) == (
            pins,
            bend_cell,
            bend_vertex,
        )
        # the formulas quoted beside the table
        assert dofs == 2 * ((N + 1) * (M + 1) + 9 * N * M)
        assert (bars, pins, bend_cell, bend_vertex) == (
            16 * N * M,
            8 * N * M,
            4 * N * M,
            4 * (N - 1) * (M - 1),
        )


def test_geometry_rest_length_and_fibre_directions():
    """l0 = ε/(2 cos β) = ε/√3, "6.94 mm for the paper's cells"; fibres at 15/75/105/165°."""
    text = page("geometry.rst")
    assert "6.94 mm" in text and "15°, 75°, 105° and 165°" in text
    net = bipantographic(2, 3)
    eps = 17.0 / math.sqrt(2.0)
    np.testing.assert_allclose(net.l0, eps / math.sqrt(3.0), rtol=1e-12)
    assert round(eps / math.sqrt(3.0), 2) == 6.94
    d = net.X[net.bars[:, 1]] - net.X[net.bars[:, 0]]
    ang = np.degrees(np.mod(np.arctan2(d[:, 1], d[:, 0]), np.pi))
    np.testing.assert_allclose(np.unique(np.round(ang, 6)), [15.0, 75.0, 105.0, 165.0])


def test_four_zero_energy_modes_and_clamps_remove_them():
    """geometry.rst / model.rst: the free sheet's reference tangent has exactly four zero
    eigenvalues (three rigid motions, one mechanism); every load case's reduced tangent
    is positive definite there."""
    net = bipantographic(2, 3)
    model = bipanto.SpringModel(net, bipanto.PAPER_PARAMS)
    _, _, K = model.evaluate(net.q0)
    w = np.linalg.eigvalsh(K.toarray())
    assert int(np.sum(np.abs(w) < 1e-9 * w.max())) == 4
    for kind in ("extension", "shear", "point"):
        for reinforced in (False, True):
            exp = build("x", kind, 2, 3, reinforced=reinforced)
            red = exp.reduction()
            z0 = red.z0()
            _, _, K = model.evaluate(red.q(z0, 0.0))
            J = red.J(z0).toarray()
            assert np.linalg.eigvalsh(J.T @ K.toarray() @ J).min() > 0, (kind, reinforced)


def test_model_preset_table():
    """The five rows of the presets table on model.rst are bipanto's presets."""
    kinds = {"bias extension": "extension", "shear": "shear", "point force": "point"}
    rows = re.findall(
        r"^(A1|A2|A3|B1|B2)\s+(bias extension|shear|point force)\s+(\d+) × (\d+).*?(yes|no)\s*$",
        page("model.rst"),
        re.M,
    )
    assert sorted(r[0] for r in rows) == sorted(PRESETS)
    for name, kind, N, M, reinforced in rows:
        assert PRESETS[name] == (kinds[kind], int(N), int(M), reinforced == "yes")


def test_model_units_and_paper_values():
    text = page("model.rst")
    assert "``k_e = 15.03`` N/mm, ``k_r1 = 14.53`` and\n``k_r2 = 22.10`` N·mm/rad" in text
    assert bipanto.PAPER_PARAMS == {"k_e": 15.03, "k_r1": 14.53, "k_r2": 22.10}


def _toml_example() -> str:
    m = re.search(r"\.\. code-block:: toml\n\n((?:   .*\n|\n)+)", page("recordings.rst"))
    assert m, "recordings.rst has no TOML example"
    return "\n".join(line[3:] for line in m.group(1).splitlines()) + "\n"


def test_recordings_example_is_valid_and_uses_only_known_keys(tmp_path):
    """The experiment.toml on recordings.rst loads, and every key in it is a known key
    (unknown keys would land in ``Recording.extra``)."""
    d = tmp_path / "A3"
    d.mkdir()
    (d / "experiment.toml").write_text(_toml_example(), encoding="utf-8")
    (d / "force.csv").write_text("displacement_mm,force_N\n0,0.03\n0.29,0.06\n1.0,0.2\n")
    rec = load_recording(d)
    assert rec.extra == {}
    assert (rec.name, rec.kind, rec.rows, rec.columns) == ("A3", "point", 9, 9)
    assert rec.pivot_mm == (-5.1, -4.35) and rec.load_vertex == (9, 9)
    assert rec.provenance["synthetic"] is True


def test_recordings_key_table_lists_every_key_of_the_example():
    table_keys = set(re.findall(r"^``([\w.]+)``\s+(?:yes|no)\s", page("recordings.rst"), re.M))
    example = _toml_example()
    keys, table = set(), ""
    for line in example.splitlines():
        if m := re.match(r"\[(\w+)\]", line):
            table = m.group(1)
            if table == "provenance":  # free-form: the table is the key
                keys.add(table)
        elif (m := re.match(r"(\w+) =", line)) and table != "provenance":
            keys.add(f"{table}.{m.group(1)}" if table else m.group(1))
    assert keys == table_keys


@pytest.mark.parametrize(
    "line, key",
    [
        ("rows = 9.0", "specimen.rows"),  # "Integers must be TOML integers"
        ("eps_mm = 0.012", "specimen.eps_mm"),  # "below 0.1 mm ... refused"
        ("beta_deg = 90.0", "specimen.beta_deg"),
    ],
)
def test_recordings_rules_quoted_on_the_page(tmp_path, line, key):
    name, _, _ = line.partition(" =")
    text = re.sub(rf"^{name} = .*$", line, _toml_example(), count=1, flags=re.M)
    d = tmp_path / "A3"
    d.mkdir()
    (d / "experiment.toml").write_text(text, encoding="utf-8")
    (d / "force.csv").write_text("displacement_mm,force_N\n0,0.03\n1.0,0.2\n")
    with pytest.raises(RecordingError) as err:
        load_recording(d)
    assert [p.key for p in err.value.problems] == [key]
