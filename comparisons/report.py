"""The verification report: Markdown, PNG figures and the table behind each.

Each study module in :mod:`comparisons.studies` registers a section with
:func:`section`; :func:`write_report` runs them in order and writes
``OUT/README.md``.  Like a run, the report is written into a temporary folder
and renamed into place only when every section has succeeded.
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass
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
        return f"{v:.3e}" if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def write_report(out: Path, *, quick: bool = False) -> Path:
    """Run every registered section and write ``out/README.md``."""
    import matplotlib

    matplotlib.use("Agg")
    import comparisons.studies  # noqa: F401  (registers the sections)

    out = Path(out)
    with atomic_folder(out) as staging:
        parts = [
            "# pvcell verification report\n",
            f"Code version `{version()}`; {'quick (coarse) settings' if quick else 'full settings'}; "
            f"written {time.strftime('%Y-%m-%d %H:%M:%S')}.\n",
        ]
        for sec in sorted(SECTIONS.values(), key=lambda s: s.order):
            start = time.perf_counter()
            body = sec.build(staging, quick)
            parts.append(f"## {sec.title}\n\n{body}\n_Section computed in {time.perf_counter() - start:.1f} s._\n")
        (staging / "README.md").write_text("\n".join(parts))
    return out / "README.md"
