"""The verification report: Markdown, PNG figures and the table behind each.

Each study module in :mod:`comparisons.studies` registers a section with
:func:`~comparisons.reporting.section`; :func:`write_report` runs them in order and writes
``OUT/README.md``.  Like a run, the report is written into a temporary folder
and renamed into place only when every section has succeeded.

While it builds, a section states the paper's claims it measures with
:func:`~comparisons.reporting.claim`; the report opens with the table of all of them, each with the
paper's figure, the measured one, the command that reproduces it and a
verdict.  Expensive results go through :mod:`comparisons.cache`, so a re-run
of an unchanged tree only redraws.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

from comparisons.output import atomic_folder, version
from comparisons.webpage import write_page
# The building blocks moved below the studies (no import circle); kept importable from here.
from comparisons.reporting import (CLAIMS, SECTIONS, VERDICTS, Claim, Section, claim,  # noqa: F401
                                   figure_block, fold_section, markdown_table, publish, save_figure, save_table,
                                   section, section_verdict, summary_table)


@contextmanager
def _transits(quick: bool) -> Iterator[None]:
    """The full report's transits on every core from the start (the sections that know theirs
    up front: :class:`comparisons.studies.channel.TransitPool`); nothing when quick, whose
    transits run serially inside the test suite.

    The cell relaxing in free fluid computes in the report's own process, after the transits: its
    runs are queued in the pool behind them (:meth:`~comparisons.studies.channel.TransitPool.prefetch_calls`),
    so that the workers, idle once the transits are done, take them while the report's process is
    still on the sections before (measured with ``docs/report_timeline.py``: ``docs/benchmarks.md``,
    "The cold report").

    While the pool runs, the report's own process keeps one BLAS thread (and one thread of the
    compiled kernels, :func:`lagrangian.compiled.kernel_threads`): its sections share
    the cores with the pool's workers, and a second BLAS thread then spins on a core a worker
    is using, slowing both the section and the transit beside it (measured in
    ``docs/benchmarks.md``, "The report's own process").
    """
    if quick:
        yield
        return
    from threadpoolctl import threadpool_limits

    from comparisons import cache
    from comparisons.studies import (blocking, bretherton, cell_relaxation, channel, converged, drive, membrane,
                                     readings)
    from lagrangian.compiled import kernel_threads

    points = (channel.transit_points(quick) + membrane.transit_points(quick) + readings.transit_points(quick)
              + bretherton.transit_points(quick) + converged.transit_points(quick) + blocking.transit_points(quick)
              + drive.transit_points(quick))
    with threadpool_limits(1, user_api="blas"), kernel_threads(1), channel.transit_pool(points) as pool:
        pool.prefetch_calls(cell_relaxation.prefetch_calls(quick))
        previous, cache.ACTIVE.pending = cache.ACTIVE.pending, pool.claim
        try:
            yield
        finally:
            cache.ACTIVE.pending = previous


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
        with _transits(quick), atomic_folder(out) as staging:
            sections, found = [], []
            for sec in sorted(SECTIONS.values(), key=lambda s: s.order):
                start, first = time.perf_counter(), len(CLAIMS)
                bars.begin(sec.name, sec.title)
                text = sec.build(staging, quick)
                bars.end()
                CLAIMS[first:] = [replace(c, section=sec.title.split(" (")[0]) for c in CLAIMS[first:]]
                folded, finding, figure = fold_section(text, CLAIMS[first:])
                found.append((sec, finding, figure, section_verdict(CLAIMS[first:])))
                sections.append(f"## {sec.title}\n\n{folded}\n_Section computed in "
                                f"{time.perf_counter() - start:.1f} s._\n")
            reuse = (f"{store.hits} of {store.hits + store.misses} results reused from `{cache}`"
                     if cache else "no cache")
            held = sum(c.verdict == "holds" for c in CLAIMS)
            parts = [
                "# pvcell verification report\n",
                f"Code version `{version()}` (source hash `{results.code_version()}`, dependencies' hash "
                f"`{results.environment_version()}`: "
                f"{', '.join(f'{k} {v}' for k, v in results.environment().items())}); "
                f"{'quick (coarse) settings' if quick else 'full settings'}; {reuse}; "
                f"written {time.strftime('%Y-%m-%d %H:%M:%S')} in {time.perf_counter() - start_all:.0f} s.\n",
                "## Summary: the paper's claims\n",
                f"Every claim of the paper this report measures, {held} of {len(CLAIMS)} holding. The measured "
                "figure comes from the section named in the last column, where its figure and table are; "
                "the command reproduces it on its own, to the last digit on the same installation: a run "
                "gives the same numbers every time and whatever its output interval (the cell's claim is "
                "checked so by the tests).\n",
                summary_table(CLAIMS),
                *front_page(found),
                *sections,
            ]
            (staging / "README.md").write_text("\n".join(parts))
            write_page(staging / "README.md")
    finally:
        results.use(previous)
    bars.close(f"pvcell report: wrote {out / 'README.md'} and index.html in {time.perf_counter() - start_all:.0f} s; "
               f"{held} of {len(CLAIMS)} claims hold")
    return out / "README.md"


def front_page(found: list[tuple[Section, str, str | None, str]]) -> list[str]:
    """The report's front page after its claims table: what each section found, with its figure,
    then the contents with each section's verdict (``found``: each section with its finding, its
    first figure and its verdict, :func:`~comparisons.reporting.fold_section`)."""
    from mdit_py_plugins.anchors.index import slugify

    findings = ["## What the report found\n",
                "Each section's finding and its first figure; the section below has the method, the full "
                "tables and the commands.\n"]
    for sec, finding, figure, _ in found:
        if not finding:
            continue
        findings.append(f"**[{sec.title}](#{slugify(sec.title)}).** {finding}\n")
        if figure:
            findings.append(f"![{figure}]({figure})\n")
    contents = ["## Contents\n"] + [f"- [{sec.title}](#{slugify(sec.title)}): {verdict}"
                                     for sec, _, _, verdict in found]
    return findings + ["\n".join(contents) + "\n"]
