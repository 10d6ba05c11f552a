"""Render a synthetic test into what a lab's machines would write.

A recording from :func:`bipanto.synthetic.synthesize` (model
at the paper's parameters plus noise) becomes an MTS TestSuite text export
(UTF-8 with BOM, CRLF, tab separated, ``Key: value`` preamble, names with
trailing spaces, a units row, force in kN, machine time) and DICe subset
files in pixels (camera rotated, scaled, y down, its own clock, a few lost
points). The camera model and clocks are chosen here, independently of the
importer that must undo them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: camera: mm per pixel, rotation (degrees, image vs specimen), image position of vertex (0, 0)
MM_PER_PX = 0.125
CAMERA_DEG = 3.5
ORIGIN_PX = (180.0, 1500.0)
#: clocks: machine logs from t = 0, loading starts at LOAD_START, camera starts at CAMERA_START
RATE = 0.25  # mm/s crosshead
LOAD_START = 3.0  # s machine time
CAMERA_START = 1.3  # s machine time of DIC frame 0
FRAME_INTERVAL = 5.0  # s


@dataclass
class Rendered:
    """What was rendered and the truth behind it."""

    machine: Path
    dic: Path
    frame_u: np.ndarray  # crosshead displacement at each frame, mm (0 before loading)
    lost: list[tuple[int, int]]  # (frame, point) lost


def to_pixels(X: np.ndarray) -> np.ndarray:
    """Specimen mm -> image pixels (rotated, scaled, y down)."""
    a = math.radians(CAMERA_DEG)
    R = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    Y = (X @ R.T) / MM_PER_PX
    return np.column_stack([ORIGIN_PX[0] + Y[:, 0], ORIGIN_PX[1] - Y[:, 1]])


def frame_displacements(u_max: float) -> np.ndarray:
    """Crosshead displacement at each DIC frame up to the end of loading, mm."""
    t_end = LOAD_START + u_max / RATE
    k = np.arange(0, int((t_end - CAMERA_START) / FRAME_INTERVAL) + 1)
    t = CAMERA_START + k * FRAME_INTERVAL
    return np.clip(RATE * (t - LOAD_START), 0.0, None)


def write_mts(path: Path, u: np.ndarray, force: np.ndarray, rng) -> None:
    """MTS TestSuite ``DAQ`` text export of a loading record (with a preload pause)."""
    t_pre = np.arange(0.0, LOAD_START, 0.5)
    t = np.concatenate([t_pre, LOAD_START + u / RATE])
    uu = np.concatenate([np.zeros(t_pre.size), u])
    ff = np.concatenate([rng.normal(0.0, 0.025, t_pre.size), force])
    lines = [
        "File Path: C:\\MTS\\Specimens\\A1\\DAQ- Crosshead, … - (Timed).txt   ",
        "Test: MTS EM Tension (Simplified) bipanto A1 ",
        "Test Run: A1 synthetic",
        "Date: 11/7/2022 10:00:00 AM",
        "",
        "",
        "Crosshead \tLoad \tTime ",
        "mm\tkN\tsec",
    ]
    lines += [f"{a:.10g}\t{b / 1000:.9g}\t{c:.9g}" for a, b, c in zip(uu, ff, t)]
    path.write_bytes(b"\xef\xbb\xbf" + "\r\n".join(lines).encode("utf-8") + b"\r\n")


_DICE_HEAD = """***
*** Digital Image Correlation Engine (DICe), (git sha1: synthetic) Copyright 2021 NTESS
***
*** Reference image: ./A1_0000.tif
*** Deformed image: ./A1_{k:04d}.tif
*** DIC method : local
*** Correlation method: ZNSSD
*** Subset size: 31
*** Step size: x -1 y -1 (-1 implies not regular grid)
*** Coordinates given with (0,0) as upper left corner of image, x positive right, y positive down
***
SUBSET_ID,COORDINATE_X,COORDINATE_Y,DISPLACEMENT_X,DISPLACEMENT_Y,SIGMA,GAMMA,BETA,STATUS_FLAG,UNCERTAINTY_FLAG
"""


def write_dice(directory: Path, ref_mm: np.ndarray, frames_mm: list[np.ndarray], lost) -> None:
    """DICe subset files ``DICe_solution_<k>.txt``, one per frame, pixels, y down."""
    directory.mkdir(parents=True, exist_ok=True)
    ref = to_pixels(ref_mm)
    gone = set(lost)
    for k, X in enumerate(frames_mm):
        cur = to_pixels(X)
        rows = []
        for j, ((x0, y0), (x1, y1)) in enumerate(zip(ref, cur)):
            if (k, j) in gone:
                rows.append(f"{j},{x0:.4E},{y0:.4E},0.0000E+00,0.0000E+00,-1.0000E+00,-1,-1,0,0")
            else:
                rows.append(
                    f"{j},{x0:.4E},{y0:.4E},{x1 - x0:.6E},{y1 - y0:.6E},"
                    "1.2000E-02,1.0000E-03,1.0000E-01,4,0"
                )
        (directory / f"DICe_solution_{k:03d}.txt").write_text(
            _DICE_HEAD.format(k=k) + "\n".join(rows) + "\n", encoding="ascii", newline="\n"
        )
    (directory / "input.xml").write_text("<ParameterList/>\n")
