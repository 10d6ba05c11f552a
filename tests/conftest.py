"""Suite-wide: one header line naming the optional system-level parts tested or skipped."""

from __future__ import annotations

from tests._system import summary


def pytest_report_header(config):
    return summary()


def pytest_terminal_summary(terminalreporter):
    # also at the end: ``pytest -q`` shows no header
    terminalreporter.write_line(summary())
