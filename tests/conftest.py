"""Suite-wide: one header line naming the optional system-level parts tested or skipped,
and how the suite's two processes share the work (``scripts/test.sh``)."""

from __future__ import annotations

import pytest

from tests._system import summary

#: directories and files whose tests are the long ones (a diagnosis or a tutorial per
#: module-scoped fixture, 1-4 min each on a 2-vCPU machine): scheduled first, so the
#: short tests fill the end of the run instead of one process finishing alone
LONG_FIRST = ("tests/diagnosis/", "tests/docs/test_tutorials.py", "tests/robustness/")


def pytest_report_header(config):
    return summary()


def pytest_terminal_summary(terminalreporter):
    # also at the end: ``pytest -q`` shows no header
    terminalreporter.write_line(summary())


def pytest_collection_modifyitems(config, items):
    """Work units for ``pytest -n 2 --dist loadgroup``: a module, split by the parameters of
    its module-scoped fixtures.

    One unit per module keeps a module's shared fixture (e.g. one diagnosis) computed
    once; splitting it by that fixture's parameters (one diagnosed data set each) lets the
    two processes share a module of eight diagnoses, which whole-file scheduling gave one
    process alone. The long units go first.
    """
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(_unit(item)))
    items.sort(key=lambda item: not item.nodeid.startswith(LONG_FIRST))  # a stable sort


def _unit(item: pytest.Item) -> str:
    """The module's node id and the indices of its module- or session-scoped parameters.

    A module that sets ``UNITS_BY_FIXTURE = True`` (tests/docs/test_tutorials.py: one
    module-scoped fixture per tutorial) is split by the names of its own module-scoped
    fixtures that a test uses, too.
    """
    module = item.nodeid.split("::", 1)[0]
    defs = item._fixtureinfo.name2fixturedefs
    shared = []
    if getattr(item.module, "UNITS_BY_FIXTURE", False):
        shared = sorted(
            name
            for name in item.fixturenames
            if name in defs and defs[name][-1].scope == "module" and defs[name][-1].baseid == module
        )
    callspec = getattr(item, "callspec", None)
    if callspec is not None:
        shared += sorted(
            f"{name}={index}"
            for name, index in callspec.indices.items()
            if name in defs and defs[name][-1].scope in ("module", "session")
        )
    return "::".join([module, *shared])
