"""Fixed-step explicit Runge–Kutta integrators for the particle method.

The paper advances positions (Eq. 6) and reference positions (Eq. 35) with
forward Euler.  Every scheme here is one Butcher tableau run by one stepper,
and registers itself in :data:`INTEGRATORS` under the name the CLI takes
(``--set integrator=NAME``), so the tests loop over every registered scheme
against closed-form solutions and a new scheme is tested the day it is added.

Linearly implicit (Rosenbrock-W) schemes
----------------------------------------
The elastic diffusion of the network (Eq. 6 with Eqs. 11-13) is stiff: its
fastest mode decays at ``~ 12 G / (ξ h²)`` (:mod:`lagrangian.stability`), so
an explicit scheme needs ``dt ≲ 0.2 ξ h² / G``, while the solution itself
changes on the relaxation time and ``ξ R² / G``.  :class:`RosenbrockW`
schemes solve one linear system per stage with a *fixed* matrix
``I - γ dt W``, where ``W`` is any approximation of the Jacobian (here the
network's tangent stiffness at rest, assembled once): a W-method keeps its
order for every ``W``, and with ``W`` close to the true Jacobian it inherits
the L-stability of the exact-Jacobian method, so ``dt`` is limited by
accuracy alone.  The matrix is factorised once per step size.  Measured on
the expansion scene (``pvcell report``, speed against accuracy): ``ros2``
reaches the paper's forward-Euler error with 100 times fewer steps.

Schemes that need a Jacobian say so (``needs_jacobian``); :data:`EXPLICIT`
lists the others, for scenes that have none to give.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Callable, ClassVar

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from lagrangian.diagnostics import NumericalFailure

RHS = Callable[[float, np.ndarray], np.ndarray]
Step = Callable[[float, np.ndarray], np.ndarray]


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
    needs_jacobian: ClassVar[bool] = False

    def stepper(self, rhs: RHS, dt: float, jacobian=None) -> Step:
        """The step ``y(t) -> y(t + dt)`` as a function of ``(t, y)``; no Jacobian is used."""
        return lambda t, y: self.step(rhs, t, y, dt)

    def step(self, rhs: RHS, t: float, y: np.ndarray, dt: float) -> np.ndarray:
        """Advance ``y' = rhs(t, y)`` from ``t`` to ``t + dt``."""
        return y + dt * weighted_sum(self.b, stages(rhs, t, y, dt, self.a, self.c))


def stages(rhs: RHS, t: float, y: np.ndarray, dt: float, a, c, *, d=None, solve=None,
           f0: np.ndarray | None = None) -> list[np.ndarray]:
    r"""The stages ``k_i`` of one step of an explicit Runge–Kutta or a Rosenbrock-W scheme.

    The one stage loop of the project: the fixed-step schemes here and the
    embedded pairs of :mod:`lagrangian.adaptive` all call it.  Stage ``i`` is

    .. math:: k_i = f\Big(t + c_i\Delta t,\; y + \Delta t\sum_{j<i} a_{ij} k_j\Big)

    for an explicit scheme (``solve`` is ``None``), and the solution of

    .. math:: (I - \gamma\,\Delta t\,W)\,k_i = f\Big(t + c_i\Delta t,\;
              y + \Delta t\sum_{j<i} a_{ij} k_j\Big) + \sum_{j<i} d_{ij} k_j

    for a Rosenbrock-W scheme, with ``solve`` applying ``(I - γ Δt W)⁻¹`` to a flat vector.

    Parameters
    ----------
    rhs : callable
        Right-hand side ``rhs(t, y)``.
    t, y, dt : float, ndarray, float
        Start of the step, the state there and the step size.
    a : tuple of tuple of float
        Strictly lower-triangular coefficients, row ``i`` of length ``i``.
    c : tuple of float
        Stage times as fractions of the step; one stage per entry.
    d : tuple of tuple of float, optional
        The Rosenbrock coupling of the stages (``None``: no coupling).
    solve : callable, optional
        ``b -> (I - γ Δt W)⁻¹ b`` on ``y.ravel()`` (:func:`shifted_solver`); ``None`` for an explicit scheme.
    f0 : ndarray, optional
        ``rhs(t, y)`` when the caller already has it (the adaptive driver carries it from the
        last accepted step); the first stage then evaluates nothing.  Every scheme here has ``c_0 = 0``.

    Returns
    -------
    list of ndarray
        The stages, each of the shape of ``y``.  ``len(c)`` evaluations of ``rhs``, one fewer with ``f0``.
    """
    ks: list[np.ndarray] = []
    for i, (a_i, c_i) in enumerate(zip(a, c)):
        y_i = y
        # Zero coefficients are skipped, not multiplied: the sums are then bit for bit those of
        # the tableau's nonzero entries, whatever the scheme.
        for a_ij, k_j in zip(a_i, ks):
            if a_ij:
                y_i = y_i + (dt * a_ij) * k_j
        f = f0 if i == 0 and f0 is not None else rhs(t + c_i * dt, y_i)
        if solve is not None:
            extra = 0.0
            for d_ij, k_j in zip(d[i] if d is not None else (), ks):
                if d_ij:
                    extra = extra + d_ij * k_j
            f = solve(np.ravel(f + extra)).reshape(y.shape)
        ks.append(f)
    return ks


def weighted_sum(weights, ks: list[np.ndarray]):
    """``Σ_i w_i k_i`` over the nonzero weights: a step's increment (``b``) or its error estimate (``b - b̂``)."""
    return sum(w * k for w, k in zip(weights, ks) if w)


def shifted_solver(W, shift: float) -> Callable[[np.ndarray], np.ndarray]:
    """A solver of ``(I - shift W) x = b`` for flat ``b``, factorised once; sparse ``W`` stays sparse."""
    if sp.issparse(W):
        return splu(sp.csc_matrix(sp.identity(W.shape[0]) - shift * W)).solve
    factors = scipy.linalg.lu_factor(np.eye(len(W)) - shift * np.asarray(W, dtype=float), check_finite=False)
    return lambda b: scipy.linalg.lu_solve(factors, b, check_finite=False)


@dataclass(frozen=True)
class RosenbrockW:
    r"""A linearly implicit Rosenbrock-W scheme with approximate Jacobian ``W``.

    Stage ``i`` solves

    .. math:: (I - \gamma\,\Delta t\,W)\,k_i = f\Big(t + c_i\Delta t,\;
              y + \Delta t\sum_{j<i} a_{ij} k_j\Big) + \sum_{j<i} d_{ij} k_j,
              \qquad y_{n+1} = y_n + \Delta t \sum_i b_i k_i .

    Attributes
    ----------
    name, order : str, int
        As for :class:`ExplicitRungeKutta`; ``order`` holds for any ``W``.
    gamma : float
        Diagonal coefficient.
    a, d : tuple of tuple of float
        Strictly lower-triangular coefficients, row ``i`` of length ``i``.
    b, c : tuple of float
        Weights and stage times.
    """

    name: str
    order: int
    gamma: float
    a: tuple[tuple[float, ...], ...]
    d: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    c: tuple[float, ...]
    needs_jacobian: ClassVar[bool] = True

    def stepper(self, rhs: RHS, dt: float, jacobian) -> Step:
        """The step as a function of ``(t, y)``, with ``I - γ dt W`` factorised once.

        ``jacobian`` is ``W``: a square (sparse or dense) matrix acting on ``y.ravel()``.
        """
        if jacobian is None:
            raise ValueError(f"integrator '{self.name}' needs a Jacobian approximation")
        solve = shifted_solver(jacobian, self.gamma * dt)

        def step(t: float, y: np.ndarray) -> np.ndarray:
            return y + dt * weighted_sum(self.b, stages(rhs, t, y, dt, self.a, self.c, d=self.d, solve=solve))

        return step


Scheme = ExplicitRungeKutta | RosenbrockW

INTEGRATORS: dict[str, Scheme] = {}


def register(scheme: Scheme) -> Scheme:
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


# Linearly implicit Euler: R(z) = 1/(1 - z) with the exact Jacobian (L-stable).
register(RosenbrockW("rosenbrock-euler", 1, gamma=1.0, a=((),), d=((),), b=(1.0,), c=(0.0,)))
# ROS2 of Verwer, Spee, Blom & Hundsdorfer (SIAM J. Sci. Comput. 20, 1999):
# order 2 for any W, L-stable for the exact Jacobian with γ = 1 + 1/√2.
register(
    RosenbrockW(
        "ros2", 2, gamma=1.0 + 1.0 / math.sqrt(2.0),
        a=((), (1.0,)), d=((), (-2.0,)), b=(1.5, 0.5), c=(0.0, 1.0),
    )
)

#: The schemes that need no Jacobian, for scenes that cannot supply one.
EXPLICIT: dict[str, ExplicitRungeKutta] = {
    name: scheme for name, scheme in INTEGRATORS.items() if not scheme.needs_jacobian
}


def steps_per_interval(interval: float, dt: float) -> int:
    """Number of equal steps, none longer than ``dt``, that cover ``interval``.

    The step is shortened, never lengthened, so that every output time is hit
    exactly; the relative slack of 1e-9 keeps ``interval = k dt`` from rounding
    up to ``k + 1`` steps.
    """
    return max(1, math.ceil(interval / dt * (1.0 - 1e-9)))


def keeps_last_accepted(integrator: Callable) -> Callable:
    """Make ``integrator`` hand its last accepted step to the :class:`NumericalFailure` it lets through.

    The one place where a failure gets its state: ``failure.t_last`` and
    ``failure.y_last`` (a copy) are the time and state of the last step that
    was accepted *and* passed ``check`` (the initial state if none was),
    whatever raised, the scheme, ``rhs`` or ``check``.  The integrator's
    ``check`` is wrapped to record each state it passes, so the stepping
    loops themselves are untouched.
    """

    @functools.wraps(integrator)
    def wrapper(rhs, y0, t_out, *args, check=None, **kwargs):
        last = [float(np.asarray(t_out, dtype=float).ravel()[0]), np.array(y0, dtype=float)]

        def checked(t: float, y: np.ndarray) -> None:
            if check is not None:
                check(t, y)
            last[:] = float(t), np.array(y, dtype=float)  # a copy: a scheme may reuse its buffers

        try:
            return integrator(rhs, y0, t_out, *args, check=checked, **kwargs)
        except NumericalFailure as failure:
            failure.t_last, failure.y_last = last
            raise

    return wrapper


@keeps_last_accepted
def integrate(
    rhs: RHS,
    y0: np.ndarray,
    t_out: np.ndarray,
    dt: float,
    scheme: Scheme,
    *,
    jacobian=None,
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
    scheme : ExplicitRungeKutta or RosenbrockW
        The integrator.
    jacobian : matrix, optional
        Jacobian approximation ``W`` on ``y.ravel()``, for schemes with
        ``needs_jacobian`` (ignored by the others).
    on_output : callable, optional
        Called as ``on_output(t, y)`` at every output time, including the first.
    check : callable, optional
        Called as ``check(t, y)`` after every step; raises to stop the run
        (blow-up, inverted triangle) at the step where it happened.

    Returns
    -------
    int
        Number of steps taken.

    Raises
    ------
    NumericalFailure
        From ``rhs`` or ``check``, carrying the last accepted step as
        ``t_last`` and ``y_last`` (:func:`keeps_last_accepted`).
    """
    y = np.array(y0, dtype=float)
    if on_output is not None:
        on_output(float(t_out[0]), y)
    n_steps = 0
    steppers: dict[float, Step] = {}  # one per step size: implicit schemes factorise there
    for t0, t1 in zip(t_out[:-1], t_out[1:]):
        n = steps_per_interval(t1 - t0, dt)
        h = (t1 - t0) / n
        key = float(f"{h:.12e}")  # equal intervals give equal steps up to round-off
        if key not in steppers:
            steppers[key] = scheme.stepper(rhs, h, jacobian)
        step = steppers[key]
        for i in range(n):
            t = t0 + i * h
            y = step(t, y)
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
