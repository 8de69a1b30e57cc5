"""The quick verification report: every registered section writes its figures and tables."""

import csv
import re

import pytest

from comparisons.report import SECTIONS, VERDICTS, write_report


pytestmark = pytest.mark.xdist_group("quick-report")


@pytest.fixture(scope="module")
def cache_dir(cold_quick_report):
    return cold_quick_report[0] / "cache"


@pytest.fixture(scope="module")
def report(cold_quick_report):
    """The cold quick report (conftest), through the command line."""
    root, code, _ = cold_quick_report
    assert code == 0
    return root / "report"


@pytest.fixture(scope="module")
def warm_report(tmp_path_factory, cache_dir, report):
    out = tmp_path_factory.mktemp("rep2") / "report"
    write_report(out, quick=True, cache=cache_dir)
    return out


def _reuse(text: str) -> tuple[int, int]:
    hits, total = re.search(r"(\d+) of (\d+) results reused", text).groups()
    return int(hits), int(total)


def test_a_warm_rerun_reuses_every_result_and_writes_the_same_tables(report, warm_report):
    hits, total = _reuse((warm_report / "README.md").read_text())
    assert total > 20 and hits == total
    # Wall times included: a reused result is the stored measurement, not a new one.
    for table in report.glob("*.csv"):
        assert (warm_report / table.name).read_bytes() == table.read_bytes(), table.name


def test_summary_table_gives_every_quick_claim_a_verdict_and_a_command(report):
    text = (report / "README.md").read_text()
    summary = text.split("## Summary: the paper's claims")[1].split("\n## ")[0]
    rows = [line for line in summary.splitlines() if line.startswith("| Fig.") or line.startswith("| Section")]
    items = [row.split(" | ")[0][2:] for row in rows]
    # Quick mode measures the shear and expansion figures; Fig. 9 needs the full transits.
    assert {"Fig. 3a", "Fig. 3b", "Fig. 4", "Fig. 6a", "Fig. 6b", "Fig. 7"} <= set(items)
    for row in rows:
        cells = row.split(" | ")
        assert len(cells) == 7, row  # no '|' inside a cell broke the row
        assert any(f"**{v}**" in row for v in VERDICTS) and "`pvcell " in row


def test_report_front_page_has_every_section(report):
    text = (report / "README.md").read_text()
    for sec in SECTIONS.values():
        assert f"## {sec.title}" in text


def test_every_linked_figure_and_table_exists_and_is_not_empty(report):
    text = (report / "README.md").read_text()
    links = re.findall(r"\]\(([^)]+\.(?:png|csv|gif|pvd))\)", text)
    assert any(l.endswith(".png") for l in links) and any(l.endswith(".csv") for l in links)
    for link in links:
        assert (report / link).exists() and (report / link).stat().st_size > 0, link
    for table in report.glob("*.csv"):
        with open(table) as handle:
            assert len(list(csv.reader(handle))) > 1, table.name


def test_every_section_opens_with_a_short_finding_and_folds_the_rest(report):
    text = (report / "README.md").read_text()
    for sec in SECTIONS.values():
        body = text.split(f"\n## {sec.title}\n", 1)[1].split("\n## ", 1)[0]
        opened = body.split("<details>", 1)[0]
        assert "<details>" in body and "</details>" in body, sec.name
        # Shear, expansion and the relaxations measure claims in quick mode; the claimless studies
        # give their own finding.
        if sec.name in ("shear", "expansion", "relaxation", "teaching", "bretherton", "readings", "failures",
                        "cell-relaxation"):
            assert opened.lstrip().startswith("**Finding.**"), sec.name


def test_nothing_open_is_longer_than_a_reader_takes_in(report):
    from comparisons.reporting import OPEN_WORDS, open_paragraphs, open_tables

    text = (report / "README.md").read_text()
    paragraphs = open_paragraphs(text)
    assert len(paragraphs) > len(SECTIONS)  # the rule below is checked on something
    for paragraph in paragraphs:
        # The claims table's rows are table lines, not paragraphs; every prose paragraph is short.
        assert len(paragraph.split()) <= OPEN_WORDS, paragraph[:200]
    tables = open_tables(text)
    assert tables and all(len(header) <= 8 for header in tables), [len(h) for h in tables]


def test_the_page_beside_the_report_has_every_image_and_link_target(report):
    from comparisons.webpage import missing_targets

    page = report / "index.html"
    missing, checked = missing_targets(page)
    html = page.read_text()
    # Every figure of the README is an <img> of the page, and every section an anchor the contents reach.
    figures = set(re.findall(r"!\[[^\]]*\]\(([^)]+)\)", (report / "README.md").read_text()))
    assert figures and all(f'src="{f}"' in html for f in figures)
    assert checked > len(figures) + len(SECTIONS) and missing == []
    assert html.count("<details>") >= len(SECTIONS)


def test_a_page_missing_a_figure_or_an_anchor_is_found_out(tmp_path):
    from comparisons.webpage import missing_targets, write_page

    (tmp_path / "there.png").write_bytes(b"png")
    (tmp_path / "README.md").write_text("## Here\n\n![a](there.png) ![b](gone.png) [c](#here) [d](#nowhere)\n")
    missing, checked = missing_targets(write_page(tmp_path / "README.md"))
    assert checked == 4 and missing == ["gone.png", "#nowhere"]


def test_the_report_names_no_issue_number(report):
    # An issue number means nothing to a reader of the report.
    for page in report.glob("*.md"):
        assert re.search(r"\bissues? \d+", page.read_text(), flags=re.IGNORECASE) is None, page.name


def test_shear_convergence_table_backs_the_fitted_orders(report):
    with open(report / "shear_step_convergence.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert {r["integrator"] for r in rows} >= {"euler", "rk4"}
    text = (report / "README.md").read_text()
    for name, order in (("euler", 1), ("rk4", 4)):
        fitted = float(re.search(rf"\| {name} \| {order} \| ([0-9.]+) \|", text).group(1))
        # The same band as the scene's convergence test.
        assert abs(fitted - order) < 0.15


def test_the_claims_table_is_copied_into_the_readme_block_and_nothing_else_changes(report, tmp_path):
    from comparisons.cli import _copy_claims
    from comparisons.reporting import CLAIMS_END, CLAIMS_START

    readme = tmp_path / "README.md"
    readme.write_text(f"# pvcell\n\nbefore\n\n{CLAIMS_START}\nstale table\n{CLAIMS_END}\n\nafter\n")
    _copy_claims(report / "README.md", readme, quick=True)
    text = readme.read_text()
    assert text.startswith("# pvcell\n\nbefore\n\n") and text.endswith(f"{CLAIMS_END}\n\nafter\n")
    assert "stale table" not in text
    block = text.split(CLAIMS_START)[1].split(CLAIMS_END)[0]
    assert "| Fig. 3a |" in block and "quick (coarse) settings" in block
    # The short form: the report's rows, in its order, with the item, the claim and the verdict.
    summary = (report / "README.md").read_text().split("## Summary: the paper's claims")[1].split("\n## ")[0]
    report_rows = [l.split(" | ") for l in summary.splitlines() if l.startswith("| Fig.") or l.startswith("| Section")]
    readme_rows = [l.split(" | ") for l in block.splitlines() if l.startswith("| Fig.") or l.startswith("| Section")]
    assert [[r[0], r[1], r[5]] for r in report_rows] == [[r[0], r[1], r[2][:-2]] for r in readme_rows]
    held = sum(r[5] == "**holds**" for r in report_rows)
    assert f"{held} of {len(report_rows)} claims hold" in block
    # A second copy changes nothing: the block is rewritten, not appended to.
    _copy_claims(report / "README.md", readme, quick=True)
    assert readme.read_text() == text


def test_a_readme_without_the_markers_is_refused_before_the_report_runs(tmp_path, capsys):
    from comparisons.cli import main

    readme = tmp_path / "README.md"
    readme.write_text("# no markers\n")
    assert main(["report", "--quick", "--out", str(tmp_path / "rep"), "--readme", str(readme)]) == 2
    assert "claims:start" in capsys.readouterr().err
    assert not (tmp_path / "rep").exists() and readme.read_text() == "# no markers\n"


def test_table_columns_keeps_the_named_columns_and_escaped_pipes():
    from comparisons.reporting import markdown_table, table_columns

    table = markdown_table(["a", "b", "c"], [["1", "|x - y|", "3"], ["4", "5", "6"]])
    assert table_columns("text\n\n" + table, ("c", "b")) == (
        "| c | b |\n|---|---|\n| 3 | \\|x - y\\| |\n| 6 | 5 |\n")
    with pytest.raises(ValueError, match="no column 'd'"):
        table_columns(table, ("a", "d"))


def test_a_missing_or_non_finite_number_shows_as_a_dash_and_a_finite_one_to_its_digits():
    from comparisons.reporting import number, percent

    assert [number(None), number(float("nan")), number(float("inf")), percent(float("nan"))] == ["—"] * 4
    assert (number(0.026094), number(0.026094, 4), percent(0.02437), percent(0.02437, 2)) == (
        "0.0261", "0.02609", "2.4%", "2.44%")


def test_the_cell_relaxation_prefetch_lists_calls_the_section_makes(cache_dir, report):
    # The full report queues these in its pool (comparisons.report._transits): a call listed but never
    # made would be a run computed for nothing.  Each is found among the quick report's stored results.
    from comparisons import cache
    from comparisons.studies import cell_relaxation

    stored = {path.stem for path in (cache_dir / "quick").glob("*.pickle")}
    keys = {cache.key(function.cache_name, tuple(args), {}) for function, args in cell_relaxation.prefetch_calls(True)}
    assert len(keys) >= 10 and keys <= stored
