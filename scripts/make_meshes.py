#!/usr/bin/env python3
"""Regenerate the reference meshes in ``meshes/`` from the lattice generator.

``meshes/bipantographic_9x9.vtu`` is the A-family specimen (A1, A2, A3: 9 × 9
cells) and ``meshes/bipantographic_7x11.vtu`` the B-family one (B1, B2: 7 × 11
cells), both with ε = 17/√2 mm and β = π/6, in the reference configuration
(zero displacement). Layout of the files: :mod:`bipanto.io.mesh`.

Usage: ``python scripts/make_meshes.py [--check] [--out DIR]``; ``--check``
writes nothing and exits 1 when a file is missing or differs from the
generator.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: file name -> (rows N, columns M, experiments using it)
MESHES = {
    "bipantographic_9x9.vtu": (9, 9, "A1, A2, A3"),
    "bipantographic_7x11.vtu": (7, 11, "B1, B2"),
}
EPS = 17.0 / math.sqrt(2.0)


def network(rows: int, cols: int):
    """The generator's network for one reference mesh."""
    from bipanto.lattice import bipantographic

    return bipantographic(rows, cols, EPS, math.pi / 6.0)


def differences(path: Path, rows: int, cols: int) -> list[str]:
    """What differs between the file and the generator (empty when they match)."""
    import meshio

    from bipanto.io.mesh import to_meshio

    if not path.is_file():
        return [f"{path} is missing"]
    got = meshio.read(path)
    want = to_meshio(network(rows, cols))
    out = []
    if got.points.shape != want.points.shape or not np.allclose(
        got.points, want.points, rtol=0, atol=1e-12
    ):
        out.append("points differ")
    gc = [(c.type, c.data) for c in got.cells]
    wc = [(c.type, c.data) for c in want.cells]
    if len(gc) != len(wc) or any(
        a[0] != b[0] or not np.array_equal(a[1], b[1]) for a, b in zip(gc, wc)
    ):
        out.append("cells differ")
    for key, blocks in want.cell_data.items():
        other = got.cell_data.get(key)
        if (
            other is None
            or len(other) != len(blocks)
            or not all(
                np.allclose(a, b, rtol=0, atol=1e-12, equal_nan=True) for a, b in zip(other, blocks)
            )
        ):
            out.append(f"cell data {key!r} differs")
    for key, arr in want.point_data.items():
        if key not in got.point_data or not np.allclose(got.point_data[key], arr, atol=1e-12):
            out.append(f"point data {key!r} differs")
    for key, arr in want.field_data.items():
        if key not in got.field_data or not np.array_equal(got.field_data[key], arr):
            out.append(f"field data {key!r} differs")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="compare only, write nothing")
    ap.add_argument("--out", type=Path, default=ROOT / "meshes", help="target directory")
    args = ap.parse_args(argv)
    from bipanto.io.mesh import write_state

    bad = 0
    for name, (rows, cols, used) in MESHES.items():
        path = args.out / name
        if args.check:
            diff = differences(path, rows, cols)
            bad += bool(diff)
            print(f"{path}: {'OK' if not diff else '; '.join(diff)}")
        else:
            args.out.mkdir(parents=True, exist_ok=True)
            write_state(path, network(rows, cols))
            print(f"wrote {path} ({rows}x{cols} cells, {used}; {path.stat().st_size} bytes)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
