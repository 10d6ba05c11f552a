"""Registration of tracked points to the lattice's cell vertices.

The DIC system measures in its own frame: pixels or millimetres, rotated
with the camera, y down in image coordinates. The map to the specimen frame
(vertex (0, 0) at the origin, x along the columns, y along the rows, mm) is
a similarity ``X = s R F q + t`` with ``F`` the mirror of a y-down export.
It is estimated on the reference frame: the scale from the calibration or,
without one, from the known cell size against the points' spacing; the
camera tilt from the directions to nearest neighbours (modulo 90°); then
nearest-vertex matches and a least-squares similarity, iterated until the
matches no longer change. The lattice is symmetric (a square specimen maps
onto itself turned by 90°), so among equally good candidates the one whose
measured motion looks like the test (the driven side moving along the load)
is chosen; the residual of every vertex is kept, and vertices with no point
or with several points are named, never guessed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .errors import ImportFormatError
from .tracks import Tracks

#: a point belongs to a vertex when it lies within this fraction of the vertex spacing
MATCH_FRACTION = 0.25
#: default largest RMS registration residual, fraction of the vertex spacing
RMS_FRACTION = 0.02


@dataclass(frozen=True, eq=False)
class Registration:
    """Map from DIC coordinates to the specimen frame, and the point-vertex matches.

    Attributes
    ----------
    scale
        mm per DIC unit (pixel or mm).
    rotation_deg
        Rotation applied after the mirror, degrees (counter-clockwise).
    mirror
        y is flipped first (image y down).
    offset : (2,) mm
        Translation.
    vertex : (p,) int
        Flat vertex index ``i * (M + 1) + j`` of each tracked point, -1 if none.
    row, col : (p,) int
        Vertex of each point (-1: none).
    residual : (p,) mm
        Distance of each matched point to its vertex in the reference frame (NaN: none).
    missing
        Vertices ``(i, j)`` with no tracked point.
    ambiguous
        Vertices with more than one point within the match radius (none assigned).
    unmatched
        Ids of points far from every vertex.
    spacing
        Vertex spacing of the lattice, mm.
    """

    scale: float
    rotation_deg: float
    mirror: bool
    offset: np.ndarray
    vertex: np.ndarray
    row: np.ndarray
    col: np.ndarray
    residual: np.ndarray
    missing: tuple[tuple[int, int], ...]
    ambiguous: tuple[tuple[int, int], ...]
    unmatched: tuple
    spacing: float

    def apply(self, q: np.ndarray) -> np.ndarray:
        """Specimen-frame positions (mm) of DIC positions ``q`` (..., 2)."""
        return _transform(q, self.scale, math.radians(self.rotation_deg), self.mirror, self.offset)

    @property
    def rms(self) -> float:
        """RMS residual of the matched points, mm."""
        r = self.residual[np.isfinite(self.residual)]
        return float(np.sqrt(np.mean(r**2))) if r.size else float("nan")

    @property
    def matched(self) -> int:
        """Number of matched points."""
        return int((self.vertex >= 0).sum())

    def report(self) -> str:
        """A few lines: transform, matches, residuals, named problems."""
        r = self.residual[np.isfinite(self.residual)]
        out = [
            f"registration: scale {self.scale:.6g} mm/unit, rotation {self.rotation_deg:.3f}°, "
            f"{'mirrored (y down)' if self.mirror else 'not mirrored'}, offset "
            f"({self.offset[0]:.4g}, {self.offset[1]:.4g}) mm",
            f"  {self.matched} points on vertices; residual RMS {self.rms:.3g} mm, max "
            f"{(r.max() if r.size else float('nan')):.3g} mm (vertex spacing {self.spacing:g} mm)",
        ]
        if r.size:
            worst = np.argsort(np.nan_to_num(self.residual, nan=-1.0))[::-1][:3]
            out.append(
                "  largest residuals: "
                + ", ".join(
                    f"vertex ({self.row[k]}, {self.col[k]}) {self.residual[k]:.3g} mm"
                    for k in worst
                )
            )
        for what, items in (
            ("missing vertices (no tracked point)", self.missing),
            ("ambiguous vertices (several points)", self.ambiguous),
            ("points on no vertex", self.unmatched),
        ):
            if items:
                shown = ", ".join(map(str, items[:12])) + (" …" if len(items) > 12 else "")
                out.append(f"  {len(items)} {what}: {shown}")
        return "\n".join(out)


def _transform(q, s, theta, mirror, t):
    q = np.asarray(q, float)
    f = q * np.array([1.0, -1.0]) if mirror else q
    c, n = math.cos(theta), math.sin(theta)
    return s * (f @ np.array([[c, n], [-n, c]])) + t


def _similarity(a: np.ndarray, b: np.ndarray, scale: float | None):
    """Least-squares ``b ≈ s R a + t`` (rotation only, no reflection); ``scale`` fixes s."""
    am, bm = a.mean(0), b.mean(0)
    A, B = a - am, b - bm
    h = A.T @ B
    theta = math.atan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1])
    c, n = math.cos(theta), math.sin(theta)
    rot = A @ np.array([[c, n], [-n, c]])
    s = scale if scale is not None else float((rot * B).sum() / max((A * A).sum(), 1e-300))
    return s, theta, bm - s * (am @ np.array([[c, n], [-n, c]]))


def _spacing(x: np.ndarray) -> float:
    d, _ = cKDTree(x).query(x, k=2)
    return float(np.median(d[:, 1]))


def _tilt(x: np.ndarray) -> float:
    """Grid direction of a point set modulo 90°, radians."""
    _, k = cKDTree(x).query(x, k=2)
    v = x[k[:, 1]] - x
    phi = np.arctan2(v[:, 1], v[:, 0])
    return float(np.angle(np.exp(4j * phi).sum()) / 4)


def _icp(q, V, tree, s, theta, t, fixed_scale, radius, max_iter=50):
    pairs = None
    for _ in range(max_iter):
        x = _transform(q, s, theta, False, t)
        d, k = tree.query(x)
        ok = d < radius
        if ok.sum() < 3:
            return s, theta, t, ok, d, k
        new = (ok, k)
        if pairs is not None and np.array_equal(pairs[0], ok) and np.array_equal(pairs[1], k):
            break
        pairs = new
        s, theta, t = _similarity(q[ok], V[k[ok]], fixed_scale)
    x = _transform(q, s, theta, False, t)
    d, k = tree.query(x)
    return s, theta, t, d < radius, d, k


def _expected(kind: str, X: np.ndarray) -> np.ndarray:
    """Direction of the motion a test imposes, per reference position (n, 2)."""
    span = np.ptp(X, axis=0) + 1e-12
    xi, eta = ((X - X.min(0)) / span).T
    z = np.zeros_like(xi)
    if kind == "shear":
        return np.column_stack([z, xi])
    if kind == "point":
        return np.column_stack([z, xi * eta])
    return np.column_stack([xi, z])


def register(
    tracks: Tracks,
    network,
    *,
    scale: float | None = None,
    rotation: float | None = None,
    mirror: bool | None = None,
    kind: str = "extension",
    tolerance: float | None = None,
) -> Registration:
    """Register the tracked points of ``tracks`` to the vertices of ``network``.

    Parameters
    ----------
    tracks
        From :func:`~bipanto.importers.read_dic`.
    network
        The specimen (a :class:`~bipanto.lattice.network.SpringNetwork` with a vertex map).
    scale
        Calibration, mm per DIC unit; default 1 for mm exports and, for pixel
        exports, the lattice's vertex spacing over the points' median spacing.
    rotation
        Approximate camera rotation, degrees: picks among orientations the
        specimen's symmetry cannot tell apart (default: from the motion).
    mirror
        Flip y first; default: when the export's y axis points down.
    kind
        Test kind, for telling symmetric orientations apart by the motion.
    tolerance
        Largest acceptable RMS residual, mm (default 2 % of the vertex spacing).

    Raises
    ------
    ImportFormatError
        Too few points match, the orientation is ambiguous, or the residual
        exceeds the tolerance (each naming the file and the option to give).
    """
    src = tracks.files[0] if tracks.files else "DIC"
    ids = network.vertex_ids
    n1, m1 = ids.shape
    V = network.X[ids.ravel()]
    d_v = _spacing(V)
    ok = np.isfinite(tracks.reference).all(axis=1)
    q_all = np.where(ok[:, None], tracks.reference, 0.0)
    flip = tracks.y_down if mirror is None else bool(mirror)
    q = q_all[ok] * (np.array([1.0, -1.0]) if flip else 1.0)
    if len(q) < 3:
        raise ImportFormatError(f"{src}: fewer than 3 valid tracked points to register")
    fixed = scale if scale is not None else (1.0 if tracks.unit == "mm" else None)
    s0 = fixed if fixed is not None else d_v / _spacing(q)
    tilt = _tilt(q)
    tree = cKDTree(V)
    radius = MATCH_FRACTION * d_v
    cands = []
    for k in range(4):
        theta = -tilt + k * math.pi / 2
        x = _transform(q, s0, theta, False, np.zeros(2))
        t = (V.min(0) + V.max(0)) / 2 - (x.min(0) + x.max(0)) / 2
        s, th, t, hit, d, near = _icp(q, V, tree, s0, theta, t, fixed, radius)
        rms = float(np.sqrt(np.mean(d[hit] ** 2))) if hit.any() else np.inf
        cands.append((int(hit.sum()), rms, s, th, t))
    best_n = max(c[0] for c in cands)
    if best_n < 3:
        raise ImportFormatError(
            f"{src}: the tracked points do not fall on the lattice's vertices at any "
            f"orientation (scale {s0:.4g} mm/unit); give --scale MM_PER_UNIT"
        )
    rms_min = min(c[1] for c in cands if c[0] >= 0.9 * best_n)
    good = [c for c in cands if c[0] >= 0.9 * best_n and c[1] <= 2 * rms_min + 1e-9 * d_v]
    chosen = _choose(good, tracks, ok, flip, kind, rotation, src)
    _, _, s, th, t = chosen
    return _matches(tracks, ok, q_all, s, th, flip, t, V, m1, n1, d_v, radius, tolerance, src)


def _choose(good, tracks, ok, flip, kind, rotation, src):
    if len(good) == 1:
        return good[0]
    if rotation is not None:
        want = math.radians(rotation)
        return min(good, key=lambda c: abs(math.remainder(c[3] - want, 2 * math.pi)))
    lost = tracks.lost()[:, ok]
    if tracks.xy.shape[0] < 2:
        raise ImportFormatError(
            f"{src}: orientation ambiguous (the lattice is symmetric and the DIC has no "
            "deformed frame); give --rotation DEGREES"
        )
    f = int(np.argmax([np.nanmax(np.abs(tracks.xy[k, ok] - tracks.reference[ok])) for k in
                       range(tracks.xy.shape[0])]))  # fmt: skip
    disp = np.where(lost[f][:, None], 0.0, tracks.xy[f, ok] - tracks.reference[ok])
    scores = []
    for c in good:
        _, _, s, th, t = c
        X = _transform(tracks.reference[ok], s, th, flip, t)
        D = _transform(disp, s, th, flip, np.zeros(2))
        e = _expected(kind, X)
        scores.append(float((D * e).sum() / (np.linalg.norm(D) * np.linalg.norm(e) + 1e-300)))
    order = np.argsort(scores)[::-1]
    if scores[order[0]] < 0.2 or scores[order[0]] - scores[order[1]] < 0.1:
        raise ImportFormatError(
            f"{src}: orientation ambiguous (motion scores {np.round(scores, 2).tolist()} for "
            f"the symmetric candidates); give --rotation DEGREES"
        )
    return good[int(order[0])]


def _matches(tracks, ok, q_all, s, th, flip, t, V, m1, n1, d_v, radius, tolerance, src):
    X = _transform(q_all, s, th, flip, t)
    p = len(X)
    tree = cKDTree(V)
    d, k = tree.query(X)
    hit = ok & (d < radius)
    counts = np.bincount(k[hit], minlength=len(V))
    amb_v = np.flatnonzero(counts > 1)
    vertex = np.where(hit & ~np.isin(k, amb_v), k, -1)
    residual = np.where(vertex >= 0, d, np.nan)
    missing = tuple((int(v // m1), int(v % m1)) for v in np.flatnonzero(counts == 0))
    ambiguous = tuple((int(v // m1), int(v % m1)) for v in amb_v)
    unmatched = tuple(tracks.ids[j] for j in np.flatnonzero(ok & ~hit))
    reg = Registration(
        scale=float(s),
        rotation_deg=math.degrees(math.remainder(th, 2 * math.pi)),
        mirror=flip,
        offset=np.asarray(t, float),
        vertex=vertex,
        row=np.where(vertex >= 0, vertex // m1, -1),
        col=np.where(vertex >= 0, vertex % m1, -1),
        residual=residual,
        missing=missing,
        ambiguous=ambiguous,
        unmatched=unmatched,
        spacing=d_v,
    )
    tol = tolerance if tolerance is not None else RMS_FRACTION * d_v
    if not reg.rms <= tol:
        raise ImportFormatError(
            f"{src}: registration residual RMS {reg.rms:.3g} mm exceeds the tolerance "
            f"{tol:.3g} mm ({reg.matched} of {p} points on vertices, scale {s:.5g} mm/unit); "
            "give --scale MM_PER_UNIT (the calibration) or check --specimen"
        )
    return reg
