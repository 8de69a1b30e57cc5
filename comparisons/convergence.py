"""Fitting convergence orders from errors measured at several resolutions, and extrapolating to zero."""

from __future__ import annotations

import math
from dataclasses import dataclass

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


def richardson(coarse: float, fine: float, order: float, ratio: float = 2.0) -> tuple[float, float]:
    """The limit of a quantity measured at a size and at ``1/ratio`` of it, converging at ``order``,
    and the correction's own size (the estimate of what is left of the fine value's error):
    ``fine + (fine - coarse)/(ratio^p - 1)``."""
    correction = (fine - coarse) / (ratio ** order - 1.0)
    return fine + correction, abs(correction)


@dataclass(frozen=True)
class Extrapolation:
    """A quantity at resolutions refined by one ratio, and the limit its changes point to.

    Attributes
    ----------
    h : tuple of float
        The resolutions, coarsest first.
    values : tuple of float
        The quantity at each.
    order : float
        The order fitted to the last two changes; nan when they do not fall monotonically (a change
        of sign, a change that grows, or a value missing), which no order describes.
    limit : float
        The Richardson limit from the two finest values at that order; without an order, the finest
        value itself.
    error : float
        The limit's own uncertainty: the Richardson correction, or without an order the last change
        (nothing shows that the error left is smaller).
    finest_change : float
        ``|v_n / v_{n-1} - 1|``: how much the finest refinement moved the quantity.
    """

    h: tuple[float, ...]
    values: tuple[float, ...]
    order: float
    limit: float
    error: float
    finest_change: float


def extrapolate(h, values) -> Extrapolation:
    """The :class:`Extrapolation` of ``values`` measured at ``h`` (at least three, one refinement ratio
    between each and the next).

    The order is ``log(d_1/d_2)/log(r)`` from the last two changes ``d`` and the ratio ``r``; a ladder
    of two gives the finest value with its change as the uncertainty.
    """
    h, values = tuple(float(x) for x in h), tuple(float(v) for v in values)
    if len(h) != len(values) or len(h) < 2:
        raise ValueError("extrapolate needs a value at each of at least two resolutions")
    finest_change = abs(values[-1] / values[-2] - 1.0)
    last = abs(values[-1] - values[-2])
    if len(h) >= 3 and np.all(np.isfinite(values)):
        d1, d2 = values[-2] - values[-3], values[-1] - values[-2]
        if d1 * d2 > 0.0 and abs(d2) < abs(d1):
            order = fit_order(np.array(h[-2:]), np.abs([d1, d2]))
            limit, error = richardson(values[-2], values[-1], order, ratio=h[-2] / h[-1])
            return Extrapolation(h, values, order, limit, error, finest_change)
    return Extrapolation(h, values, math.nan, values[-1], last, finest_change)
