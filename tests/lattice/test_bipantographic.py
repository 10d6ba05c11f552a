"""The bi-pantographic sheet generator against the specification.

Everything expected here is rebuilt from ``docs/geometry.rst`` alone: cell
geometry (side ``a = √2 ε``, centre, side nodes offset by ``h = (ε/2) tan β`` to the
side given by the sign of the pin rest angle), the connectivity tables (bars, pins,
in-cell bends) and the rule for the fibre-bending springs across cells. Generated
nodes are matched to the expected positions, so the test does not depend on the
generator's global numbering of the non-vertex nodes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bipanto import PAPER_PARAMS, SpringModel, bipantographic
from bipanto.elements import turn_angle
from bipanto.lattice import NetworkError

EPS = 17.0 / math.sqrt(2.0)  # mm, spec Table 1
BETA = math.pi / 6.0

# connectivity tables copied from the spec ("Springs"), local node ids
SPEC_BARS = [(0, 5), (0, 6), (5, 4), (6, 4), (4, 7), (4, 8), (7, 1), (8, 1),
             (4, 9), (4, 10), (9, 2), (10, 2), (4, 11), (4, 12), (11, 3), (12, 3)]  # fmt: skip
SPEC_PINS = [(0, 6, 4), (0, 5, 4), (4, 7, 1), (4, 8, 1), (4, 9, 2), (4, 10, 2),
             (3, 12, 4), (3, 11, 4)]  # fmt: skip
SPEC_BENDS = [(5, 4, 9), (6, 4, 10), (12, 4, 8), (11, 4, 7)]

SIZES = [(9, 9), (7, 11), (1, 1), (2, 3), (3, 1)]


def spec_cell_positions(N: int, M: int, eps: float = EPS, beta: float = BETA) -> np.ndarray:
    """Expected positions ``(N, M, 13, 2)`` of the 13 local nodes of every cell.

    Spec: vertices at ``(j a, i a)``, centre at the cell middle; the side node ``s``
    of pin ``(p, s, q)`` with rest angle ``(-1)^l π/3`` sits at the midpoint of
    ``p → q`` offset by ``h`` to the *right* of ``p → q`` if the rest angle is
    positive (a left turn at ``s``), to the left otherwise.
    """
    a = math.sqrt(2.0) * eps
    h = 0.5 * eps * math.tan(beta)
    P = np.zeros((N, M, 13, 2))
    for i in range(N):
        for j in range(M):
            x0 = np.array([j * a, i * a])
            P[i, j, 0] = x0
            P[i, j, 1] = x0 + [a, 0]
            P[i, j, 2] = x0 + [a, a]
            P[i, j, 3] = x0 + [0, a]
            P[i, j, 4] = x0 + [a / 2, a / 2]
            for l, (p, s, q) in enumerate(SPEC_PINS):
                d = P[i, j, q] - P[i, j, p]
                t = d / np.linalg.norm(d)
                left = np.array([-t[1], t[0]])
                sign_right = 1.0 if (-1) ** l > 0 else -1.0
                P[i, j, s] = 0.5 * (P[i, j, p] + P[i, j, q]) - sign_right * h * left
    return P


def local_to_global(net, N: int, M: int, eps: float = EPS, beta: float = BETA) -> np.ndarray:
    """Global node id of each expected local node, ``(N, M, 13)``, by position."""
    P = spec_cell_positions(N, M, eps, beta).reshape(-1, 2)
    d = np.linalg.norm(net.X[None, :, :] - P[:, None, :], axis=2)
    ids = d.argmin(axis=1)
    assert d[np.arange(len(P)), ids].max() < 1e-9 * eps, "a spec node has no generated node"
    return ids.reshape(N, M, 13)


def as_set(rows) -> set[tuple[int, ...]]:
    return {tuple(int(v) for v in r) for r in rows}


def unordered(rows) -> set[tuple[int, ...]]:
    """Springs as undirected elements: (p, s, q) == (q, s, p); {a, b} == {b, a}."""
    out = set()
    for r in rows:
        r = tuple(int(v) for v in r)
        out.add(min(r, r[::-1]))
    return out


@pytest.fixture(scope="module", params=SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def sheet(request):
    N, M = request.param
    return N, M, bipantographic(N, M)


def test_dof_count_formula(sheet):
    """Spec: f = 2[(N+1)(M+1) + 9NM] generalised coordinates."""
    N, M, net = sheet
    assert net.n_dof == 2 * ((N + 1) * (M + 1) + 9 * N * M)
    assert net.n_nodes == (N + 1) * (M + 1) + 9 * N * M
    assert net.q0.shape == (net.n_dof,)


@pytest.mark.parametrize("N, M, expected", [(9, 9, 1658), (7, 11, 1578)])
def test_dof_count_paper(N, M, expected):
    """The numbers quoted in the spec for the paper's square and rectangular sheets."""
    assert bipantographic(N, M).n_dof == expected


def test_spring_counts_per_family(sheet):
    """Spec: 16 bars, 8 pins and 4 in-cell bends per cell; 4 bends per interior vertex."""
    N, M, net = sheet
    assert net.count("bar") == 16 * N * M
    assert net.count("pin") == 8 * N * M
    assert net.count("bend_cell") == 4 * N * M
    assert net.count("bend_vertex") == 4 * (N - 1) * (M - 1)
    assert len(net.bars) == 16 * N * M
    assert len(net.hinges) == (8 + 4) * N * M + 4 * (N - 1) * (M - 1)
    assert set(net.families()) == {"bar", "pin", "bend_cell"} | (
        {"bend_vertex"} if (N > 1 and M > 1) else set()
    )


def test_reference_state_is_stress_free(sheet):
    """Spec: the reference configuration has zero energy and zero internal force."""
    N, M, net = sheet
    model = SpringModel(net, PAPER_PARAMS)
    E, f, K = model.evaluate(net.q0)
    assert abs(E) < 1e-20
    # round-off only: forces are k·(strain ~ 1e-16)·(geometric factor ~ 1/mm)
    assert np.abs(f).max() < 1e-10
    assert abs(K - K.T).max() < 1e-9  # symmetric tangent


def test_node_positions_match_spec_geometry(sheet):
    """Every generated node is a spec node and vice versa (no extra / missing nodes)."""
    N, M, net = sheet
    ids = local_to_global(net, N, M)
    assert np.unique(ids).size == net.n_nodes
    # shared vertices: the vertex map agrees with the position-derived ids
    vid = net.vertex_ids
    assert vid.shape == (N + 1, M + 1)
    np.testing.assert_array_equal(ids[:, :, 0], vid[:-1, :-1])
    np.testing.assert_array_equal(ids[:, :, 1], vid[:-1, 1:])
    np.testing.assert_array_equal(ids[:, :, 2], vid[1:, 1:])
    np.testing.assert_array_equal(ids[:, :, 3], vid[1:, :-1])
    a = math.sqrt(2.0) * EPS
    jj, ii = np.meshgrid(np.arange(M + 1), np.arange(N + 1))
    np.testing.assert_allclose(net.X[vid], np.stack([jj * a, ii * a], axis=-1), atol=1e-12)


def test_connectivity_matches_spec_tables(sheet):
    """Bars, pins and in-cell bends are exactly the spec's per-cell lists."""
    N, M, net = sheet
    ids = local_to_global(net, N, M).reshape(-1, 13)
    fam = net.hinge_family
    exp_bars = unordered(np.concatenate([ids[:, list(b)] for b in SPEC_BARS]))
    assert unordered(net.bars) == exp_bars
    exp_pins = unordered(np.concatenate([ids[:, list(p)] for p in SPEC_PINS]))
    assert unordered(net.hinges[fam == "pin"]) == exp_pins
    exp_bends = unordered(np.concatenate([ids[:, list(p)] for p in SPEC_BENDS]))
    assert unordered(net.hinges[fam == "bend_cell"]) == exp_bends


@pytest.mark.parametrize("eps, beta", [(EPS, BETA), (3.0, 0.4), (10.0, 1.1)])
def test_bar_rest_lengths(eps, beta):
    """Spec: every bar has rest length l0 = ε / (2 cos β) (= ε/√3 for β = π/6)."""
    net = bipantographic(2, 3, eps=eps, beta=beta)
    l0 = eps / (2.0 * math.cos(beta))
    np.testing.assert_allclose(net.l0, l0, rtol=1e-13)
    d = net.X[net.bars[:, 1]] - net.X[net.bars[:, 0]]
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), l0, rtol=1e-13)
    if beta == BETA:
        np.testing.assert_allclose(net.l0, eps / math.sqrt(3.0), rtol=1e-13)


def test_pin_rest_angles(sheet):
    """Spec: pin l = 0..7 of a cell (in the spec's order) has rest angle (-1)^l π/3.

    Checked both on the stored rest angles and on the turn angle of the reference
    geometry (the spec's cross-product convention), per spec triple.
    """
    N, M, net = sheet
    ids = local_to_global(net, N, M).reshape(-1, 13)
    lookup = {tuple(int(v) for v in h): k for k, h in enumerate(net.hinges)}
    for l, trip in enumerate(SPEC_PINS):
        expected = (-1) ** l * math.pi / 3.0
        tri = ids[:, list(trip)]
        k = np.array([lookup[tuple(int(v) for v in t)] for t in tri])  # same orientation
        assert np.all(net.hinge_family[k] == "pin")
        np.testing.assert_allclose(net.phi0[k], expected, rtol=0, atol=1e-14)
        np.testing.assert_allclose(turn_angle(net.X[tri]), expected, rtol=0, atol=1e-12)


def test_side_node_placement():
    """Spec example: node 6 is right of 0→4 (below the diagonal), node 5 left of it.

    Also the general rule: for a +π/3 pin (p, s, q), s lies right of p → q.
    """
    net = bipantographic(1, 1)
    ids = local_to_global(net, 1, 1)[0, 0]
    X = net.X[ids]

    def cross(a, b):
        return a[0] * b[1] - a[1] * b[0]

    d04 = X[4] - X[0]
    assert cross(d04, X[6] - X[0]) < 0 and X[6, 1] < X[6, 0]  # right / below y = x
    assert cross(d04, X[5] - X[0]) > 0 and X[5, 1] > X[5, 0]  # left / above
    h = 0.5 * EPS * math.tan(BETA)
    for l, (p, s, q) in enumerate(SPEC_PINS):
        d = X[q] - X[p]
        side = cross(d, X[s] - X[p]) / np.linalg.norm(d)  # > 0: left of p → q
        assert side == pytest.approx(-h if l % 2 == 0 else h, rel=1e-12)


def test_bend_triples_collinear(sheet):
    """Spec: fibre-bending springs have rest angle 0 and are straight in the reference."""
    N, M, net = sheet
    for fam in ("bend_cell", "bend_vertex"):
        mask = net.hinge_family == fam
        assert np.all(net.phi0[mask] == 0.0)
        np.testing.assert_allclose(turn_angle(net.X[net.hinges[mask]]), 0.0, atol=1e-12)


def test_vertex_bends_rule(sheet):
    """Spec: four bends at every interior vertex, none at boundary vertices.

    Each joins a bar arriving from one cell to the bar continuing straight into the
    diagonally opposite cell, and these are all the collinear (side, vertex, side)
    pairs at that vertex.
    """
    N, M, net = sheet
    ids = local_to_global(net, N, M)
    cell_of = {}
    for i in range(N):
        for j in range(M):
            for loc in range(5, 13):
                cell_of[int(ids[i, j, loc])] = (i, j)
    vb = net.hinges[net.hinge_family == "bend_vertex"]
    vid = net.vertex_ids
    centre = {int(vid[i, j]): (i, j) for i in range(N + 1) for j in range(M + 1)}
    per_vertex: dict[int, int] = {}
    for p, s, q in vb:
        assert int(s) in centre, "bend_vertex not centred on a cell vertex"
        i, j = centre[int(s)]
        assert 1 <= i <= N - 1 and 1 <= j <= M - 1, "bend at a boundary vertex"
        ci, cq = cell_of[int(p)], cell_of[int(q)]
        # diagonally opposite cells of the four around vertex (i, j)
        assert {ci, cq} in ({(i - 1, j - 1), (i, j)}, {(i - 1, j), (i, j - 1)})
        per_vertex[int(s)] = per_vertex.get(int(s), 0) + 1
    assert len(per_vertex) == (N - 1) * (M - 1)
    assert all(c == 4 for c in per_vertex.values())
    # completeness: every collinear pair of bars through an interior vertex is present
    got = unordered(vb)
    for i in range(1, N):
        for j in range(1, M):
            v = int(vid[i, j])
            nb = [int(b[1] if b[0] == v else b[0]) for b in net.bars if v in b]
            assert len(nb) == 8
            for x in range(8):
                for y in range(x + 1, 8):
                    t1 = net.X[nb[x]] - net.X[v]
                    t2 = net.X[nb[y]] - net.X[v]
                    c = t1 @ t2 / np.linalg.norm(t1) / np.linalg.norm(t2)
                    if c < -1 + 1e-9:
                        assert min((nb[x], v, nb[y]), (nb[y], v, nb[x])) in got


def test_named_node_sets(sheet):
    """Clamp sets of the spec conventions: vertices of column 0 / M, centres of cells there."""
    N, M, net = sheet
    a = math.sqrt(2.0) * EPS
    X = net.X
    left, right = net.nodes("left"), net.nodes("right")
    assert left.size == N + 1 and right.size == N + 1
    np.testing.assert_allclose(X[left, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(X[right, 0], M * a, rtol=1e-13)
    np.testing.assert_allclose(np.sort(X[left, 1]), np.arange(N + 1) * a, atol=1e-12)
    np.testing.assert_array_equal(np.sort(left), np.sort(net.vertex_ids[:, 0]))
    np.testing.assert_array_equal(np.sort(right), np.sort(net.vertex_ids[:, M]))
    cl, cr = net.nodes("centre_left"), net.nodes("centre_right")
    assert cl.size == N and cr.size == N
    np.testing.assert_allclose(X[cl, 0], a / 2, rtol=1e-13)
    np.testing.assert_allclose(X[cr, 0], (M - 0.5) * a, rtol=1e-13)
    np.testing.assert_allclose(np.sort(X[cl, 1]), (np.arange(N) + 0.5) * a, rtol=1e-13)
    np.testing.assert_allclose(X[net.nodes("bottom"), 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(X[net.nodes("top"), 1], N * a, rtol=1e-13)
    assert net.nodes("centres").size == N * M
    assert net.nodes("vertices").size == (N + 1) * (M + 1)
    # vertex(i, j) is at (j a, i a)
    for i, j in [(0, 0), (N, M), (N, 0), (0, M)]:
        np.testing.assert_allclose(X[net.vertex(i, j)], [j * a, i * a], atol=1e-12)


def test_vertex_lookup_errors():
    """Out-of-range vertex indices and unknown set names fail with clear messages."""
    net = bipantographic(2, 3)
    with pytest.raises(IndexError, match=r"vertex \(3, 0\)"):
        net.vertex(3, 0)
    with pytest.raises(KeyError, match="clamp_left"):
        net.nodes("clamp_left")


def test_fibre_layers():
    """Four fibre directions (15°, 75°, 105°, 165° for β = π/6), 4NM bars each."""
    net = bipantographic(3, 2)
    d = net.X[net.bars[:, 1]] - net.X[net.bars[:, 0]]
    ang = np.degrees(np.mod(np.arctan2(d[:, 1], d[:, 0]), np.pi))
    assert net.bar_layer is not None
    for layer in np.unique(net.bar_layer):
        a = ang[net.bar_layer == layer]
        assert np.ptp(a) < 1e-9 and a.size == 4 * 3 * 2
    np.testing.assert_allclose(
        np.sort([ang[net.bar_layer == k][0] for k in np.unique(net.bar_layer)]),
        [15.0, 75.0, 105.0, 165.0],
        atol=1e-9,
    )


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"rows": 0, "cols": 3}, "rows"),
        ({"rows": 2, "cols": -1}, "cols"),
        ({"rows": 2.5, "cols": 3}, "rows"),
        ({"rows": True, "cols": 3}, "rows"),
        ({"rows": 2, "cols": 2, "eps": 0.0}, "eps"),
        ({"rows": 2, "cols": 2, "eps": float("nan")}, "eps"),
        ({"rows": 2, "cols": 2, "beta": 0.0}, "beta"),
        ({"rows": 2, "cols": 2, "beta": math.pi / 2}, "beta"),
    ],
)
def test_bad_arguments(kwargs, match):
    """Non-positive / non-integer cell counts and bad geometry raise ValueError naming them."""
    with pytest.raises(NetworkError, match=match):
        bipantographic(**kwargs)
    assert issubclass(NetworkError, ValueError)
