"""What the report is doing, on stderr: one tqdm bar per section (``pvcell report``).

A section's runs are the expensive results it asks the cache for
(:mod:`comparisons.cache`: every ``memo`` call and every transit of the
cell's pool).  Each lookup tells the :class:`ReportProgress`:

* a hit is a run **cached**;
* a miss is one more run to do (the bar's total grows by one);
* a stored result is a run **done**, or **failed** when it is a recorded
  numerical failure (a transit's ``{"failure": ...}``).

A section only learns of its runs as it reaches them, so a first report's
totals grow while it runs; the report keeps each section's count and time in
``progress.json`` beside its cache, and the next report starts each bar at
that count, so that tqdm's estimate of the time left covers the whole
section.  ``--quiet`` turns the bars off.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any, TextIO

#: The file, in the cache folder, that keeps each section's run count from the last report.
HINTS = "progress.json"


def is_failure(value: Any) -> bool:
    """Whether a stored result is a recorded failure (the cell pool's ``{"failure": ...}``)."""
    return isinstance(value, dict) and "failure" in value


class ReportProgress:
    """The bars of one report; a :class:`comparisons.cache.Cache` observer.

    Parameters
    ----------
    stream : file, optional
        Where the bars go (stderr by default); ``None`` is silent.
    hints : Path, optional
        The ``progress.json`` of an earlier report (read if it exists, rewritten by :meth:`close`).
    """

    def __init__(self, stream: TextIO | None = sys.stderr, hints: Path | None = None) -> None:
        self.stream, self.hints_path = stream, hints
        self.hints: dict[str, dict] = {}
        if hints is not None and hints.exists():
            try:
                self.hints = json.loads(hints.read_text())
            except (OSError, ValueError):
                self.hints = {}
        self.measured: dict[str, dict] = {}
        self.bar = None
        self.name = None
        self.counts = {"done": 0, "cached": 0, "failed": 0}
        self.total = 0
        self.start = time.perf_counter()

    # The section's life.
    def begin(self, name: str, title: str) -> None:
        """Open the bar of section ``name``."""
        self.name, self.counts, self.total = name, {"done": 0, "cached": 0, "failed": 0}, 0
        self.start = time.perf_counter()
        if self.stream is None:
            return
        from tqdm import tqdm

        expected = int(self.hints.get(name, {}).get("runs", 0))
        interactive = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.bar = tqdm(total=expected or None, desc=title.split(" (")[0], unit="run", file=self.stream,
                        mininterval=0.5 if interactive else 15.0, dynamic_ncols=True, leave=True,
                        bar_format="{desc}: {n_fmt}/{total_fmt} runs{postfix} [{elapsed}<{remaining}]")
        self._postfix(refresh=True)

    def end(self) -> None:
        """Close the section's bar and keep its count for the next report."""
        runs = sum(self.counts.values())
        self.measured[self.name] = {"runs": runs, "seconds": round(time.perf_counter() - self.start, 1)}
        if self.bar is not None:
            self.bar.total = max(runs, 1)
            self.bar.n = runs
            self._postfix(refresh=True)
            self.bar.close()
            self.bar = None

    def close(self, line: str | None = None) -> None:
        """Write the hints for the next report and, unless silent, the closing ``line``."""
        if self.hints_path is not None:
            try:
                self.hints_path.parent.mkdir(parents=True, exist_ok=True)
                self.hints_path.write_text(json.dumps({**self.hints, **self.measured}, indent=1) + "\n")
            except OSError:
                pass  # the hints only improve the next estimate
        if line is not None and self.stream is not None:
            self.stream.write(line + "\n")
            self.stream.flush()

    # Cache events.
    def __call__(self, event: str, value: Any = None) -> None:
        """``event``: ``"hit"``, ``"miss"`` or ``"store"`` (with the stored ``value``)."""
        from comparisons.interrupts import check

        check()  # between runs: an interrupt swallowed during the last one ends the report here
        if self.name is None:
            return
        if event == "hit":
            self.counts["cached"] += 1
            self.total += 1
        elif event == "miss":
            self.total += 1
        elif event == "store":
            self.counts["failed" if is_failure(value) else "done"] += 1
        if self.bar is not None:
            finished = sum(self.counts.values())
            if self.bar.total is None or self.total > self.bar.total:
                self.bar.total = self.total
            self._postfix(refresh=False)
            self.bar.update(finished - self.bar.n)  # redraws at most every mininterval

    def _postfix(self, refresh: bool) -> None:
        c = self.counts
        self.bar.set_postfix_str(f"done {c['done']}, cached {c['cached']}, failed {c['failed']}", refresh=refresh)


def close_open_bars() -> None:
    """Close every tqdm bar still open: a section or a run cut short by an interrupt never reached its
    bar's ``close``, and the bar's finalizer would print its last refresh at exit, below the CLI's
    one-line message.  Closed here, before the message, that refresh comes first.  (tqdm keeps its
    open bars in ``tqdm._instances``; nothing if tqdm was never imported.)"""
    module = sys.modules.get("tqdm")
    if module is None:
        return
    for bar in list(getattr(module.tqdm, "_instances", ())):
        bar.close()
