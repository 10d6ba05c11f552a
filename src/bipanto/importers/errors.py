"""The importers' error and warning types.

Every message is one line naming the file (and line or column) and, where a
user can fix it, the command-line option to give (``--columns``, ``--scale``,
``--time-offset``, ``--frame-interval``).
"""

from __future__ import annotations


class ImportFormatError(ValueError):
    """A machine or DIC export that cannot be read or trusted (one-line message)."""


class ImportFormatWarning(UserWarning):
    """Something was read but looks doubtful (dropped frames, a doubtful unit...)."""


def head_lines(lines: list[str], n: int = 3, width: int = 60) -> str:
    """The first non-blank ``n`` lines, shortened, for "first lines seen" messages."""
    seen = [ln.strip() for ln in lines if ln.strip()][:n]
    return " | ".join(repr(s if len(s) <= width else s[: width - 1] + "…") for s in seen)
