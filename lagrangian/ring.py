"""A closed polygon's neighbours: each vertex's next and previous one along the ring.

``following(a)[j] = a[j + 1]`` and ``preceding(a)[j] = a[j - 1]``, indices modulo
``len(a)``, over the first axis: ``np.roll(a, -1, axis=0)`` and ``np.roll(a, 1, axis=0)``,
the same values bit for bit (both only move data).  A right-hand side of the cell in the
channel shifts its membrane's rings many times, on arrays of a few dozen rows, where
``np.roll``'s generic path (its axis normalisation and index arithmetic) costs several times
two slices joined: cProfile of ``pvcell run channel --set t_end=0.02 --set integrator=rkf45
--set step_extremes=false`` shows the share (``docs/benchmarks.md``, "The cold report").
"""

from __future__ import annotations

import numpy as np


def following(a: np.ndarray) -> np.ndarray:
    """Each entry's successor along the ring (first axis): ``np.roll(a, -1, axis=0)``."""
    return np.concatenate((a[1:], a[:1]))


def preceding(a: np.ndarray) -> np.ndarray:
    """Each entry's predecessor along the ring (first axis): ``np.roll(a, 1, axis=0)``."""
    return np.concatenate((a[-1:], a[:-1]))
