"""The quick verification report: every registered section writes its figures and tables."""

import csv
import re

import pytest

from comparisons.report import SECTIONS, write_report


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("rep") / "report"
    write_report(out, quick=True)
    return out


def test_report_front_page_has_every_section(report):
    text = (report / "README.md").read_text()
    for sec in SECTIONS.values():
        assert f"## {sec.title}" in text


def test_every_linked_figure_and_table_exists_and_is_not_empty(report):
    text = (report / "README.md").read_text()
    links = re.findall(r"\]\(([^)]+\.(?:png|csv))\)", text)
    assert any(l.endswith(".png") for l in links) and any(l.endswith(".csv") for l in links)
    for link in links:
        assert (report / link).stat().st_size > 0, link
    for table in report.glob("*.csv"):
        with open(table) as handle:
            assert len(list(csv.reader(handle))) > 1, table.name


def test_shear_convergence_table_backs_the_fitted_orders(report):
    with open(report / "shear_step_convergence.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert {r["integrator"] for r in rows} >= {"euler", "rk4"}
    text = (report / "README.md").read_text()
    for name, order in (("euler", 1), ("rk4", 4)):
        fitted = float(re.search(rf"\| {name} \| {order} \| ([0-9.]+) \|", text).group(1))
        # The same band as the scene's convergence test.
        assert abs(fitted - order) < 0.15
