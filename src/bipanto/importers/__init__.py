"""Read what the lab's machines write: testing-machine and DIC exports -> a data set.

``read_machine(path) -> MachineRecord`` (MTS, Instron, ZwickRoell, any
delimited file with a column map), ``read_dic(path) -> Tracks`` (DICe,
VIC-2D/3D, GOM/ZEISS ARAMIS), ``register(tracks, network) -> Registration``
(tracked points to lattice vertices), ``match_frames`` (frames to force
samples by time) and ``import_test`` (all of it, written as a recording).
"""

from .dic import read_dic
from .errors import ImportFormatError, ImportFormatWarning
from .machine import MachineRecord, parse_columns, read_machine
from .registration import Registration, register
from .timing import FrameMatch, match_frames
from .tracks import Tracks
from .writer import import_test

__all__ = [
    "FrameMatch",
    "ImportFormatError",
    "ImportFormatWarning",
    "MachineRecord",
    "Registration",
    "Tracks",
    "import_test",
    "match_frames",
    "parse_columns",
    "read_dic",
    "read_machine",
    "register",
]
