"""The report's building blocks, shared by :mod:`comparisons.report` and the studies.

A study module in :mod:`comparisons.studies` registers its section with
:func:`section`, states the paper's claims it measures with :func:`claim` and
writes its figures and tables with :func:`publish`; :mod:`comparisons.speed`
draws the speed-against-accuracy charts with the same helpers.  This module
sits below all of them and imports none, so the report can import the studies
without a circle.  :func:`comparisons.report.write_report` runs the sections.

The README's claims table is the report's summary, copied between
:data:`CLAIMS_START` and :data:`CLAIMS_END` by :func:`update_claims_block`
(``pvcell report --readme README.md``, which ``make report`` runs).
"""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class Section:
    name: str
    title: str
    order: int
    build: Callable[[Path, bool], "str | SectionText"]


@dataclass(frozen=True)
class SectionText:
    """What a section's ``build`` may return instead of its Markdown alone: the body and its finding.

    ``finding`` is what the section found, in at most two sentences, from its own numbers; the
    report opens the section with it (:func:`fold_section`).  A section that gives none opens
    with the verdicts of the claims it measured.
    """

    body: str
    finding: str = ""


SECTIONS: dict[str, Section] = {}

#: The verdict of an ordering whose steps are within their uncertainty (:func:`ordering_verdict`).
INDISTINCT = "not distinguishable at this resolution"
#: The verdict of a claim whose run failed: the claim stays in the table, with the failure as its
#: measurement, rather than leaving it silently (a section that skipped it once lost the Section 4.1 row).
UNMEASURED = "not measured: a run failed"
#: The verdicts a claim can get.
VERDICTS = ("holds", "holds in part", "does not hold", INDISTINCT, UNMEASURED)


@dataclass(frozen=True)
class Claim:
    """One claim of the paper and what this project measured of it.

    Attributes
    ----------
    item : str
        Where the paper makes it ("Fig. 3a", "Section 4.4").
    statement : str
        The claim, in a few words.
    paper : str
        The paper's figure.
    measured : str
        This project's figure.
    command : str
        What reproduces the measurement.
    verdict : str
        One of :data:`VERDICTS`.
    section : str
        The report section that measured it.
    """

    item: str
    statement: str
    paper: str
    measured: str
    command: str
    verdict: str
    section: str = ""


CLAIMS: list[Claim] = []


def claim(item: str, statement: str, paper: str, measured: str, command: str, verdict: str | bool) -> Claim:
    """Record a claim for the summary table (``verdict`` True/False for holds / does not hold)."""
    if isinstance(verdict, (bool, np.bool_)):
        verdict = "holds" if verdict else "does not hold"
    if verdict not in VERDICTS:
        raise ValueError(f"verdict must be one of {VERDICTS}, got {verdict!r}")
    entry = Claim(item, statement, paper, measured, command, verdict)
    CLAIMS.append(entry)
    return entry


def _paper_order(c: Claim) -> tuple:
    """Figures first, by number then panel ("Fig. 6a" < "Fig. 6b" < "Fig. 7"), then sections."""
    match = re.match(r"(Fig|Section)\.? ([0-9.]+)(.*)", c.item)
    if match is None:
        return (2, (), c.item)
    kind, number, rest = match.groups()
    # Section numbers have any depth ("2.2.1"): compare them part by part.
    return (0 if kind == "Fig" else 1, tuple(int(part) for part in number.strip(".").split(".")), rest)


def ordering_verdict(values: list[float], uncertainty: float) -> tuple[str, list[float]]:
    """Whether ``values`` fall from each to the next by more than their uncertainty.

    Each step is the ratio of consecutive values, ``values[i] / values[i + 1]``; the paper's
    order holds at a step whose ratio exceeds ``1 + uncertainty`` and is reversed at one below
    ``1 - uncertainty``.  A difference counts only when it is larger than the uncertainty of the
    figures compared, so: ``holds`` when every step holds, ``does not hold`` when one is
    reversed, and :data:`INDISTINCT` when no step is reversed but one is within the
    uncertainty.  ``uncertainty`` is relative (a nan one, or values that are not finite, give
    ``does not hold``).  Returns the verdict and the steps' ratios.
    """
    values = [float(v) for v in values]
    steps = [a / b for a, b in zip(values, values[1:])]
    if not np.all(np.isfinite(values)) or not np.isfinite(uncertainty):
        return "does not hold", steps
    if any(r < 1.0 - uncertainty for r in steps):
        return "does not hold", steps
    if all(r > 1.0 + uncertainty for r in steps):
        return "holds", steps
    return INDISTINCT, steps


def summary_table(claims: list[Claim]) -> str:
    """The report's opening table: one row per claim, in the order of the paper's items."""
    rows = [[c.item, c.statement, c.paper, c.measured, f"`{c.command}`", f"**{c.verdict}**", c.section]
            for c in sorted(claims, key=_paper_order)]
    return markdown_table(["paper", "claim", "paper's figure", "measured", "reproduce with", "verdict",
                           "section"], rows)


#: What a section's folded part is called (:func:`fold_section`).
DETAILS_SUMMARY = "The method, the full tables, the commands and the caveats"
#: The longest paragraph a reader sees before opening a section's details (words).
OPEN_WORDS = 120
_IMAGE = re.compile(r"^!\[[^\]]*\]\(([^)]+)\)\s*$", flags=re.MULTILINE)


def claims_finding(claims: list[Claim]) -> str:
    """The verdicts of ``claims`` in one sentence: "Fig. 3a, the particle method's A12 follows the
    exact Eq. 46: **holds**; ...", or "" when there are none."""
    if not claims:
        return ""
    held = sum(c.verdict == "holds" for c in claims)
    parts = "; ".join(f"{c.item}, {c.statement}: **{c.verdict}**" for c in sorted(claims, key=_paper_order))
    return f"{held} of {len(claims)} of the paper's claims measured here hold. {parts[0].upper()}{parts[1:]}."


def section_verdict(claims: list[Claim]) -> str:
    """A section's verdict for the contents list: how many of its claims hold, or that it has none."""
    if not claims:
        return "a study without a claim of the paper"
    held = sum(c.verdict == "holds" for c in claims)
    return f"{held} of {len(claims)} claims hold"


def fold_section(text: "str | SectionText", claims: list[Claim]) -> tuple[str, str, str | None]:
    """A section's Markdown for a reader in a hurry: ``(markdown, finding, figure)``.

    The section opens with its finding (the one it gives, else :func:`claims_finding`) and its
    first figure; everything else (the method, the full tables, the captions, the commands and the
    caveats) follows in a ``<details>`` block that GitHub and browsers render closed, so that
    nothing is lost and nothing long is in the way.  ``figure`` is the first image's file (``None``
    if the section has none), shown open and taken out of the folded body.
    """
    body, finding = (text.body, text.finding) if isinstance(text, SectionText) else (text, "")
    finding = finding.strip() or claims_finding(claims)
    match = _IMAGE.search(body)
    figure = match.group(1) if match else None
    if match:
        body = body[:match.start()] + body[match.end():]
    opened = [f"**Finding.** {finding}" if finding else "", f"![{figure}]({figure})" if figure else ""]
    folded = (f"<details>\n<summary>{DETAILS_SUMMARY}</summary>\n\n{body.strip()}\n\n</details>\n")
    return "\n\n".join(part for part in opened if part) + "\n\n" + folded, finding, figure


def open_paragraphs(markdown: str) -> list[str]:
    """The paragraphs of ``markdown`` outside its ``<details>`` blocks and its tables, a list's items
    one by one (for the length rule, :data:`OPEN_WORDS`)."""
    outside = re.sub(r"<details>.*?</details>", "", markdown, flags=re.DOTALL)
    blocks = [p.strip() for p in re.split(r"\n\s*\n", outside) if p.strip() and not p.lstrip().startswith("|")]
    # A list's items are read one by one: each is a paragraph of its own.
    return [item.strip() for block in blocks
            for item in (re.split(r"\n(?=- )", block) if block.startswith("- ") else [block])]


def open_tables(markdown: str) -> list[list[str]]:
    """The header cells of every table of ``markdown`` outside its ``<details>`` blocks."""
    outside = re.sub(r"<details>.*?</details>", "", markdown, flags=re.DOTALL)
    lines = outside.splitlines()
    return [[c.strip() for c in re.split(r"(?<!\\)\|", line.strip()[1:-1])]
            for line, below in zip(lines, lines[1:] + [""])
            if line.startswith("|") and re.match(r"^\|(\s*:?-+:?\s*\|)+\s*$", below)]


def section(name: str, title: str, order: int) -> Callable:
    """Register ``build(out_dir, quick)`` as a report section; it returns the section's Markdown, or a
    :class:`SectionText` with its finding beside it (:func:`fold_section`)."""

    def decorate(build: Callable[[Path, bool], str]) -> Callable[[Path, bool], str]:
        SECTIONS[name] = Section(name, title, order, build)
        return build

    return decorate


def save_table(out: Path, name: str, columns: dict[str, np.ndarray | list]) -> str:
    """Write equal-length ``columns`` as ``out/name.csv``; return the file name."""
    keys = list(columns)
    rows = zip(*(np.asarray(columns[k]).tolist() for k in keys))
    with open(out / f"{name}.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(keys)
        for row in rows:
            writer.writerow([f"{v:.12g}" if isinstance(v, float) else v for v in row])
    return f"{name}.csv"


def save_figure(fig, out: Path, name: str) -> str:
    """Save a matplotlib figure as ``out/name.png`` and close it; return the file name."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(out / f"{name}.png", dpi=120)
    plt.close(fig)
    return f"{name}.png"


def figure_block(png: str, csv_name: str, caption: str) -> str:
    """Markdown for a figure, its table and the sentence saying what to conclude."""
    return f"![{png}]({png})\n\n{caption} (table: [{csv_name}]({csv_name}))\n"


def publish(out: Path, name: str, fig, columns: dict, caption: str, header: list[str], rows: list[list]) -> str:
    """Save ``fig`` and ``columns`` as ``name.png`` / ``name.csv``; return their Markdown with a summary table."""
    png, csv_name = save_figure(fig, out, name), save_table(out, name, columns)
    return figure_block(png, csv_name, caption) + "\n" + markdown_table(header, rows)


def number(x: float | None, digits: int = 3) -> str:
    """``x`` to ``digits`` significant figures for a table's cell or a finding, or "—" where it is
    missing or not finite (a failed run's)."""
    return "—" if x is None or not np.isfinite(x) else f"{x:.{digits}g}"


def percent(x: float, digits: int = 1) -> str:
    """``x`` as a percentage with ``digits`` decimals, or "—" where it is not finite."""
    return "—" if not np.isfinite(x) else f"{x:.{digits}%}"


def markdown_table(header: list[str], rows: list[list]) -> str:
    """A small Markdown table; floats in scientific notation."""
    def fmt(v):
        # A '|' inside a cell (|U_r - series|) would end it.
        return f"{v:.3e}" if isinstance(v, float) else str(v).replace("|", "\\|")

    lines = ["| " + " | ".join(fmt(h) for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


#: The heading of the report's summary, which :func:`summary_block` looks for.
SUMMARY_HEADING = "## Summary: the paper's claims"
#: The markers of the README's block that :func:`update_claims_block` rewrites.
CLAIMS_START = "<!-- claims:start (written by `make report`; edits inside are overwritten) -->"
CLAIMS_END = "<!-- claims:end -->"


def summary_block(report_text: str) -> str:
    """The report's summary section (its sentence and its table of claims), without the heading.

    Parameters
    ----------
    report_text : str
        The text of a report's ``README.md``.

    Raises
    ------
    ValueError
        If the report has no summary section.
    """
    if SUMMARY_HEADING not in report_text:
        raise ValueError(f"the report has no '{SUMMARY_HEADING}' section")
    return report_text.split(SUMMARY_HEADING, 1)[1].split("\n## ", 1)[0].strip() + "\n"


def table_columns(block: str, columns: tuple[str, ...]) -> str:
    """The first Markdown table of ``block`` with only the named ``columns``, in that order.

    The README shows the summary's table in this short form (the paper's item, the claim and the
    verdict), which keeps it small; the report keeps every column.
    Cells are split at unescaped ``|`` only (:func:`markdown_table` escapes those inside a cell).

    Raises
    ------
    ValueError
        If ``block`` has no table, or the table lacks one of ``columns``.
    """
    rows = [line for line in block.splitlines() if line.startswith("|")]
    if len(rows) < 2:
        raise ValueError("no Markdown table in the block")

    def cells(line: str) -> list[str]:
        return [c.strip() for c in re.split(r"(?<!\\)\|", line.strip()[1:-1])]

    header = cells(rows[0])
    missing = [c for c in columns if c not in header]
    if missing:
        raise ValueError(f"the table has no column {missing[0]!r}; it has {header}")
    keep = [header.index(c) for c in columns]
    body = [[cells(line)[k] for k in keep] for line in rows[2:]]
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in body]) + "\n"


def update_claims_block(readme_text: str, block: str, *, source: str = "") -> str:
    """``readme_text`` with the text between :data:`CLAIMS_START` and :data:`CLAIMS_END` replaced.

    Parameters
    ----------
    readme_text : str
        The README, holding both markers once, in that order.
    block : str
        The new content (:func:`summary_block` of a report).
    source : str, optional
        A line naming where the block comes from, written first.

    Raises
    ------
    ValueError
        If a marker is missing, repeated or out of order: rewriting around a broken block
        would lose the README's text instead.
    """
    starts, ends = readme_text.count(CLAIMS_START), readme_text.count(CLAIMS_END)
    if starts != 1 or ends != 1 or readme_text.index(CLAIMS_START) > readme_text.index(CLAIMS_END):
        raise ValueError(f"the README needs exactly one '{CLAIMS_START}' followed by one '{CLAIMS_END}'")
    before, rest = readme_text.split(CLAIMS_START)
    after = rest.split(CLAIMS_END)[1]
    inner = (f"{source}\n\n" if source else "") + block.strip() + "\n"
    return f"{before}{CLAIMS_START}\n{inner}{CLAIMS_END}{after}"
