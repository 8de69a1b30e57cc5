r"""Continuum reference for the expansion scene with the fluid (``model=coupled``).

The linearised Darcy-Stokes-Maxwell system of Section 2.2 on the undeformed
disk :math:`|\mathbf x| < R`: fluid velocity :math:`\mathbf u`, pressure
:math:`p`, network velocity :math:`\mathbf U`, linearised network stress
:math:`\tau` (:math:`\sigma = GI + \tau`), drag :math:`\xi(\mathbf U -
\mathbf u)` on the fluid and its opposite on the network (Eq. 36):

.. math:: \mu\Delta\mathbf u - \nabla p + \xi(\mathbf U - \mathbf u) = 0,
          \qquad \nabla\cdot\mathbf u = 0                  \qquad (32, 33)

.. math:: \nabla\cdot\tau = \xi(\mathbf U - \mathbf u), \qquad
          \lambda_T\partial_t\tau + \tau = 2G\lambda_T D(\mathbf U)
          \qquad (34 \text{ linearised, A.5-A.6 with the fluid})

with :math:`D(\mathbf U) = \tfrac12(\nabla\mathbf U + \nabla\mathbf U^T)`.
Like :mod:`pvfem.expansion`, the stress is eliminated: the divergence of the
constitutive law is :math:`\lambda_T\partial_t\nabla\cdot\tau +
\nabla\cdot\tau = G\lambda_T\nabla\cdot(2D(\mathbf U)) =
G\lambda_T(\Delta\mathbf U + \nabla\nabla\cdot\mathbf U)`; substituting the
force balance and dividing by :math:`\lambda_T` (so that
:math:`\lambda_T = \infty` is the same code, ``1 / inf = 0``),

.. math:: \xi\,\partial_t(\mathbf U - \mathbf u)
          + \frac{\xi}{\lambda_T}(\mathbf U - \mathbf u)
          = G\,(\Delta\mathbf U + \nabla\nabla\cdot\mathbf U).

Conversely, given a solution of this with :math:`\mathbf U - \mathbf u = 0`
at :math:`t = 0`, the stress integrated from :math:`\tau(0) = 0` has a
divergence obeying the same linear ODE from the same (zero) start, so the
force balance holds at all times: nothing is lost by the elimination.  Only
the drag rate :math:`\mathbf W = \mathbf U - \mathbf u` carries a time
derivative; the fluid equations are a constraint (index-1 DAE).

Boundary and initial conditions: :math:`\mathbf U = U_0\mathbf n` on the
circle for :math:`t > 0` (Eq. 55), :math:`\mathbf u = 0` on the circle (the
fluid outside the network is at rest and the velocity is continuous; with
this choice :math:`\mathbf u = 0` is exact, see below), and :math:`\mathbf
U = \mathbf u = 0` at :math:`t = 0`.  The pressure is defined up to a
constant; the returned one has zero mean over the disk.

Exact solution.  For the radial :math:`\mathbf U = U_r(r,t)\mathbf e_r` of
the uncoupled problem (:mod:`pvfem.expansion`, series
:class:`pvfem.analytic.ExpansionSolution`), :math:`\xi\mathbf U = \nabla P`
with :math:`P = \xi\int_0^r U_r\,dr'`, so :math:`\mathbf u = 0`, :math:`p =
P + \text{const}` solves the fluid equations, and the network equation is
then the uncoupled one: the fluid stays at rest (as the paper states for
this test) and the network moves exactly as without fluid.

Space
-----
On the isoparametric quadratic mesh of :func:`pvfem.expansion.disk_mesh`:
:math:`\mathbf U, \mathbf u` in vector P2, :math:`p` in P1 (Taylor-Hood).
Weak form, for :math:`\mathbf V, \mathbf v` vanishing on the circle and all
:math:`q`:

.. math:: (\partial_t\mathbf W, \mathbf V) + \frac1{\lambda_T}(\mathbf W,
          \mathbf V) + \frac{G}{\xi}\big[(\nabla\mathbf U, \nabla\mathbf V)
          + (\nabla\cdot\mathbf U, \nabla\cdot\mathbf V)\big] = 0,
          \qquad \mathbf W = \mathbf U - \mathbf u,

.. math:: \mu(\nabla\mathbf u, \nabla\mathbf v)
          + \gamma(\nabla\cdot\mathbf u, \nabla\cdot\mathbf v)
          - (p, \nabla\cdot\mathbf v) - \xi(\mathbf U - \mathbf u, \mathbf v)
          = 0, \qquad -(\nabla\cdot\mathbf u, q) = 0.

The :math:`\gamma` term is grad-div stabilisation (below); it is consistent,
since :math:`\nabla\cdot\mathbf u = 0` for the exact solution.  The pressure
is fixed by pinning the P1 DOF nearest the centre to zero (its continuity
row dropped) and shifting the result to zero mean afterwards: the
continuity rows add up to :math:`(\nabla\cdot\mathbf u, 1) = \int\mathbf
u\cdot\mathbf n = 0` for every admissible :math:`\mathbf u`, so the dropped
row is implied by the others, and pinning keeps the matrix sparse (a mean
constraint would add a dense row and column).

Time
----
The scheme of :mod:`pvfem.expansion` applied to :math:`\mathbf W`: BDF2,
:math:`\tfrac{3}{2\Delta t}\mathbf W^{n+1} - \tfrac{1}{2\Delta t}(4\mathbf
W^n - \mathbf W^{n-1})` for :math:`\partial_t\mathbf W`, started by
``START_SUBSTEPS`` (= 1) backward-Euler step, the fluid equations imposed
at every new time level.  With :math:`c` the coefficient of the newest
value (:math:`1/\Delta t` or :math:`3/(2\Delta t)`), :math:`a = 1/\lambda_T`,
:math:`b = G/\xi` and :math:`F = \mu L + \gamma D_{\rm div} + \xi M`, the
block system for the interior velocity DOFs and the free pressure DOFs is

.. math:: \begin{pmatrix} (c+a)M + bK & -(c+a)M & 0 \\
                          -\xi M & F & -B^T \\
                          0 & -B & 0 \end{pmatrix}
          \begin{pmatrix} \mathbf U^{n+1} \\ \mathbf u^{n+1} \\ p^{n+1}
          \end{pmatrix}
          = \begin{pmatrix} M\mathbf h \\ 0 \\ 0 \end{pmatrix}
          - \text{lift of } \mathbf U = \mathbf g \text{ on the circle},

:math:`\mathbf h = \mathbf W^n/\Delta t` or :math:`(4\mathbf W^n - \mathbf
W^{n-1})/(2\Delta t)`.  Its two matrices (BE, BDF2) are assembled once and
each factorised once (``splu``, default COLAMD ordering: at mesh_size 0.07
MMD_ATA and reverse Cuthill-McKee were no faster, the symmetric
MMD_AT_PLUS_A 3-18 times slower), then reused.
If the discrete :math:`\mathbf u` were zero, the first block row would be
exactly :mod:`pvfem.expansion`'s system, so the network velocity differs
from the uncoupled one only through the spurious fluid velocity.  The zero
start vector is again :math:`\mathbf W(0^+)` (the argument of
:mod:`pvfem.expansion`: only :math:`M_{I\cdot}\mathbf W^0 = 0` enters), and
the fluid at :math:`0^+` is determined algebraically by :math:`\mathbf U`.

Pressure robustness and the grad-div default
--------------------------------------------
Taylor-Hood is not pressure-robust: the drag force :math:`\xi\mathbf U_h`
is a gradient only up to discretisation error, the P1 pressure cannot
balance all of it, and the remainder drives a spurious :math:`\mathbf u_h
\propto \xi/\mu`.  Measured (``ξ = 0.5, λ_T = 0.05, G = 1, U_0 = 10^{-2},
μ = 1``, ``dt = 1e-3``, outputs every 0.01 up to 0.1, maxima over the
outputs): "u" is max :math:`|\mathbf u|/U_0` at the P2 nodes, "dU" the max
over nodes of :math:`|\mathbf U - \mathbf U_{\rm plain}|/\max|\mathbf
U_{\rm plain}|` against :func:`pvfem.expansion.solve_expansion` on the same
mesh, "p" the pressure error at t = 0.1 against the exact :math:`P` (max over
vertices, best constant removed, relative to the range of :math:`P`):

====================  =========  =========  =========  =========  =========  =========
:math:`\gamma/\mu`    0          1          1e2        1e4        1e6        1e8
====================  =========  =========  =========  =========  =========  =========
h = 0.2:  u           6.9e-5     3.5e-5     2.5e-6     1.7e-7     1.4e-7     1.4e-7
h = 0.2:  dU          2.4e-6     1.2e-6     1.1e-7     7.1e-8     7.3e-8     7.2e-8
h = 0.1:  u           1.1e-5     5.6e-6     3.9e-7     2.7e-8     6.4e-9     6.0e-9
h = 0.1:  p           6.38e-3    6.37e-3    6.35e-3    6.35e-3    6.34e-3    1.71e-2
h = 0.07: u           3.0e-6     1.8e-6     1.1e-7     1.0e-8     1.6e-9     1.6e-9
h = 0.07: dU          6.1e-9     4.1e-9     2.5e-9     1.2e-9     1.2e-9     1.3e-9
h = 0.07: p           3.50e-3    3.51e-3    3.51e-3    3.52e-3    3.51e-3    3.28e-2
====================  =========  =========  =========  =========  =========  =========

* Plain Taylor-Hood (:math:`\gamma = 0`) misses the target
  :math:`|\mathbf u| < 10^{-6}U_0` at the default mesh_size 0.07 (3.0e-6,
  at early times, where :math:`\mathbf U` has its boundary layer).
* Grad-div penalises the non-divergence-free part of the discretely
  divergence-free velocities: :math:`\mathbf u_h` falls roughly like
  :math:`1/\gamma` and saturates at the part of the force that acts on
  *exactly* divergence-free P2 fields (:math:`\mathbf U_h` is not exactly a
  gradient), a plateau reached near :math:`\gamma/\mu = 10^5`.  Because the
  exact :math:`\mathbf u = 0` is exactly divergence-free, large
  :math:`\gamma` does no locking harm here.
* The spurious velocity scales as :math:`\xi/\mu` at fixed
  :math:`\gamma/\mu` (h = 0.07, :math:`\gamma/\mu = 10^4`: 1.0e-6, 1.0e-8,
  1.0e-10 :math:`U_0` for :math:`\mu` = 0.01, 1, 100), hence :math:`\gamma`
  is given relative to :math:`\mu`.  In the Darcy limit :math:`\mu \to 0`
  the fluid's own drag :math:`\xi\mathbf u` bounds it instead (h = 0.2,
  :math:`\gamma = 0`: 0.11 and 0.16 :math:`U_0` at :math:`\mu` = 1e-4,
  1e-8); for small :math:`\mu` raise ``grad_div_ratio`` (h = 0.07,
  :math:`\mu = 0.01`: 1.0e-6 :math:`U_0` at 1e4, 1.4e-7 at 1e6).
* The condition number of the BDF2 matrix grows like :math:`\gamma^2`
  (h = 0.2: 3.3e5, 6.2e8, 6.0e12, 6.0e16 at :math:`\gamma/\mu` = 0, 1e2,
  1e4, 1e6), and it is the pressure that suffers first (the "p" rows: lost
  at 1e8).  What matters is the absolute :math:`\gamma` against the other
  coefficients: at :math:`\mu = 100`, :math:`\gamma/\mu = 10^6`, i.e.
  :math:`\gamma = 10^8`, the pressure error is 3.6e-2 again.

Default :math:`\gamma = 10^4\mu` (``GRAD_DIV_RATIO``): at the default mesh
the spurious speed is 1.0e-8 :math:`U_0`, a factor 100 below the target and
within a factor 7 of the plateau, and the network velocity equals the
uncoupled one to 1.2e-9; the pressure is unchanged to 0.6 %, two decades
of :math:`\gamma` below where the direct solver starts to show.  Default
:math:`\mu = 1` (``VISCOSITY``, arbitrary units like the test's other
parameters; the paper states no viscosity for this test, and the exact
solution does not depend on it).

Accuracy and cost at the default setting (mesh_size 0.07, ``dt = 1e-3``):
network U_r_L2_rel 6.4e-6 at t = 0.1 against the series (the uncoupled
solver's value); pressure, in the :math:`L^2` norm relative to the RMS of
:math:`P`, second order (4.8e-2, 1.3e-2, 3.3e-3, 8.3e-4 at mesh_size 0.4,
0.2, 0.1, 0.05); 13 398 DOFs, two factorisations and 100 solves (its
cost is the ``expansion-fem-coupled`` row of ``pvcell bench``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse
from scipy.sparse.linalg import splu
from skfem import Basis, ElementTriP1, MeshTri2

from pvfem.expansion import (START_SUBSTEPS, ExpansionFields, NetworkSystem, assemble_network,
                             time_grid)
from pvfem.forms import (divergence, grad_div, profile_difference, unit, unit_load,
                         vector_laplace)

VISCOSITY = 1.0         # default fluid viscosity mu (arbitrary units, module doc)
GRAD_DIV_RATIO = 1e4    # default grad-div gamma / mu (measured, module doc)


# ---------------------------------------------------------------------------
# Discrete system


@dataclass(frozen=True)
class _CoupledSystem:
    network: NetworkSystem                # basis, mass, laplace_grad_div, DOF split, U = g
    L: scipy.sparse.csr_matrix      # vector_laplace
    D: scipy.sparse.csr_matrix      # grad_div
    B: scipy.sparse.csr_matrix      # divergence, shape (n_p, n_u)
    pressure_basis: Basis
    free: np.ndarray                # pressure DOFs solved for (all but the pinned one)
    load: np.ndarray                # unit_load: integral of each P1 basis function


def _assemble_coupled(mesh: MeshTri2, u0: float) -> _CoupledSystem:
    network = assemble_network(mesh, u0)
    V = network.basis
    # Same quadrature and isoparametric map as the velocity, so that B pairs
    # the two bases point by point.
    Q = V.with_element(ElementTriP1())
    pinned = int(np.argmin(np.linalg.norm(Q.doflocs, axis=0)))
    return _CoupledSystem(
        network=network,
        L=vector_laplace.assemble(V).tocsr(),
        D=grad_div.assemble(V).tocsr(),
        B=divergence.assemble(V, Q).tocsr(),
        pressure_basis=Q,
        free=np.delete(np.arange(Q.N), pinned),
        load=unit_load.assemble(Q),
    )


class _Stepper:
    """One implicit step of the block system (module doc) for the newest-value
    coefficient ``c``; returns full vectors ``(U, u, p)`` given the history
    ``h``.  The block matrix is factorised once."""

    def __init__(self, system: _CoupledSystem, c: float, a: float, b: float,
                 xi: float, mu: float, gamma: float):
        net = system.network
        I, Bd, g = net.interior, net.boundary, net.g
        network = ((c + a) * net.M + b * net.K).tocsr()
        fluid = (mu * system.L + gamma * system.D + xi * net.M).tocsr()
        M_II = net.M[I][:, I]
        div = system.B[system.free][:, I]
        A = scipy.sparse.bmat([[network[I][:, I], -(c + a) * M_II, None],
                               [-xi * M_II, fluid[I][:, I], -div.T],
                               [None, -div, None]], format="csc")
        self._lu = splu(A)
        # u = 0 on the circle, so only U's boundary values are lifted: into
        # the network rows and, through the drag xi U, into the fluid rows.
        self._lift = np.concatenate((network[I][:, Bd] @ g[Bd],
                                     -xi * (net.M[I][:, Bd] @ g[Bd]),
                                     np.zeros(len(system.free))))
        self._M_I = net.M[I]
        self._system = system

    def __call__(self, h: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        system = self._system
        I = system.network.interior
        n = len(I)
        rhs = -self._lift
        rhs[:n] += self._M_I @ h
        x = self._lu.solve(rhs)
        U = system.network.g.copy()
        U[I] = x[:n]
        u = np.zeros_like(U)
        u[I] = x[n:2 * n]
        p = np.zeros(system.pressure_basis.N)
        p[system.free] = x[2 * n:]
        # The pinned DOF only fixed the constant: report the zero-mean one.
        p -= (system.load @ p) / system.load.sum()
        return U, u, p


def _march(system: _CoupledSystem, a: float, b: float, xi: float, mu: float,
           gamma: float, dt: float, n_steps: int, out_steps: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """BDF2 on W = U - u from W(0) = 0 with a backward-Euler start; the DOF
    vectors of U, u and p at out_steps."""
    N = system.network.basis.N
    out = (np.zeros((len(out_steps), N)), np.zeros((len(out_steps), N)),
           np.zeros((len(out_steps), system.pressure_basis.N)))

    def record(n: int, fields: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
        for k in np.flatnonzero(out_steps == n):
            for target, value in zip(out, fields):
                target[k] = value

    if n_steps == 0:
        return out
    W_prev = np.zeros(N)   # equivalent to W(0+), see module doc
    tau = dt / START_SUBSTEPS
    euler = _Stepper(system, 1.0 / tau, a, b, xi, mu, gamma)
    W = W_prev
    for _ in range(START_SUBSTEPS):
        fields = euler(W / tau)
        W = fields[0] - fields[1]
    record(1, fields)
    bdf2 = _Stepper(system, 1.5 / dt, a, b, xi, mu, gamma)
    for n in range(2, n_steps + 1):
        fields = bdf2((4.0 * W - W_prev) / (2.0 * dt))
        W_prev, W = W, fields[0] - fields[1]
        record(n, fields)
    return out


# ---------------------------------------------------------------------------
# Public interface


@dataclass(frozen=True)
class CoupledFields:
    """Network, fluid and pressure of the coupled expansion scene at the
    output times.

    Attributes
    ----------
    network : ExpansionFields
        The network velocity, in the layout of the uncoupled solver
        (``t``, ``nodes``, ``U``, ``n_dofs`` = network DOFs, ``n_steps``,
        ``basis``).
    u : ndarray, shape (n_out, n_nodes, 2)
        Fluid velocity at the same P2 nodes (zero for the exact solution).
    p : ndarray, shape (n_out, n_vertices)
        Pressure at the mesh vertices (the P1 DOFs, which are the first
        ``n_vertices`` of ``network.nodes``), normalised to zero mean over
        the disk; ``p[k] = 0`` where ``t[k] = 0``.
    pressure_basis : skfem.Basis
        The scalar P1 basis of the pressure (for Functionals).
    n_dofs : int
        Number of all DOFs: network and fluid velocity, pressure.
    grad_div : float
        The grad-div coefficient gamma used (absolute, ``grad_div_ratio * mu``).
    """

    network: ExpansionFields
    u: np.ndarray
    p: np.ndarray
    pressure_basis: Basis
    n_dofs: int
    grad_div: float

    @property
    def vertices(self) -> np.ndarray:
        """The pressure nodes, shape (n_vertices, 2)."""
        return self.network.nodes[: self.p.shape[1]]


def solve_coupled_expansion(mesh: MeshTri2, *, xi: float, relaxation_time: float,
                            shear_modulus: float, u0: float, t_out: np.ndarray,
                            dt: float, mu: float = VISCOSITY,
                            grad_div_ratio: float = GRAD_DIV_RATIO) -> CoupledFields:
    """Network velocity, fluid velocity and pressure of the expansion scene
    with the fluid on ``mesh`` (module doc).

    Parameters
    ----------
    mesh : skfem.MeshTri2
        Curved disk mesh (:func:`pvfem.expansion.disk_mesh`).
    xi, relaxation_time, shear_modulus, u0 : float
        Drag coefficient, relaxation time (may be ``inf``), elastic modulus
        and boundary speed, as in :func:`pvfem.expansion.solve_expansion`.
    t_out : array_like
        Output times; every one a multiple of the step
        ``max(t_out) / ceil(max(t_out) / dt)`` (``ValueError`` otherwise).
    dt : float
        Largest time step.
    mu : float, optional
        Fluid viscosity.
    grad_div_ratio : float, optional
        Grad-div coefficient relative to the viscosity, ``gamma / mu`` (0:
        plain Taylor-Hood).

    Returns
    -------
    CoupledFields
    """
    if min(xi, shear_modulus, relaxation_time, mu) <= 0.0:
        raise ValueError("xi, shear_modulus, relaxation_time and mu must be positive")
    if not grad_div_ratio >= 0.0:
        raise ValueError("grad_div_ratio must be non-negative")
    t_out = np.asarray(t_out, dtype=np.float64)
    n_steps, out_steps = time_grid(t_out, dt)
    system = _assemble_coupled(mesh, u0)
    gamma = grad_div_ratio * mu
    U, u, p = _march(system, 1.0 / relaxation_time, shear_modulus / xi, xi, mu, gamma,
                     t_out.max() / n_steps if n_steps else dt, n_steps, out_steps)
    components = system.network.components

    def at_nodes(x: np.ndarray) -> np.ndarray:
        return np.stack([x[:, dofs] for dofs in components], axis=-1)

    V = system.network.basis
    network = ExpansionFields(t=t_out, nodes=np.ascontiguousarray(mesh.doflocs.T),
                              U=at_nodes(U), n_dofs=int(V.N), n_steps=n_steps, basis=V)
    return CoupledFields(network=network, u=at_nodes(u), p=p,
                         pressure_basis=system.pressure_basis,
                         n_dofs=int(2 * V.N + system.pressure_basis.N), grad_div=gamma)


def pressure_error_l2(fields: CoupledFields, k: int,
                      exact: Callable[[np.ndarray], np.ndarray]) -> float:
    """RMS over the disk of ``p - exact(r)`` at output ``k``, up to the best
    constant: ``sqrt(int (p - exact - c)^2 dx / area)`` with ``c`` the mean of
    ``p - exact``, by quadrature (Functional)."""
    basis = fields.pressure_basis
    p = basis.interpolate(fields.p[k])
    area = unit.assemble(basis)
    offset = profile_difference(exact, 1).assemble(basis, u=p) / area
    # Subtracting the constant inside the integrand (not mean^2 afterwards)
    # avoids cancellation when the error is small against the mean.
    shifted = profile_difference(lambda r: exact(r) + offset, 2).assemble(basis, u=p)
    return float(np.sqrt(shifted / area))
