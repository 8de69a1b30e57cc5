r"""Adaptive time stepping with local error control (paper Section 4.3).

The paper integrates the cell (Eqs. 62-63 and Eq. 35) with "the
Runge-Kutta-Fehlberg method, order 4/5 with a variable time step" at relative
tolerance 1e-3.  This module provides that method, a reference explicit
pair, and stiff schemes chosen by measurement, all run by one driver,
:func:`integrate_adaptive`, under the same contract as
:func:`lagrangian.integrators.integrate`: output at every time of ``t_out``
(exactly those times, sampled from the dense output: below), ``check(t, y)``
after every accepted step, a terminal ``event`` located on the dense output, and a
:class:`~lagrangian.diagnostics.NumericalFailure` naming the time, the step
size and the likely cause when the step collapses or the state stops being
finite.

Schemes (registered in :data:`ADAPTIVE`)
----------------------------------------
``rkf45``
    Fehlberg's 4(5) pair (Fehlberg 1969, NASA TR R-315; Hairer, Nørsett &
    Wanner, *Solving ODEs I*, Table II.5.1), the paper's method.  It
    propagates the **4th-order** solution, as Fehlberg designed it, and uses
    the 5th-order one only to estimate the error.  Note that
    ``scipy.integrate.RK45`` is *not* this method: it is Dormand-Prince.
``dopri54``
    Dormand-Prince 5(4) (Dormand & Prince 1980), the pair of scipy's RK45
    and MATLAB's ode45, for comparison: it propagates the 5th-order solution
    (local extrapolation) and reuses its last stage as the next step's first
    (FSAL).
``bdf``
    ``scipy.integrate.BDF`` (variable order 1-5, Newton iterations) wrapped
    in the same contract, with CVODE's Newton test and a step filter
    (:mod:`lagrangian.bdf`): the stiff scheme for the cell, chosen by the
    measurement below.  ``bdf-scipy`` is the same with scipy's own Newton
    test, the design before (it fails on a cell at rest: :mod:`lagrangian.bdf`).
``ros34pw2``
    Rang & Angermann's ROS34PW2 (BIT 45, 2005): a 4-stage Rosenbrock-W
    method of order 3 for any ``W`` with an embedded order-2 solution,
    stiffly accurate and L-stable.  The best scheme measured on smooth stiff
    problems, and **not** for a membrane resting on a wall (below).

Error control (the same for every embedded pair; ``bdf`` keeps scipy's own)
---------------------------------------------------------------------------
With the propagated solution ``y_new`` and the companion ``ŷ`` of the other order,

.. math:: \mathrm{err} = \Big(\frac1n\sum_i
          \Big(\frac{|y_{\text{new},i} - \hat y_i|}{\mathrm{atol} + \mathrm{rtol}\max(|y_i|, |y_{\text{new},i}|)}\Big)^2\Big)^{1/2},

the step is accepted if ``err <= 1``, and the next step is
``Δt · clip(0.9 err^{-1/(q+1)}, 0.2, 5)`` with ``q`` the lower of the two
orders (after a rejection the factor is capped at 1).  Controlling the local
error per step this way makes the global error scale as
``tol^{p/(q+1)}`` for the propagated order ``p``: 4/5 for ``rkf45``, 1 for
``dopri54`` and ``ros34pw2`` (and measured 0.8 for ``bdf``); the tests fit
these slopes.

Output times and events
-----------------------
The steps never stop on an output time: each output is sampled from the
dense output of the accepted step that covers it (scipy's BDF interpolant;
for the other schemes the cubic Hermite interpolant of the step's ends,
:func:`hermite_interpolant`), so ``output_interval`` changes what a scene
writes and not its solution.  Only the last time of ``t_out`` is landed on:
the step is shortened to it, and a remainder of one to two proposed steps
is split in two equal halves, so no sliver of a step is taken.  A terminal
``event`` is located the same way, as the root of the event function on
the dense output of the step that crossed it.  (Stopping on every output,
as this driver did before, restarted BDF at order 1 with a new Jacobian
each time: the channel's transit moved by 1e-4 relative between output
intervals of 0.25 and 0.005 min.)

Jacobians for the Rosenbrock-W schemes
--------------------------------------
``W`` may be any approximation of ``∂f/∂y``: a fixed matrix (dense or
sparse, e.g. the network's stiffness at rest), a callable ``jac(t, y)``, or,
by default, a forward-difference Jacobian of ``rhs`` (``y.size`` extra RHS
evaluations, counted in ``n_rhs``).  A callable or finite-difference
Jacobian is recomputed every ``jacobian_every`` accepted steps and after a
rejected step whose ``W`` is older than the current state.  W-methods keep
their order for a stale ``W`` (and for ``∂f/∂t`` ignored, which is what
they do here); a stale ``W`` only costs stability.  ``I - γ Δt W`` is
factorised once per attempted step.

Which stiff scheme: the measurement
-----------------------------------
Three stiff problems, every scheme through :func:`integrate_adaptive` with
20 output times, ``rtol = 1e-3`` (the paper's), Jacobians by finite
differences (their RHS evaluations counted), errors at the end against
scipy's Radau at ``rtol = 1e-10`` (the script went with the work on issue 5;
the chain is ``wall_chain`` of ``tests/lagrangian/test_adaptive.py``):

* *chain*: the cell's stiffness in 1D (``wall_chain`` of the tests): 40
  membrane-like gaps to a wall, elastic diffusion up to 1000/s, a drive
  toward the wall and the Eq. 60 repulsion of rate 12 000/s (Table 1's
  ``k_rep`` times ``Δs`` times a Stokes mobility ``1/(2πμ)``); 5 s, at rest
  on the wall from 2.5 s.
* *Robertson*: the classical stiff chemistry, to ``t = 40``.
* *cell*: the cell without the fluid, Table 1 values: the 60-node disk
  mesh, Eq. 9 network moving by Eq. 63 with a uniform drive toward a flat
  wall, Eq. 35 relaxation (λ_T = 2 min), Eqs. 58-59 membrane and Eq. 60
  wall; boundary nodes move with ``1/(2πμ)`` times their summed nodal
  forces, as the Stokeslet sum would move them; 20 s, 14 s of them pressed
  on the wall (smallest gap 0.044 µm < δ_w).

RHS evaluations (Jacobians' included; the cost of a run follows them, since
the Jacobians are small and dense here)::

    scheme                 chain     Robertson   cell
    rkf45                  52 959    244 180     316 753
    dopri54                45 722    253 088     228 332
    bdf                     1 098        361       5 948
    ros34pw2, W each step  75 538        366     226 323
    ros34pw2, W every 10   33 720        272     324 419
    ros2 (not kept), each 321 853      1 422      17 201
    ros2 (not kept), 10   168 940        649       4 248

scipy's Radau and LSODA under the same contract took 1 712 / 4 334 (chain),
500 / 1 581 (Robertson) and 33 596 / 27 250 (cell) evaluations: worse than
BDF everywhere, so not wrapped.  ``bdf`` is the only scheme that is good on
all three: 48, 680 and 53 times fewer evaluations than ``rkf45``; it is
registered as the stiff scheme.

What the measurement showed about the wall
    The repulsion's force is continuous at ``d = δ_w`` but its derivative
    jumps from 0 to ``k_rep``.  A Rosenbrock step linearises at the start of
    the step: a Jacobian taken while a node is just outside the layer holds
    none of its stiffness, the step is explicit in the cell's stiffest
    force, and the node chatters in and out of the layer (ROS34PW2 on the
    cell: the contact node jumps by ~0.1 µm between accepted steps, with 451
    rejections for 922 steps).  Whether it happens depends on the
    trajectory: the same chain with one output time instead of 20 took 30
    steps.  Stiffening ``W`` for nodes about to enter is worse: the chain
    then came to rest 0.099 µm from the wall instead of 0.05, because both
    embedded solutions share ``W`` and the error estimate cannot see it.
    BDF's Newton iterations evaluate the true force at the new state, which
    is why it copes.  ``ros2``'s embedded Euler solution does not damp stiff
    modes (its stability function tends to ``1 - 1/γ ≈ 0.41``; ROS34PW2's
    embedded one to -0.48, but its stiffly accurate main solution to 0): on
    Prothero-Robinson (``λ = -1e4``) at ``rtol = 1e-6`` it needed 370 000
    steps against 60 for ROS34PW2.  It is kept in :data:`CANDIDATES` only to
    reproduce the measurement.

Error control does not keep an explicit scheme off the wall
    On the cell problem, ``rkf45`` at ``rtol = 1e-3`` (mean step 5.2e-4 s,
    at its stability limit) settles into a limit cycle in contact: the
    contact node bounces between 0.146 µm *beyond* the wall and 0.35 µm
    from it, and 6 369 of its 38 171 accepted steps have a node through the
    wall (the surrogate's signed distance pushes it back; the channel's
    unsigned one would not, see :mod:`lagrangian.walls`).  It ends 0.10 µm
    from the reference; ``bdf`` ends 0.003 µm from it, its gap falling
    smoothly from 0.049 to 0.044 µm.  The paper's remark that error control
    "makes it less likely for the membrane to cross the channel wall" does
    not hold here.  This surrogate's stiffness (a free-space mobility
    ``1/(2πμ)``) may exceed the real one near a no-slip wall.

BLAS threads
    A dense LU of 240 unknowns was hundreds of times slower with OpenBLAS's
    default threads on a loaded 2-core machine than with one thread.  Run
    the stiff schemes with ``OPENBLAS_NUM_THREADS=1`` (set before numpy is
    imported), especially when runs go in parallel.

Nothing here does I/O; the driver returns its statistics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, ClassVar

import numpy as np
import scipy.linalg
import scipy.optimize
import scipy.sparse as sp

from lagrangian.bdf import BDFScheme
from lagrangian.block_lu import SplitJacobian, as_matrix
from lagrangian.diagnostics import NumericalFailure
from lagrangian.integrators import keeps_last_accepted, shifted_solver, stages, weighted_sum

__all__ = [
    "ADAPTIVE",
    "AdaptiveStats",
    "CANDIDATES",
    "Crossings",
    "DEFAULT_CAUSE",
    "EmbeddedRosenbrock",
    "EmbeddedRungeKutta",
    "error_norm",
    "finite_difference_jacobian",
    "hermite_interpolant",
    "integrate_adaptive",
    "register",
]

RHS = Callable[[float, np.ndarray], np.ndarray]
Matrix = np.ndarray | sp.spmatrix | sp.sparray
JacobianSpec = Matrix | Callable[[float, np.ndarray], "Matrix | SplitJacobian"] | None


DEFAULT_CAUSE = (
    "the problem is stiffer than the scheme can follow at this tolerance (the wall repulsion "
    "or the elastic diffusion under an explicit scheme: use the stiff scheme 'bdf'), or the "
    "solution is becoming singular (a membrane node driven into a wall, a triangle inverting)"
)
"""The likely cause named by a step-size collapse when the caller gives none."""


def error_norm(error: np.ndarray, y: np.ndarray, y_new: np.ndarray, rtol: float, atol) -> float:
    """RMS over components of ``|error| / (atol + rtol max(|y|, |y_new|))``.

    Parameters
    ----------
    error : ndarray
        Difference of the two embedded solutions, same shape as ``y``.
    y, y_new : ndarray
        State before and after the step.
    rtol : float
        Relative tolerance.
    atol : float or ndarray
        Absolute tolerance, broadcastable to ``y``.

    Returns
    -------
    float
        ``inf`` if the error is not finite; a step is acceptable when ``<= 1``.
    """
    scale = atol + rtol * np.maximum(np.abs(y), np.abs(y_new))
    value = float(np.sqrt(np.mean(np.square(error / scale))))
    return value if math.isfinite(value) else math.inf


def _error_sum(b, b_hat, ks: list[np.ndarray]):
    """``Σ_i (b_i - b̂_i) k_i``: the two embedded solutions' difference over ``Δt``."""
    # b_i - b̂_i is zero exactly when b_i == b̂_i, so the skipped terms are those of equal weights.
    return weighted_sum([b_i - bh_i for b_i, bh_i in zip(b, b_hat)], ks)


@dataclass(frozen=True)
class EmbeddedRungeKutta:
    """An explicit embedded Runge-Kutta pair given by its Butcher tableau.

    Attributes
    ----------
    name : str
        Registry name.
    order : int
        Order of the propagated solution (weights ``b``).
    embedded_order : int
        Order of the companion solution (weights ``b_hat``), used only for
        the error estimate ``y_new - ŷ``.
    a : tuple of tuple of float
        Strictly lower-triangular stage coefficients, row ``i`` of length ``i``.
    b, b_hat : tuple of float
        Weights of the propagated and the companion solution.
    c : tuple of float
        Stage times as fractions of the step.
    fsal : bool
        The last stage is ``f(t + Δt, y_new)`` (first same as last), reused
        as the next step's first stage.
    """

    name: str
    order: int
    embedded_order: int
    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    b_hat: tuple[float, ...]
    c: tuple[float, ...]
    fsal: bool = False
    needs_jacobian: ClassVar[bool] = False

    @property
    def error_exponent(self) -> float:
        """``1/(q+1)``: the local error estimate is ``O(Δt^{q+1})`` with ``q`` the lower order."""
        return 1.0 / (min(self.order, self.embedded_order) + 1)

    def attempt(
        self, rhs: RHS, t: float, y: np.ndarray, f0: np.ndarray, dt: float, W: Matrix | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, int]:
        """One trial step from ``(t, y)`` with ``f0 = rhs(t, y)``; ``W`` is ignored.

        Returns
        -------
        y_new : ndarray
            Propagated solution at ``t + dt``.
        error : ndarray
            ``y_new - ŷ``, the local error estimate.
        f_new : ndarray or None
            ``rhs(t + dt, y_new)`` for an FSAL pair, else ``None``.
        n_rhs : int
            Right-hand-side evaluations made.
        """
        ks = stages(rhs, t, y, dt, self.a, self.c, f0=f0)
        return (y + dt * weighted_sum(self.b, ks), dt * _error_sum(self.b, self.b_hat, ks),
                (ks[-1] if self.fsal else None), len(ks) - 1)


@dataclass(frozen=True)
class EmbeddedRosenbrock:
    r"""An embedded Rosenbrock-W pair, in the form of :class:`lagrangian.integrators.RosenbrockW`.

    .. math:: (I - \gamma\,\Delta t\,W)\,k_i = f\Big(t + c_i\Delta t,\;
              y + \Delta t\sum_{j<i} a_{ij} k_j\Big) + \sum_{j<i} d_{ij} k_j,
    .. math:: y_{\text{new}} = y + \Delta t\sum_i b_i k_i, \qquad
              \hat y = y + \Delta t\sum_i \hat b_i k_i .

    Attributes
    ----------
    name, order, embedded_order
        As for :class:`EmbeddedRungeKutta`; both orders hold for any ``W``.
    gamma : float
        Diagonal coefficient.
    a, d : tuple of tuple of float
        Strictly lower-triangular coefficients, row ``i`` of length ``i``.
    b, b_hat, c : tuple of float
        Weights of the two solutions and stage times.
    """

    name: str
    order: int
    embedded_order: int
    gamma: float
    a: tuple[tuple[float, ...], ...]
    d: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    b_hat: tuple[float, ...]
    c: tuple[float, ...]
    needs_jacobian: ClassVar[bool] = True

    @property
    def error_exponent(self) -> float:
        """``1/(q+1)`` with ``q`` the lower of the two orders."""
        return 1.0 / (min(self.order, self.embedded_order) + 1)

    @classmethod
    def from_hairer_form(cls, name: str, order: int, embedded_order: int, gamma: float,
                         A: np.ndarray, Gamma: np.ndarray, b: np.ndarray, b_hat: np.ndarray
                         ) -> "EmbeddedRosenbrock":
        r"""Convert a tableau published in the form of Hairer & Wanner (Solving ODEs II, IV.7).

        That form, with increments :math:`K_i`,
        :math:`(I - \gamma\Delta t W)K_i = \Delta t f(y + \sum_j A_{ij}K_j) + \Delta t W \sum_{j<i}\Gamma_{ij}K_j`,
        becomes the form above with :math:`U = \Gamma K/\gamma`: ``a = γ A Γ⁻¹``,
        ``d = -γ (Γ⁻¹ below its diagonal)``, ``b = γ b Γ⁻¹`` (and the same for
        ``b_hat``), stage times ``c = Σ_j A_ij``.  ``Gamma`` includes its
        diagonal ``γ``.  The conversion is exact algebra, valid for any ``W``.
        """
        A, Gamma = np.asarray(A, dtype=float), np.asarray(Gamma, dtype=float)
        inv = np.linalg.inv(Gamma)
        a_new, d_new = gamma * A @ inv, -gamma * np.tril(inv, -1)
        s = len(A)
        return cls(
            name, order, embedded_order, gamma,
            a=tuple(tuple(a_new[i, :i]) for i in range(s)),
            d=tuple(tuple(d_new[i, :i]) for i in range(s)),
            b=tuple(gamma * np.asarray(b) @ inv),
            b_hat=tuple(gamma * np.asarray(b_hat) @ inv),
            c=tuple(A.sum(axis=1)),
        )

    def attempt(
        self, rhs: RHS, t: float, y: np.ndarray, f0: np.ndarray, dt: float, W: Matrix | None = None
    ) -> tuple[np.ndarray, np.ndarray, None, int]:
        """One trial step from ``(t, y)`` with ``f0 = rhs(t, y)`` and Jacobian approximation ``W``.

        ``W`` acts on ``y.ravel()``.  Returns as :meth:`EmbeddedRungeKutta.attempt`.
        """
        if W is None:
            raise ValueError(f"scheme '{self.name}' needs a Jacobian approximation")
        ks = stages(rhs, t, y, dt, self.a, self.c, d=self.d, solve=shifted_solver(W, self.gamma * dt), f0=f0)
        return y + dt * weighted_sum(self.b, ks), dt * _error_sum(self.b, self.b_hat, ks), None, len(ks) - 1


ADAPTIVE: dict[str, Scheme] = {}
"""Adaptive schemes by name, for the CLI, the report and the tests."""


def register(scheme: Scheme) -> Scheme:
    """Add ``scheme`` to :data:`ADAPTIVE` under its name, and return it."""
    ADAPTIVE[scheme.name] = scheme
    return scheme


# Fehlberg's RKF45 (Hairer, Nørsett & Wanner I, Table II.5.1); b is the order-4 solution.
register(
    EmbeddedRungeKutta(
        "rkf45", 4, 5,
        a=((),
           (1 / 4,),
           (3 / 32, 9 / 32),
           (1932 / 2197, -7200 / 2197, 7296 / 2197),
           (439 / 216, -8.0, 3680 / 513, -845 / 4104),
           (-8 / 27, 2.0, -3544 / 2565, 1859 / 4104, -11 / 40)),
        b=(25 / 216, 0.0, 1408 / 2565, 2197 / 4104, -1 / 5, 0.0),
        b_hat=(16 / 135, 0.0, 6656 / 12825, 28561 / 56430, -9 / 50, 2 / 55),
        c=(0.0, 1 / 4, 3 / 8, 12 / 13, 1.0, 1 / 2),
    )
)
# Dormand-Prince 5(4) (Hairer, Nørsett & Wanner I, Table II.5.2); b is the order-5 solution.
register(
    EmbeddedRungeKutta(
        "dopri54", 5, 4,
        a=((),
           (1 / 5,),
           (3 / 40, 9 / 40),
           (44 / 45, -56 / 15, 32 / 9),
           (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
           (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
           (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84)),
        b=(35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0.0),
        b_hat=(5179 / 57600, 0.0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40),
        c=(0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0),
        fsal=True,
    )
)
# ROS34PW2, Rang & Angermann (BIT 45:761, 2005), Table in Hairer form.
_G34 = 4.3586652150845900e-01
register(
    EmbeddedRosenbrock.from_hairer_form(
        "ros34pw2", 3, 2, _G34,
        A=np.array([
            [0.0, 0.0, 0.0, 0.0],
            [8.7173304301691801e-01, 0.0, 0.0, 0.0],
            [8.4457060015369423e-01, -1.1299064236484185e-01, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ]),
        Gamma=np.array([
            [_G34, 0.0, 0.0, 0.0],
            [-8.7173304301691801e-01, _G34, 0.0, 0.0],
            [-9.0338057013044082e-01, 5.4180672388095326e-02, _G34, 0.0],
            [2.4212380706095346e-01, -1.2232505839045147e+00, 5.4526025533510214e-01, _G34],
        ]),
        b=np.array([2.4212380706095346e-01, -1.2232505839045147e+00, 1.5452602553351020e+00, _G34]),
        b_hat=np.array([3.7810903145819369e-01, -9.6042292212423178e-02, 0.5, 2.1793326075422950e-01]),
    )
)


Scheme = EmbeddedRungeKutta | EmbeddedRosenbrock | BDFScheme
register(BDFScheme("bdf", newton="cvode"))
register(BDFScheme("bdf-scipy", newton="scipy"))

CANDIDATES: dict[str, Scheme] = {
    # ROS2 as in lagrangian.integrators, with its embedded linearly implicit Euler ŷ = y + Δt k1.
    # Measured and not registered (module docstring): ŷ does not damp stiff modes
    # (its stability function tends to 1 - 1/γ ≈ 0.41), so its error estimate stays
    # large on stiff components and the steps stay small.
    "ros2": EmbeddedRosenbrock(
        "ros2", 2, 1, gamma=1.0 + 1.0 / math.sqrt(2.0),
        a=((), (1.0,)), d=((), (-2.0,)), b=(1.5, 0.5), b_hat=(1.0, 0.0), c=(0.0, 1.0),
    ),
}
"""Schemes measured against the registered ones and not kept; for reproducing the measurement."""


@dataclass(frozen=True, eq=False)
class AdaptiveStats:
    """What an adaptive run did, for the report.

    Attributes
    ----------
    scheme : str
        Registry name of the scheme.
    n_accepted, n_rejected : int
        Accepted and rejected steps; ``n_rejected = -1`` for ``bdf``, whose
        rejections scipy does not report.
    n_rhs : int
        Right-hand-side evaluations, including those of finite-difference
        Jacobians and of the initial-step estimate.
    n_jacobian : int
        Jacobian evaluations (finite-difference or the caller's callable).
    steps : ndarray, shape (n_accepted,)
        Accepted step sizes in order (including the last, shortened to land
        on the end).
    times : ndarray, shape (n_accepted,)
        Time at the end of each accepted step.
    t_event : float or None
        Where the run's ``event`` was located (its root on the dense output
        of the step that crossed it), or ``None`` if the run reached its end.
    newton_failures : dict
        ``bdf``'s failed Newton iterations by cause (:mod:`lagrangian.bdf`);
        empty for the other schemes.
    """

    scheme: str
    n_accepted: int
    n_rejected: int
    n_rhs: int
    n_jacobian: int
    steps: np.ndarray = field(repr=False)
    times: np.ndarray = field(repr=False)
    t_event: float | None = None
    newton_failures: dict = field(default_factory=dict)

    @property
    def dt_mean(self) -> float:
        """Mean accepted step; ``nan`` if none was taken."""
        return float(self.steps.mean()) if self.steps.size else math.nan

    @property
    def dt_min(self) -> float:
        """Smallest accepted step; ``nan`` if none was taken."""
        return float(self.steps.min()) if self.steps.size else math.nan

    @property
    def dt_max(self) -> float:
        """Largest accepted step; ``nan`` if none was taken."""
        return float(self.steps.max()) if self.steps.size else math.nan

    def summary(self) -> dict[str, float | int | str]:
        """The scalar statistics, for a result file."""
        return {
            "scheme": self.scheme, "n_accepted": self.n_accepted, "n_rejected": self.n_rejected,
            "n_rhs": self.n_rhs, "n_jacobian": self.n_jacobian,
            "dt_mean": self.dt_mean, "dt_min": self.dt_min, "dt_max": self.dt_max,
            "n_newton_failures": int(sum(v for k, v in self.newton_failures.items() if k != "damped")),
            "n_damped_corrections": int(self.newton_failures.get("damped", 0)),
        }


def finite_difference_jacobian(rhs: RHS, t: float, y: np.ndarray, f0: np.ndarray, rtol: float,
                               atol) -> np.ndarray:
    """Forward-difference Jacobian of ``rhs`` at ``(t, y)``, dense, on ``y.ravel()``.

    Column ``j`` uses the increment ``sqrt(eps) max(|y_j|, atol_j/rtol)``: scaled
    to the component or, near zero, to the level below which the error
    control treats it absolutely.  Costs ``y.size`` evaluations of ``rhs``.

    Parameters
    ----------
    rhs : callable
        ``rhs(t, y)``.
    t, y : float, ndarray
        Where to differentiate.
    f0 : ndarray
        ``rhs(t, y)``, already known.
    rtol, atol
        The run's tolerances.

    Returns
    -------
    ndarray, shape (y.size, y.size)
    """
    flat = y.ravel()
    floor = np.broadcast_to(np.asarray(atol, dtype=float) / rtol, y.shape).ravel()
    J = np.empty((flat.size, flat.size))
    for j in range(flat.size):
        h = math.sqrt(np.finfo(float).eps) * max(abs(flat[j]), floor[j], 1e-300)
        shifted = flat.copy()
        shifted[j] += h
        J[:, j] = (np.ravel(rhs(t, shifted.reshape(y.shape))) - f0.ravel()) / (shifted[j] - flat[j])
    return J


def _initial_step(rhs: RHS, t: float, y: np.ndarray, f0: np.ndarray, rtol: float, atol,
                  exponent: float) -> float:
    # Hairer, Nørsett & Wanner I, Sec. II.4: a step whose explicit Euler error
    # estimate is about the tolerance.  One extra RHS evaluation.
    scale = atol + rtol * np.abs(y)
    d0 = float(np.sqrt(np.mean(np.square(y / scale))))
    d1 = float(np.sqrt(np.mean(np.square(f0 / scale))))
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    if not (math.isfinite(h0) and h0 > 0.0):  # a tolerance so small that the norms overflow
        h0 = 1e-6
    f1 = rhs(t + h0, y + h0 * f0)
    d2 = float(np.sqrt(np.mean(np.square((f1 - f0) / scale)))) / h0
    if not math.isfinite(d2):
        return h0
    h1 = max(1e-6, 1e-3 * h0) if max(d1, d2) <= 1e-15 else (0.01 / max(d1, d2)) ** exponent
    return min(100.0 * h0, h1)


def _worst_component(error: np.ndarray, y: np.ndarray, y_new: np.ndarray, rtol: float, atol) -> str:
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.abs(error) / (atol + rtol * np.maximum(np.abs(y), np.abs(y_new)))
    ratio = np.where(np.isfinite(ratio), ratio, np.inf)
    return str(tuple(int(i) for i in np.unravel_index(int(np.argmax(ratio)), y.shape)))


@keeps_last_accepted
def integrate_adaptive(
    rhs: RHS,
    y0: np.ndarray,
    t_out: np.ndarray,
    *,
    scheme: Scheme | str,
    rtol: float,
    atol: float | np.ndarray,
    dt_min: float,
    dt0: float | None = None,
    dt_max: float = math.inf,
    jacobian: JacobianSpec = None,
    jacobian_every: int = 1,
    on_output: Callable[[float, np.ndarray], None] | None = None,
    check: Callable[[float, np.ndarray], None] | None = None,
    event: Callable[[float, np.ndarray], float] | None = None,
    crossings: Crossings | None = None,
    max_steps: int | None = None,
    likely_cause: str = DEFAULT_CAUSE,
    newton_blocks: tuple[int, int] | None = None,
    admissible: Callable[[np.ndarray, np.ndarray | None], bool] | None = None,
    resolution: Callable[[np.ndarray], np.ndarray] | None = None,
) -> AdaptiveStats:
    """Integrate ``y' = rhs(t, y)`` with error control, reporting at every time of ``t_out``.

    The outputs are sampled from each accepted step's dense output
    (:class:`_Sampler`); the steps never stop on them, so the times of
    ``t_out`` between the first and the last change what is reported, not
    the solution.

    Parameters
    ----------
    rhs : callable
        ``rhs(t, y)``, returning an array of the shape of ``y``.
    y0 : ndarray
        State at ``t_out[0]``, any shape (e.g. the ``(n, 2)`` positions).
    t_out : ndarray
        Increasing output times; the first is the initial time and the last
        the end, which the steps land on.
    scheme : EmbeddedRungeKutta, EmbeddedRosenbrock, BDFScheme or str
        The scheme or its name in :data:`ADAPTIVE`.
    rtol : float
        Relative tolerance.
    atol : float or ndarray
        Absolute tolerance, broadcastable to ``y0`` (in the units of each component).
    dt_min : float
        Step floor: a proposed step below it stops the run with :class:`NumericalFailure`.
    dt0 : float, optional
        First step; by default estimated from ``rhs`` at ``y0`` (one evaluation).
    dt_max : float, optional
        Largest step.
    jacobian : matrix or callable, optional
        For the schemes that use one: a fixed ``W`` on ``y.ravel()`` (dense or
        sparse), a callable ``jacobian(t, y)`` returning one, or ``None`` for
        :func:`finite_difference_jacobian` (for ``bdf``: scipy's own).
        Ignored by explicit schemes.
    jacobian_every : int, optional
        Accepted steps between recomputations of a callable or
        finite-difference Jacobian (Rosenbrock-W schemes; scipy decides for ``bdf``).
    on_output : callable, optional
        ``on_output(t, y)`` at every output time, including the first, with
        the dense output's state.
    check : callable, optional
        ``check(t, y)`` after every accepted step; raises to stop the run.
    event : callable, optional
        ``event(t, y)``, negative at the start: the run ends, a success (the
        event a scene waits for has happened), where it first reaches 0.
        That time is the root of ``event`` on the dense output of the step
        that crossed it (``AdaptiveStats.t_event``), and ``on_output`` is
        called once more there.
    crossings : Crossings, optional
        Outputs at a state's progress rather than at times: its callback
        wherever its level first passes each integer (:class:`Crossings`).
    max_steps : int, optional
        Most attempted steps (accepted or rejected; accepted only for ``bdf``)
        before stopping with :class:`NumericalFailure`.
    likely_cause : str, optional
        Cause named in the message when the step collapses; :data:`DEFAULT_CAUSE` by default.
    newton_blocks : (int, int), optional
        ``(n_dense, block)``: past its first ``n_dense`` entries the state's
        Jacobian couples entries within consecutive blocks of ``block`` (a
        per-triangle reference; a node reference, nearly).  ``bdf`` then
        factorises its Newton matrix by eliminating those blocks
        (:class:`~lagrangian.block_lu.BlockSchurLU`), from the parts of a
        callable ``jacobian``'s :class:`~lagrangian.block_lu.SplitJacobian`
        (a dense one is split).
    admissible : callable, optional
        ``admissible(y, y_from) -> bool``: whether a step from ``y_from`` may
        reach ``y`` (the states the right-hand side is defined on, and how
        near their edge a step may go; ``y_from = None`` asks for the set
        alone).  ``bdf`` tests its predictor and its Newton iterates, damps
        a correction that leaves the set and halves a step whose predictor
        does (:mod:`lagrangian.bdf`); the embedded schemes reject a trial
        state outside it as a non-finite one (five times smaller).  The
        initial state must be in it.
    resolution : callable, optional
        ``resolution(y) -> ndarray`` of ``y``'s shape: for ``bdf``, a cap on
        each component's error scale ``atol + rtol |y|`` over the steps from
        ``y`` (``inf`` where there is none): the channel's cell resolves its
        membrane's nodes to a fraction of their gap to the walls
        (:meth:`lagrangian.cell.CellModel.gap_resolution`).  The embedded
        schemes ignore it.

    Returns
    -------
    AdaptiveStats

    Raises
    ------
    NumericalFailure
        When a step would fall below ``dt_min`` (a non-finite *trial* state is
        rejected and retried with a five times smaller step, so a state that
        stays non-finite ends here, and the message says so), when ``rhs`` is
        not finite at an accepted state, or after ``max_steps``; it carries the
        last accepted step as ``t_last`` and ``y_last``
        (:func:`lagrangian.integrators.keeps_last_accepted`).  Any other
        exception (of ``rhs``, ``jacobian`` or scipy) is not a numerical
        failure and propagates as it is.
    """
    if isinstance(scheme, str):
        if scheme not in ADAPTIVE:
            raise ValueError(f"unknown adaptive scheme '{scheme}'; expected one of {', '.join(ADAPTIVE)}")
        scheme = ADAPTIVE[scheme]
    t_out = np.asarray(t_out, dtype=float)
    if t_out.ndim != 1 or t_out.size < 1 or np.any(np.diff(t_out) <= 0):
        raise ValueError("t_out must be a non-empty increasing sequence of times")
    if not (rtol > 0 and dt_min > 0 and jacobian_every >= 1):
        raise ValueError("rtol and dt_min must be positive and jacobian_every >= 1")

    f = _CountedRHS(rhs)
    t = float(t_out[0])
    y = np.array(y0, dtype=float)
    fy = f(t, y)
    if not (np.isfinite(y).all() and np.isfinite(fy).all()):
        raise NumericalFailure(f"state not finite at the start, t = {t:.6g}: y0 or rhs(t0, y0) has NaN or inf")
    if admissible is not None and not admissible(y):
        raise ValueError(f"the initial state is not admissible at t = {t:.6g}")
    sampler = _Sampler(t_out, on_output, event, t, y, crossings)

    dt = dt0 if dt0 is not None else _initial_step(f, t, y, fy, rtol, atol, scheme.error_exponent)
    dt = min(max(dt, dt_min), dt_max)
    steps: list[float] = []
    times: list[float] = []
    options = dict(rtol=rtol, atol=atol, dt=dt, dt_min=dt_min, dt_max=dt_max, jacobian=jacobian,
                   jacobian_every=jacobian_every, check=check, max_steps=max_steps, likely_cause=likely_cause,
                   newton_blocks=newton_blocks, admissible=admissible, steps=steps, times=times)
    if isinstance(scheme, BDFScheme):
        n_jacobian, n_rejected, newton_failures = scheme.run(f, y, fy, t_out, sampler, resolution=resolution,
                                                             **options)
    else:
        (n_jacobian, n_rejected), newton_failures = _run_embedded(f, scheme, y, fy, t_out, sampler, **options), {}
    return AdaptiveStats(scheme=scheme.name, n_accepted=len(steps), n_rejected=n_rejected, n_rhs=f.n,
                         n_jacobian=n_jacobian, steps=np.array(steps), times=np.array(times),
                         t_event=sampler.t_event, newton_failures=newton_failures)


class _CountedRHS:
    """``rhs`` as a float array, counting its evaluations and remembering whether one was not finite
    (what makes a scipy error inside a BDF step a :class:`NumericalFailure`, :func:`lagrangian.bdf.run`)."""

    def __init__(self, rhs: RHS) -> None:
        self.rhs, self.n, self.not_finite_at = rhs, 0, None

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        self.n += 1
        value = np.asarray(self.rhs(t, y), dtype=float)
        if self.not_finite_at is None and not (np.isfinite(value).all() and np.isfinite(y).all()):
            self.not_finite_at = float(t)
        return value


def hermite_interpolant(t0: float, y0: np.ndarray, f0: np.ndarray, t1: float, y1: np.ndarray,
                        f1: np.ndarray) -> Callable[[float], np.ndarray]:
    r"""The cubic Hermite interpolant of one step from its end values and slopes.

    .. math:: y(t_0 + \theta h) = (1 + 2\theta)(1 - \theta)^2 y_0 + \theta(1 - \theta)^2 h f_0
              + \theta^2(3 - 2\theta) y_1 + \theta^2(\theta - 1) h f_1 .

    Its error on a solution through both ends is at most ``h⁴ max|y⁗| / 384``,
    of the order of the local error of the order-3 and order-4 solutions
    propagated here (``ros34pw2``, ``rkf45``), and it costs nothing: ``f1`` is
    the next step's first stage.  It is not controlled by the pair's error
    estimate: on a problem where that estimate nearly vanishes (a pure
    quadrature ``y' = g(t)``) the steps grow and the outputs between them
    lose accuracy that the steps' ends keep.  The cell's steps are held far
    below its time scales by its stiffness, so there it does not arise.
    (Hairer, Nørsett & Wanner I, Sec. II.6.)
    """
    h = t1 - t0

    def at(t: float) -> np.ndarray:
        if t == t1:
            return y1
        s = (t - t0) / h
        return ((1.0 + 2.0 * s) * (1.0 - s) ** 2 * y0 + s * (1.0 - s) ** 2 * h * f0
                + s * s * (3.0 - 2.0 * s) * y1 + s * s * (s - 1.0) * h * f1)

    return at


@dataclass(frozen=True)
class Crossings:
    """Outputs where a state's progress passes each integer level: ``on_crossing(t, y)`` wherever
    ``level(t, y)`` first reaches ``k + 1`` for each ``k`` at or above its start's integer part.

    ``level`` is a continuous measure of how far the run has come in units of
    the spacing wanted between outputs (a channel's cell: the rear's travel
    over ``frame_distance``), so a movie's frames come evenly in distance
    however the steps and the speed vary.  "First" makes a level that falls back and
    rises again report once.  Each crossing is the root of ``level - (k+1)``
    on the dense output of the step that passed it (Brent's method, as for
    the event), so the outputs do not change the steps.
    """

    level: Callable[[float, np.ndarray], float]
    on_crossing: Callable[[float, np.ndarray], None]


class _Sampler:
    """The outputs and the terminal event of a run, from each accepted step's dense output.

    :meth:`step` takes a step ``(t0, t1]`` and its interpolant, reports the
    outputs that fall in it and, if ``event`` reached 0 by ``t1``, locates
    its root on the interpolant (Brent's method to 1e-12 of the time, or of
    1 below 1: far below the interpolant's own error, of the order of the
    step's local error, which is what bounds the event time,
    ``Δt ≈ δy / |dy/dt|``), reports there and ends.  The :class:`Crossings`
    in ``(t0, end]`` are reported after the step's outputs (each in time order).
    """

    def __init__(self, t_out: np.ndarray, on_output, event, t: float, y: np.ndarray,
                 crossings: Crossings | None = None) -> None:
        self.t_out, self.on_output, self.event, self.crossings = t_out, on_output, event, crossings
        self.next = 1  # the first output time not yet reported
        self.t_event: float | None = None
        if on_output is not None:
            on_output(t, y)
        if event is not None and event(t, y) >= 0.0:
            raise ValueError(f"the event is not negative at the start, t = {t:.6g}")
        self.reached = math.floor(crossings.level(t, y)) if crossings is not None else 0

    @staticmethod
    def _root(g: Callable[[float], float], t0: float, t1: float) -> float:
        return scipy.optimize.brentq(g, t0, t1, xtol=1e-12 * max(1.0, abs(t1)), rtol=4 * np.finfo(float).eps)

    def step(self, t0: float, t1: float, y1: np.ndarray, at: Callable[[float], np.ndarray]) -> bool:
        """Report the outputs in ``(t0, t1]`` with ``y(t) = at(t)``; ``True`` ends the run (the event)."""
        end = t1
        state = lambda t: y1 if t == t1 else at(t)  # noqa: E731
        if self.event is not None and self.event(t1, y1) >= 0.0:
            g = lambda t: self.event(t, state(t))  # noqa: E731
            end = t1 if g(t0) >= 0.0 else self._root(g, t0, t1)
            self.t_event = float(end)
        while self.next < len(self.t_out) and self.t_out[self.next] <= end:
            if self.t_event is not None and self.t_out[self.next] == end:
                break  # reported below, once
            if self.on_output is not None:
                t = float(self.t_out[self.next])
                self.on_output(t, y1 if t == t1 else at(t))
            self.next += 1
        if self.t_event is not None and self.on_output is not None:
            self.on_output(self.t_event, state(end))
        if self.crossings is not None:
            self._cross(t0, end, state)
        return self.t_event is not None

    def _cross(self, t0: float, end: float, state: Callable[[float], np.ndarray]) -> None:
        """Report every integer level first passed in ``(t0, end]`` (:class:`Crossings`)."""
        level, start = self.crossings.level, t0
        top = math.floor(level(end, state(end)))
        while self.reached < top:
            k = self.reached + 1
            # level(start) < k: every earlier integer is reached, and start is the last one's root.
            t_k = self._root(lambda t: level(t, state(t)) - k, start, end)
            self.crossings.on_crossing(float(t_k), state(t_k))
            self.reached, start = k, t_k


def _run_embedded(f, scheme, y, fy, t_out, sampler, *, rtol, atol, dt, dt_min, dt_max, jacobian,
                  jacobian_every, check, max_steps, likely_cause, newton_blocks, admissible, steps, times
                  ) -> tuple[int, int]:
    """The explicit and Rosenbrock-W schemes' stepping (module doc); returns ``(n_jacobian, n_rejected)``."""
    fixed_W = jacobian is not None and not callable(jacobian)
    W = jacobian if fixed_W else None
    W_age = 0  # accepted steps since W was computed
    n_jacobian = n_rejected = 0
    t, t_end = float(t_out[0]), float(t_out[-1])
    while t < t_end:
        remaining = t_end - t
        # Shorten to land on the end; split a remainder of one to two steps in halves.
        landing = remaining <= dt
        h = remaining if landing else (0.5 * remaining if remaining < 2.0 * dt else dt)
        shortened = h < dt
        rejected_here = False
        while True:
            if max_steps is not None and len(steps) + n_rejected >= max_steps:
                raise NumericalFailure(
                    f"{scheme.name} took {max_steps} steps and reached only t = {t:.6g} "
                    f"(current step {h:.3g}); likely cause: {likely_cause}"
                )
            if scheme.needs_jacobian and not fixed_W and (W is None or W_age >= jacobian_every):
                W = as_matrix(jacobian(t, y)) if callable(jacobian) else \
                    finite_difference_jacobian(f, t, y, fy, rtol, atol)
                W_age, n_jacobian = 0, n_jacobian + 1
            y_new, error, f_new, _ = scheme.attempt(f, t, y, fy, h, W)
            usable = np.isfinite(y_new).all() and (admissible is None or admissible(y_new, y))
            err = error_norm(error, y, y_new, rtol, atol) if usable else math.inf
            if err <= 1.0:
                break
            n_rejected += 1
            rejected_here = True
            factor = 0.2 if not math.isfinite(err) else min(1.0, max(0.2, 0.9 * err ** -scheme.error_exponent))
            h *= factor
            if h < dt_min:
                raise NumericalFailure(
                    f"step size collapsed at t = {t:.6g}: {scheme.name} needs dt = {h:.3g} < "
                    f"dt_min = {dt_min:.3g} ({_rejection(error, y, y_new, err, h / factor, rtol, atol)}; "
                    f"{n_rejected} rejections so far); likely cause: {likely_cause}"
                )
            landing = shortened = False
            if scheme.needs_jacobian and not fixed_W and W_age > 0:
                W = None  # a W older than this state may be why it failed: recompute
        factor = 5.0 if err == 0.0 else min(5.0, max(0.2, 0.9 * err ** -scheme.error_exponent))
        if rejected_here:
            factor = min(factor, 1.0)
        # A step shortened to land on the end keeps the controller's earlier proposal.
        dt = min(max(h * factor, dt) if shortened else h * factor, dt_max)
        t_new = t_end if landing else t + h
        steps.append(t_new - t)
        times.append(t_new)
        f_new = f_new if f_new is not None else f(t_new, y_new)
        W_age += 1
        if not np.isfinite(f_new).all():
            raise NumericalFailure(
                f"state not finite at t = {t_new:.6g}: rhs(t, y) has NaN or inf after an accepted "
                f"step of {steps[-1]:.3g}; likely cause: {likely_cause}"
            )
        check(t_new, y_new)
        if sampler.step(t, t_new, y_new, hermite_interpolant(t, y, fy, t_new, y_new, f_new)):
            break
        t, y, fy = t_new, y_new, f_new
        if dt < dt_min:
            raise NumericalFailure(
                f"step size collapsed at t = {t:.6g}: {scheme.name} proposes dt = {dt:.3g} < "
                f"dt_min = {dt_min:.3g}; likely cause: {likely_cause}"
            )
    return n_jacobian, n_rejected


def _rejection(error, y, y_new, err, h, rtol, atol) -> str:
    """What the last rejected trial step showed, for the message of a step-size collapse."""
    if np.isfinite(y_new).all():
        return f"error norm {err:.3g} at dt = {h:.3g}, worst component {_worst_component(error, y, y_new, rtol, atol)}"
    bad = np.unravel_index(int(np.flatnonzero(~np.isfinite(y_new))[0]), y.shape)
    return f"the trial state at dt = {h:.3g} is not finite, first in component {tuple(int(i) for i in bad)}"
