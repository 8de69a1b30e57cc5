"""Fixtures shared by the report's test modules."""

from __future__ import annotations

import io
import sys

import pytest


@pytest.fixture(scope="session")
def cold_quick_report(tmp_path_factory):
    """One cold quick report through the command line, ``(root, exit code, stderr)``: the report in
    ``root / "report"``, its cache in ``root / "cache"``.  The report's modules share it (a cold
    quick report is the suite's longest single step) and run in one worker for it
    (``xdist_group("quick-report")``, with ``--dist loadgroup`` in the Makefile)."""
    from comparisons.cli import main

    root = tmp_path_factory.mktemp("quick-report")
    capture = pytest.MonkeyPatch()
    stream = io.StringIO()
    capture.setattr(sys, "stderr", stream)
    try:
        code = main(["report", "--quick", "--out", str(root / "report"), "--cache", str(root / "cache")])
    finally:
        capture.undo()
    return root, code, stream.getvalue()
