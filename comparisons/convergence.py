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


#: The largest order :func:`extrapolate` accepts from a fit.  No quantity this project extrapolates
#: converges faster than second order in its resolution (the regularized Stokeslets' ε² in the bulk;
#: ε¹ wherever a wall or a film is within ε, and the transit's film at first order), so a fitted order
#: above two is a pre-asymptotic accident, whose Richardson correction would be too small.
MAX_ORDER = 2.0
#: How far the orders of successive triples of a ladder of four or more levels may differ for the
#: sequence to count as in its asymptotic range (:attr:`Extrapolation.stable`).
ORDER_STABILITY = 0.3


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
        The order fitted to the last two changes, capped at :data:`MAX_ORDER`; nan when they do not
        fall monotonically (a change of sign, a change that grows, or a value missing), which no
        order describes.
    limit : float
        The Richardson limit from the two finest values at that order; without an order, the finest
        value itself.
    error : float
        The limit's own uncertainty: the Richardson correction, widened to cover the limit at the
        expected order and its own correction when one is given (:func:`extrapolate`); without an
        order the last change (nothing shows that the error left is smaller).
    finest_change : float
        ``|v_n / v_{n-1} - 1|``: how much the finest refinement moved the quantity.
    fitted_order : float
        The order the last two changes give before the cap (nan as ``order``).
    expected_order : float
        The order the method should have, if given (else nan).
    expected_limit : float
        The Richardson limit at ``expected_order`` (nan without one).
    orders : tuple of float
        With four levels or more, the order of each successive triple, coarsest first (one per
        triple; empty with fewer levels).
    stable : bool or None
        With four levels or more, whether those orders agree within :data:`ORDER_STABILITY`, the sign
        that the ladder is in its asymptotic range; ``None`` with three, which fit their order
        exactly and cannot test it.
    """

    h: tuple[float, ...]
    values: tuple[float, ...]
    order: float
    limit: float
    error: float
    finest_change: float
    fitted_order: float = math.nan
    expected_order: float = math.nan
    expected_limit: float = math.nan
    orders: tuple[float, ...] = ()
    stable: bool | None = None

    @property
    def order_spread(self) -> float:
        """``|limit - expected_limit|``: how much the limit depends on the order (nan without both)."""
        return abs(self.limit - self.expected_limit)


def _triple_order(h, values) -> float:
    """The order of the last two changes of three values, or nan when they do not fall monotonically."""
    d1, d2 = values[1] - values[0], values[2] - values[1]
    if not (np.all(np.isfinite(values)) and d1 * d2 > 0.0 and abs(d2) < abs(d1)):
        return math.nan
    return fit_order(np.array(h[1:]), np.abs([d1, d2]))


def extrapolate(h, values, expected_order: float | None = None, max_order: float = MAX_ORDER) -> Extrapolation:
    """The :class:`Extrapolation` of ``values`` measured at ``h`` (at least two, one refinement ratio
    between each and the next).

    The order is ``log(d_1/d_2)/log(r)`` from the last two changes ``d`` and the ratio ``r``, capped at
    ``max_order``; a ladder of two gives the finest value with its change as the uncertainty.  Three
    levels fit their order exactly, so nothing in them tests whether the sequence is asymptotic: with
    an ``expected_order`` the limit at that order is reported beside the fitted one, and the error is
    widened to cover it with its own correction,
    ``max(c_fit, |L_fit - L_expected| + c_expected)``.  With four levels or more the order of each
    successive triple is also given, and whether they agree (:attr:`Extrapolation.stable`).
    """
    h, values = tuple(float(x) for x in h), tuple(float(v) for v in values)
    if len(h) != len(values) or len(h) < 2:
        raise ValueError("extrapolate needs a value at each of at least two resolutions")
    expected = math.nan if expected_order is None else float(expected_order)
    finest_change = abs(values[-1] / values[-2] - 1.0)
    last = abs(values[-1] - values[-2])
    orders = tuple(_triple_order(h[i:i + 3], values[i:i + 3]) for i in range(len(h) - 2)) if len(h) >= 4 else ()
    stable = (bool(np.all(np.isfinite(orders)) and max(orders) - min(orders) <= ORDER_STABILITY)
              if orders else None)
    ratio = h[-2] / h[-1]
    expected_limit, expected_error = (richardson(values[-2], values[-1], expected, ratio=ratio)
                                      if np.isfinite(expected) and np.all(np.isfinite(values[-2:]))
                                      else (math.nan, math.nan))
    fitted = _triple_order(h[-3:], values[-3:]) if len(h) >= 3 else math.nan
    if np.isfinite(fitted):
        order = min(fitted, max_order)
        limit, error = richardson(values[-2], values[-1], order, ratio=ratio)
        if np.isfinite(expected_limit):
            error = max(error, abs(limit - expected_limit) + expected_error)
        return Extrapolation(h, values, order, limit, error, finest_change, fitted, expected, expected_limit,
                             orders, stable)
    return Extrapolation(h, values, math.nan, values[-1], last, finest_change, math.nan, expected, expected_limit,
                         orders, stable)
