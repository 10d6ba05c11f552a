"""Load cases: composable boundary conditions and the paper's presets."""

from .experiment import KINDS, PAPER_PIVOT, Experiment, build, extension, point_force, shear
from .presets import PAPER_PARAMS, PAPER_START, PRESETS, preset

__all__ = [
    "KINDS",
    "PAPER_PIVOT",
    "PAPER_PARAMS",
    "PAPER_START",
    "PRESETS",
    "Experiment",
    "build",
    "extension",
    "point_force",
    "preset",
    "shear",
]
from .recordings import DataSet, Recording, RecordingError, load_dataset, load_recording  # noqa: E402

__all__ += ["DataSet", "Recording", "RecordingError", "load_dataset", "load_recording"]
