"""The verification report: Markdown, PNG figures and the table behind each.

Each study module in :mod:`comparisons.studies` registers a section with
:func:`section`; :func:`write_report` runs them in order and writes
``OUT/README.md``.  Like a run, the report is written into a temporary folder
and renamed into place only when every section has succeeded.

While it builds, a section states the paper's claims it measures with
:func:`claim`; the report opens with the table of all of them, each with the
paper's figure, the measured one, the command that reproduces it and a
verdict.  Expensive results go through :mod:`comparisons.cache`, so a re-run
of an unchanged tree only redraws.
"""

from __future__ import annotations

import csv
import re
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np

from comparisons.output import atomic_folder, version


@dataclass(frozen=True)
class Section:
    name: str
    title: str
    order: int
    build: Callable[[Path, bool], str]


SECTIONS: dict[str, Section] = {}

#: The verdicts a claim can get.
VERDICTS = ("holds", "holds in part", "does not hold")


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
        return (2, 0.0, c.item)
    kind, number, rest = match.groups()
    return (0 if kind == "Fig" else 1, float(number.rstrip(".")), rest)


def summary_table(claims: list[Claim]) -> str:
    """The report's opening table: one row per claim, in the order of the paper's items."""
    rows = [[c.item, c.statement, c.paper, c.measured, f"`{c.command}`", f"**{c.verdict}**", c.section]
            for c in sorted(claims, key=_paper_order)]
    return markdown_table(["paper", "claim", "paper's figure", "measured", "reproduce with", "verdict",
                           "section"], rows)


def section(name: str, title: str, order: int) -> Callable:
    """Register ``build(out_dir, quick) -> markdown`` as a report section."""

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


def markdown_table(header: list[str], rows: list[list]) -> str:
    """A small Markdown table; floats in scientific notation."""
    def fmt(v):
        # A '|' inside a cell (|U_r - series|) would end it.
        return f"{v:.3e}" if isinstance(v, float) else str(v).replace("|", "\\|")

    lines = ["| " + " | ".join(fmt(h) for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def write_report(out: Path, *, quick: bool = False, cache: Path | None = None, fresh: bool = False,
                 progress: bool = False) -> Path:
    """Run every registered section and write ``out/README.md``.

    Parameters
    ----------
    out : Path
        The report folder (replaced whole on success).
    quick : bool
        Coarse settings, for the test suite.
    cache : Path, optional
        Folder of reusable results (:mod:`comparisons.cache`); ``None`` computes everything.
    fresh : bool
        Recompute every result (and overwrite its cache entry).
    progress : bool
        Show on stderr which section runs and how many of its runs are done, cached or
        failed (:mod:`comparisons.progress`), and end with the report's path and how many
        claims hold.
    """
    import matplotlib

    matplotlib.use("Agg")
    import comparisons.studies  # noqa: F401  (registers the sections)
    from comparisons import cache as results

    out = Path(out)
    from comparisons.progress import HINTS, ReportProgress

    folder = Path(cache) / ("quick" if quick else "full") if cache else None
    bars = ReportProgress(sys.stderr if progress else None, hints=folder / HINTS if folder else None)
    store = results.Cache(folder=folder, fresh=fresh, observer=bars)
    previous = results.use(store)
    CLAIMS.clear()
    start_all = time.perf_counter()
    try:
        with atomic_folder(out) as staging:
            sections = []
            for sec in sorted(SECTIONS.values(), key=lambda s: s.order):
                start, first = time.perf_counter(), len(CLAIMS)
                bars.begin(sec.name, sec.title)
                body = sec.build(staging, quick)
                bars.end()
                CLAIMS[first:] = [replace(c, section=sec.title.split(" (")[0]) for c in CLAIMS[first:]]
                sections.append(f"## {sec.title}\n\n{body}\n_Section computed in {time.perf_counter() - start:.1f} s._\n")
            reuse = (f"{store.hits} of {store.hits + store.misses} results reused from `{cache}`"
                     if cache else "no cache")
            held = sum(c.verdict == "holds" for c in CLAIMS)
            parts = [
                "# pvcell verification report\n",
                f"Code version `{version()}` (source hash `{results.code_version()}`); "
                f"{'quick (coarse) settings' if quick else 'full settings'}; {reuse}; "
                f"written {time.strftime('%Y-%m-%d %H:%M:%S')} in {time.perf_counter() - start_all:.0f} s.\n",
                "## Summary: the paper's claims\n",
                f"Every claim of the paper this report measures, {held} of {len(CLAIMS)} holding. The measured "
                "figure comes from the section named in the last column, where its figure and table are; "
                "the command reproduces it on its own.\n",
                summary_table(CLAIMS),
                *sections,
            ]
            (staging / "README.md").write_text("\n".join(parts))
    finally:
        results.use(previous)
    bars.close(f"pvcell report: wrote {out / 'README.md'} in {time.perf_counter() - start_all:.0f} s; "
               f"{held} of {len(CLAIMS)} claims hold")
    return out / "README.md"
