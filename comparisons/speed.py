"""Speed against accuracy: Pareto fronts and the fastest configuration for a target error.

Every scene's report section charts its configurations (method, integrator,
resolution) as error against wall time; these helpers find the points no
other beats and answer the user's question "I need an error below e: what
do I run, and how long does it take?".
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from comparisons.reporting import markdown_table, publish


def pareto_front(cost, error) -> np.ndarray:
    """Boolean mask of the points no other point beats: none has both lower-or-equal
    ``cost`` and lower-or-equal ``error`` with at least one strictly lower."""
    cost, error = np.asarray(cost, dtype=float), np.asarray(error, dtype=float)
    no_worse = (cost[None, :] <= cost[:, None]) & (error[None, :] <= error[:, None])
    better = (cost[None, :] < cost[:, None]) | (error[None, :] < error[:, None])
    return ~np.any(no_worse & better, axis=1)


def fastest_for_targets(labels: Sequence[str], wall, error, targets: Sequence[float]) -> list[list]:
    """For each target error, the fastest configuration that reaches it.

    Returns
    -------
    list of rows ``[target, label, wall time, error]``; ``label`` is
    ``"none reaches it"`` (and the numbers are blank) when no point does.
    """
    wall, error = np.asarray(wall, dtype=float), np.asarray(error, dtype=float)
    rows = []
    for target in targets:
        ok = np.flatnonzero(np.isfinite(error) & (error <= target))
        if ok.size == 0:
            rows.append([float(target), "none reaches it", "", ""])
            continue
        k = ok[np.argmin(wall[ok])]
        rows.append([float(target), labels[k], float(wall[k]), float(error[k])])
    return rows


def decade_targets(error, n: int = 4) -> list[float]:
    """Up to ``n`` powers of ten spanning the measured errors, from the largest down."""
    error = np.asarray(error, dtype=float)
    error = error[np.isfinite(error) & (error > 0)]
    if error.size == 0:
        return []
    top, bottom = int(np.floor(np.log10(error.max()))), int(np.ceil(np.log10(error.min())))
    # No power of ten between the extremes: the one just above them all, which every point reaches.
    exponents = list(range(top, bottom - 1, -1)) or [bottom]
    step = max(1, int(np.ceil(len(exponents) / n)))
    return [10.0**e for e in exponents[::step]]


def speed_chart(out: Path, name: str, groups: Sequence[str], labels: Sequence[str], wall, error, *,
                error_label: str, caption: str, targets: Sequence[float] | None = None,
                extra_columns: dict | None = None) -> str:
    """Error against wall time (log-log), one colour per group, Pareto front marked, plus the
    fastest-for-target table; returns the Markdown (figure, CSV and both tables)."""
    import matplotlib.pyplot as plt

    wall, error = np.asarray(wall, dtype=float), np.asarray(error, dtype=float)
    front = pareto_front(wall, error)
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for group in dict.fromkeys(groups):
        mask = np.array([g == group for g in groups])
        order = np.argsort(wall[mask])
        ax.loglog(wall[mask][order], error[mask][order], "o-", ms=5, label=group)
    order = np.argsort(wall[front])
    ax.loglog(wall[front][order], error[front][order], "k:", lw=1.0, zorder=0, label="Pareto front")
    ax.loglog(wall[front], error[front], "o", mfc="none", mec="k", ms=11)
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel(error_label)
    ax.legend(fontsize=7)
    columns = {"group": list(groups), "configuration": list(labels), "wall_s": wall, "error": error,
               "on_pareto_front": front.tolist(), **(extra_columns or {})}
    targets = list(targets) if targets is not None else decade_targets(error)
    rows = fastest_for_targets(labels, wall, error, targets)
    front_rows = [[labels[k], float(wall[k]), float(error[k])] for k in np.flatnonzero(front)[order]]
    return (publish(out, name, fig, columns, caption, ["Pareto front: configuration", "wall time (s)", error_label],
                    front_rows)
            + "\nThe fastest configuration for each target error:\n\n"
            + markdown_table(["target error", "fastest configuration", "wall time (s)", "error"], rows))
