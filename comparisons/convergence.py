"""Fitting convergence orders from errors measured at several resolutions."""

from __future__ import annotations

import numpy as np


def fit_order(h: np.ndarray, error: np.ndarray) -> float:
    """Least-squares slope of ``log(error)`` against ``log(h)``.

    Parameters
    ----------
    h : array_like
        Resolutions (time steps or mesh sizes), at least two distinct values.
    error : array_like
        Positive errors at those resolutions.

    Returns
    -------
    float
        The fitted order ``p`` in ``error ≈ C h^p``.
    """
    h, error = np.asarray(h, dtype=float), np.asarray(error, dtype=float)
    if len(h) < 2 or np.any(error <= 0):
        raise ValueError("fit_order needs at least two resolutions with positive errors")
    slope, _ = np.polyfit(np.log(h), np.log(error), 1)
    return float(slope)
