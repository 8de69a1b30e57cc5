"""``pvcell report`` shows its progress on stderr (issue 18), and ``--quiet`` silences it."""

import re

import pytest

from comparisons.cli import main
from comparisons.report import SECTIONS


pytestmark = pytest.mark.xdist_group("quick-report")


@pytest.fixture(scope="module")
def cold(cold_quick_report):
    """A cold quick report through the command line, and what it wrote on stderr (conftest)."""
    return cold_quick_report


def test_the_progress_names_every_section_with_its_runs(cold):
    root, code, err = cold
    assert code == 0
    lines = err.replace("\r", "\n").splitlines()
    for sec in SECTIONS.values():
        title = sec.title.split(" (")[0]
        shown = [line for line in lines if line.startswith(f"{title}: ")]
        assert shown, f"no progress line for section {title!r}"
        # Every bar counts runs done, cached and failed out of a total, with the time so far
        # and the estimate of the time left ([elapsed<remaining]).
        assert re.search(r"\d+/\d+ runs, done \d+, cached \d+, failed \d+ \[[0-9:]+<[0-9:?]+\]", shown[-1]), shown[-1]
    finished = [int(m) for m in re.findall(r", done (\d+),", err)]
    assert max(finished) > 0  # a cold report computes


def test_the_last_line_names_the_report_and_how_many_claims_hold(cold):
    root, _, err = cold
    last = err.strip().splitlines()[-1]
    held, total = map(int, re.search(r"(\d+) of (\d+) claims hold", last).groups())
    assert str(root / "report" / "README.md") in last and 0 <= held <= total and total > 0
    text = (root / "report" / "README.md").read_text()
    assert f"{held} of {total} holding" in text


def test_quiet_writes_nothing_on_stderr(cold, capsys):
    root, _, _ = cold
    capsys.readouterr()
    assert main(["report", "--quick", "--quiet", "--out", str(root / "again"), "--cache", str(root / "cache")]) == 0
    assert capsys.readouterr().err == ""
