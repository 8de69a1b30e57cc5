"""A threshold found by bisection over runs, with a bracket that stays true.

The blocking pressure :math:`\\Delta P_c` is the largest drive at which the cell
does not pass by ``t_end`` (:mod:`comparisons.menisci` has the membrane-only
body's exact value).  Passing is taken as monotone in the drive: a cell that
passes at ``ΔP`` passes at every larger one.  :func:`refine` narrows a bracket
``[lower, upper]`` (``lower`` does not pass, ``upper`` does) by trying
``per_round`` evenly spaced values inside it each round, all at once (a sweep's
executor runs them side by side: ``per_round`` = the workers, and the bracket
shrinks ``per_round + 1``-fold a round), until it is narrower than ``rel_tol``
of its upper end.

The bracket is rebuilt from every outcome after each round, never updated
in place: ``upper`` is the smallest value that passed, ``lower`` the largest
that did not among those below it.  A value that did not pass above one that
did breaks the monotone assumption: the bracket is still reported, flagged
``monotone = False``, with the outcomes, so that the reader sees the pair.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

#: Significant digits of every value tried: a value is also a run's parameter, and a short decimal
#: gives the run's cache key and the printed command the same number.
DIGITS = 6


class BracketError(ValueError):
    """The two ends given do not bracket the threshold."""


@dataclass(frozen=True)
class Bracket:
    """The threshold's bracket and every outcome behind it.

    Attributes
    ----------
    lower, upper : float
        The largest value that did not pass below ``upper``; the smallest that passed.
    tried : tuple of (float, bool)
        Every value tried and whether the run passed, in the order tried.
    rounds : int
        Rounds of interior values after the two ends.
    """

    lower: float
    upper: float
    tried: tuple[tuple[float, bool], ...]
    rounds: int

    @property
    def value(self) -> float:
        """The bracket's middle, the threshold's estimate."""
        return 0.5 * (self.lower + self.upper)

    @property
    def half_width(self) -> float:
        """Half the bracket: the estimate's largest error, under monotone passing."""
        return 0.5 * (self.upper - self.lower)

    @property
    def relative_width(self) -> float:
        return (self.upper - self.lower) / self.upper

    @property
    def monotone(self) -> bool:
        """Whether no value above ``upper`` failed to pass."""
        return not any(v > self.upper and not passed for v, passed in self.tried)


def rounded(value: float) -> float:
    """``value`` to :data:`DIGITS` significant digits, as every value tried is (a run's cache key)."""
    return float(f"{value:.{DIGITS}g}")


def bracket_of(tried: Sequence[tuple[float, bool]], rounds: int = 0) -> Bracket:
    """The bracket that the outcomes ``tried`` give (module doc)."""
    passing = [v for v, passed in tried if passed]
    if not passing:
        raise BracketError("no value tried passes: raise the upper end")
    upper = min(passing)
    below = [v for v, passed in tried if not passed and v < upper]
    if not below:
        raise BracketError(f"every value tried passes down to {upper:g}: lower the lower end")
    return Bracket(lower=max(below), upper=upper, tried=tuple(tried), rounds=rounds)


def refine(passes: Callable[[Sequence[float]], Sequence[bool]], lower: float, upper: float, *,
           rel_tol: float = 0.01, per_round: int = 1, max_rounds: int = 30, widen: float = 1.0,
           max_widenings: int = 4) -> Bracket:
    """Narrow ``[lower, upper]`` until it is within ``rel_tol`` of ``upper``.

    Parameters
    ----------
    passes : callable
        ``passes(values)`` runs every value (at once, if it can) and says for each
        whether the cell passed.
    lower, upper : float
        The ends: ``lower`` must not pass, ``upper`` must (checked first, by running both).
    rel_tol : float
        The bracket's width at which to stop, relative to its upper end.
    per_round : int
        Interior values a round (the workers that run them side by side).
    max_rounds : int
        A ceiling on the rounds (each ``per_round + 1``-fold narrower).
    widen : float
        Above 1, ends that do not bracket are moved out instead of refused: a ``lower`` that
        passes becomes the new ``upper`` and ``lower / widen`` is tried, an ``upper`` that does
        not pass the new ``lower`` and ``upper * widen`` tried, at most ``max_widenings`` times
        (ends guessed from a coarser level or from an exact value that the run misses by more
        than the guess allowed).

    Raises
    ------
    BracketError
        ``lower >= upper``, or the ends do not bracket (after the widenings): ``lower`` passes or
        ``upper`` does not.
    """
    if not 0.0 < rel_tol < 1.0 or per_round < 1:
        raise ValueError(f"rel_tol must be in (0, 1) and per_round at least 1, got {rel_tol}, {per_round}")
    lower, upper = rounded(lower), rounded(upper)
    if not lower < upper:
        raise BracketError(f"the lower end {lower:g} is not below the upper end {upper:g}")
    tried = list(zip((lower, upper), passes([lower, upper])))
    for _ in range(max_widenings if widen > 1.0 else 0):
        lowest, highest = min(tried), max(tried)
        if lowest[1]:  # the lowest value tried passes: the threshold is below it
            value = rounded(lowest[0] / widen)
        elif not highest[1]:  # the highest does not: the threshold is above it
            value = rounded(highest[0] * widen)
        else:
            break
        tried += list(zip([value], passes([value])))
    lowest, highest = min(tried), max(tried)
    if lowest[1]:
        raise BracketError(f"the cell passes at the lower end {lowest[0]:g}: lower it")
    if not highest[1]:
        raise BracketError(f"the cell does not pass at the upper end {highest[0]:g}: raise it")
    current = bracket_of(tried)
    rounds = 0
    while current.relative_width > rel_tol and rounds < max_rounds:
        step = (current.upper - current.lower) / (per_round + 1)
        values = sorted({rounded(current.lower + step * (i + 1)) for i in range(per_round)}
                        - {v for v, _ in tried})
        if not values:
            break  # the bracket is as narrow as DIGITS can write
        tried += list(zip(values, passes(values)))
        rounds += 1
        current = bracket_of(tried, rounds)
    return current


#: The result field that says whether a run passed, and its value when it did (the channel's
#: ``status``: ``docs/result-contract.md``).
PASSED_FIELD, PASSED_VALUE = "status", "passed"
#: The columns of ``bisection.csv`` after the bisected key: what each run gave.
COLUMNS = ("passed", "status", "message", "transit_time_min", "rear_x_final", "rear_speed_final",
           "wall_penetration_max", "area_drift", "wall_time_s", "id")


def run_passed(record: dict) -> bool:
    """Whether a sweep point's run passed (its result's ``status``)."""
    return record.get("extra", {}).get(PASSED_FIELD) == PASSED_VALUE


class RunFailed(RuntimeError):
    """A run of the bisection ended in a numerical failure or an error: it neither passed nor lodged."""


def bisect_sweep(scene: str, method: str | None, key: str, lower: float, upper: float,
                 fixed: dict[str, str], out, make_executor, *, rel_tol: float = 0.01, per_round: int = 1,
                 fresh: bool = False, check=None, quiet: bool = True) -> tuple[Bracket, dict[float, dict]]:
    """:func:`refine` on ``key`` with the sweep's runs: each round's values are one sweep.

    The points go through :func:`comparisons.sweep.execute` into ``out/points`` as any sweep's do
    (a rerun reuses them, an interrupted bisection resumes, ``make_executor`` may be a Dask
    cluster's), and ``out/bisection.csv`` lists every value tried, in order of the value.
    Unless ``quiet``, a bar on stderr counts the runs, the bracket so far in its label.

    Raises
    ------
    RunFailed
        A run failed numerically or in an error (no outcome to bisect on), or the executor lost it.
    BracketError
        The ends do not bracket the threshold.
    """
    from pathlib import Path

    from comparisons import sweep

    from tqdm import tqdm

    out = Path(out)
    (out / "points").mkdir(parents=True, exist_ok=True)
    records: dict[float, dict] = {}
    bar = tqdm(desc=f"{scene} {key} in [{lower:g}, {upper:g}]", unit="run", disable=quiet or None)

    def passes(values: Sequence[float]) -> list[bool]:
        plan = sweep.plan_sweep(scene, method, {key: [repr(v) for v in values]}, fixed, check=check)
        todo = sweep.pending(plan, out, fresh)
        bar.update(len(values) - len(todo))
        if todo:
            executor = make_executor(len(todo))
            try:
                outcome = sweep.execute(plan, out, executor, todo, on_done=lambda point, record: bar.update())
            except BaseException:
                sweep._stop(executor)
                raise
            executor.shutdown(wait=True)
            if outcome.unfinished:
                raise RunFailed(f"a run did not complete: {outcome.unfinished[0]}")
        flags = []
        for value, point in zip(values, plan.points):
            record = sweep.load_point(out, point)
            if record is None or record.get("status") != "ok":
                status = "missing" if record is None else record["status"]
                raise RunFailed(f"{key}={value:g} {status}: {'' if record is None else record['message']}")
            records[value] = record
            flags.append(run_passed(record))
        write_table(out, key, records)  # after every round: the table so far survives an interrupt
        try:
            now = bracket_of([(v, run_passed(r)) for v, r in records.items()])
            bar.set_description_str(f"{scene} {key} in [{now.lower:g}, {now.upper:g}]")
        except BracketError:
            pass  # the ends do not bracket: refine says so
        return flags

    try:
        bracket = refine(passes, lower, upper, rel_tol=rel_tol, per_round=per_round)
    finally:
        bar.close()
        write_table(out, key, records)
    return bracket, records


def write_table(out, key: str, records: dict[float, dict]) -> None:
    """``out/bisection.csv``: every value tried and what its run gave, by value."""
    import csv
    import io
    from pathlib import Path

    from comparisons.cache import atomic_write_bytes

    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow([key, *COLUMNS])
    for value in sorted(records):
        record = records[value]
        extra = record.get("extra", {})
        row = {"passed": run_passed(record), **extra,
               **{k: record.get(k) for k in ("message", "wall_time_s", "id")}}
        writer.writerow([repr(value), *("" if row.get(c) is None else row.get(c) for c in COLUMNS)])
    atomic_write_bytes(Path(out) / "bisection.csv", buffer.getvalue().encode())
