"""Fixed-step explicit Runge–Kutta integrators for the particle method.

The paper advances positions (Eq. 6) and reference positions (Eq. 35) with
forward Euler.  Every scheme here is one Butcher tableau run by one stepper,
and registers itself in :data:`INTEGRATORS` under the name the CLI takes
(``--set integrator=NAME``), so the tests loop over every registered scheme
against closed-form solutions and a new scheme is tested the day it is added.

Adaptive and implicit schemes, which later scenes need, are not fixed-step
tableaux and will live beside these with the same :func:`integrate` driver
contract.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

RHS = Callable[[float, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class ExplicitRungeKutta:
    """An explicit Runge–Kutta scheme given by its Butcher tableau.

    Attributes
    ----------
    name : str
        Registry name, as given on the command line.
    order : int
        Classical order of accuracy; the tests fit it from measured errors.
    a : tuple of tuple of float
        Strictly lower-triangular stage coefficients, row ``i`` of length ``i``.
    b : tuple of float
        Weights of the stages.
    c : tuple of float
        Stage times as fractions of the step.
    """

    name: str
    order: int
    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    c: tuple[float, ...]

    def step(self, rhs: RHS, t: float, y: np.ndarray, dt: float) -> np.ndarray:
        """Advance ``y' = rhs(t, y)`` from ``t`` to ``t + dt``."""
        stages: list[np.ndarray] = []
        for a_i, c_i in zip(self.a, self.c):
            y_i = y
            for a_ij, k_j in zip(a_i, stages):
                if a_ij:
                    y_i = y_i + (dt * a_ij) * k_j
            stages.append(rhs(t + c_i * dt, y_i))
        increment = sum((b_i * k_i for b_i, k_i in zip(self.b, stages) if b_i), np.zeros_like(y))
        return y + dt * increment


INTEGRATORS: dict[str, ExplicitRungeKutta] = {}


def register(scheme: ExplicitRungeKutta) -> ExplicitRungeKutta:
    """Add ``scheme`` to :data:`INTEGRATORS` under its name."""
    INTEGRATORS[scheme.name] = scheme
    return scheme


register(ExplicitRungeKutta("euler", 1, a=((),), b=(1.0,), c=(0.0,)))
register(ExplicitRungeKutta("midpoint", 2, a=((), (0.5,)), b=(0.0, 1.0), c=(0.0, 0.5)))
register(
    ExplicitRungeKutta(
        "rk4",
        4,
        a=((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)),
        b=(1 / 6, 1 / 3, 1 / 3, 1 / 6),
        c=(0.0, 0.5, 0.5, 1.0),
    )
)


def steps_per_interval(interval: float, dt: float) -> int:
    """Number of equal steps, none longer than ``dt``, that cover ``interval``.

    The step is shortened, never lengthened, so that every output time is hit
    exactly; the relative slack of 1e-9 keeps ``interval = k dt`` from rounding
    up to ``k + 1`` steps.
    """
    return max(1, math.ceil(interval / dt * (1.0 - 1e-9)))


def integrate(
    rhs: RHS,
    y0: np.ndarray,
    t_out: np.ndarray,
    dt: float,
    scheme: ExplicitRungeKutta,
    *,
    on_output: Callable[[float, np.ndarray], None] | None = None,
    check: Callable[[float, np.ndarray], None] | None = None,
) -> int:
    """Integrate from ``t_out[0]`` and report the state at every time of ``t_out``.

    Parameters
    ----------
    rhs : callable
        Right-hand side ``rhs(t, y)``.
    y0 : ndarray
        State at ``t_out[0]``.
    t_out : ndarray
        Increasing output times; the first is the initial time.
    dt : float
        Largest step; each output interval is split into equal steps no longer
        than this (:func:`steps_per_interval`).
    scheme : ExplicitRungeKutta
        The integrator.
    on_output : callable, optional
        Called as ``on_output(t, y)`` at every output time, including the first.
    check : callable, optional
        Called as ``check(t, y)`` after every step; raises to stop the run
        (blow-up, inverted triangle) at the step where it happened.

    Returns
    -------
    int
        Number of steps taken.
    """
    y = np.array(y0, dtype=float)
    if on_output is not None:
        on_output(float(t_out[0]), y)
    n_steps = 0
    for t0, t1 in zip(t_out[:-1], t_out[1:]):
        n = steps_per_interval(t1 - t0, dt)
        h = (t1 - t0) / n
        for i in range(n):
            t = t0 + i * h
            y = scheme.step(rhs, t, y, h)
            if check is not None:
                check(t + h, y)
        n_steps += n
        if on_output is not None:
            on_output(float(t1), y)
    return n_steps


def output_times(t_end: float, output_dt: float) -> np.ndarray:
    """Output times ``0, output_dt, 2 output_dt, ...`` up to and including ``t_end``."""
    n = math.floor(t_end / output_dt * (1.0 + 1e-12))
    t = output_dt * np.arange(n + 1)
    if t_end - t[-1] > 1e-9 * output_dt:
        t = np.append(t, t_end)
    else:
        t[-1] = t_end
    return t
