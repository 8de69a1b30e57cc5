r"""Continuum reference for the linear expansion scene (Section 3.2, Appendix A).

The linearised Maxwell network on the undeformed disk of radius :math:`R`,
without fluid (Eqs. A.5-A.6): force balance :math:`\nabla\cdot\tau = \xi\mathbf
U` and :math:`\lambda_T\partial_t\tau + \tau = 2G\lambda_T D(\mathbf U)`.
Taking the divergence of the second and using the first, with
:math:`\nabla\cdot(2D(\mathbf U)) = \Delta\mathbf U + \nabla\nabla\cdot\mathbf
U`, gives the network velocity equation, divided here by :math:`\lambda_T` so
that the elastic limit :math:`\lambda_T = \infty` is the same code
(``1 / inf = 0``):

.. math:: \xi\,\partial_t\mathbf U + \frac{\xi}{\lambda_T}\mathbf U
          = G\,(\Delta\mathbf U + \nabla\nabla\cdot\mathbf U)
          \quad\text{in } |\mathbf x| < R,

.. math:: \mathbf U = U_0\,\mathbf n = U_0\,\mathbf x / R
          \text{ on } |\mathbf x| = R \text{ for } t > 0, \qquad
          \mathbf U = 0 \text{ at } t = 0.

For :math:`\mathbf U = U_r(r)\mathbf e_r`, :math:`\Delta\mathbf U +
\nabla\nabla\cdot\mathbf U = 2(U_r'' + U_r'/r - U_r/r^2)\mathbf e_r`, which is
Eq. A.8 (diffusivity :math:`2G\lambda_T/\xi`); its steady state is
:math:`V(r) = U_0 I_1(\alpha r)/I_1(\alpha R)`, :math:`\alpha =
\sqrt{\xi/(2G\lambda_T)}` (Eq. A.12), and the transient is the series A.13.

Space: weak form, for :math:`\mathbf V` vanishing on the circle,

.. math:: \xi(\partial_t\mathbf U, \mathbf V) + \frac{\xi}{\lambda_T}
          (\mathbf U, \mathbf V) + G\big[(\nabla\mathbf U, \nabla\mathbf V)
          + (\nabla\cdot\mathbf U, \nabla\cdot\mathbf V)\big] = 0,

in the vector P2 space on an isoparametric quadratic mesh (:func:`disk_mesh`:
gmsh with ``Mesh.ElementOrder 2``, so every boundary node, midside ones
included, lies on the circle).  Dirichlet values are the nodal interpolant of
:math:`U_0\mathbf x/|\mathbf x|` at the boundary DOFs; the interior DOFs are
solved for by condensation (manual interior/boundary split).

Time: BDF2 with a uniform step :math:`\Delta t`,

.. math:: \big(\tfrac{3}{2\Delta t} M + \tfrac1{\lambda_T} M
          + \tfrac{G}{\xi} K\big)\mathbf u^{n+1}
          = \tfrac1{2\Delta t} M (4\mathbf u^n - \mathbf u^{n-1}),

started by one backward-Euler step, :math:`(\tfrac1{\Delta t} M + \tfrac1{\lambda_T} M
+ \tfrac{G}{\xi} K)\mathbf u^1 = \tfrac1{\Delta t} M\mathbf u^0`
(``START_SUBSTEPS`` = 1 substep of :math:`\Delta t`).  Both system matrices
are constant (and symmetric positive definite): each is condensed and
factorised once (``splu``, symmetric ordering) and reused for every step.

The jump of the boundary data at :math:`t = 0`.  The semi-discrete system
:math:`M_{II}\dot{\mathbf u}_I + M_{IB}\dot{\mathbf g} + \dots = 0`, with
:math:`\mathbf g` jumping from 0 to its value, integrates across
:math:`t = 0` to the consistent state :math:`\mathbf u(0^+)`: boundary values
:math:`\mathbf g`, interior :math:`M_{II}\mathbf u_I = -M_{IB}\mathbf g`, the
:math:`L^2` projection of the initial field 0 onto the functions with the new
boundary values.  The marching only ever uses :math:`M_{I\cdot}\mathbf u^0`,
which is zero both for :math:`\mathbf u(0^-) = 0` and for
:math:`\mathbf u(0^+)`, so starting from the zero vector *is* starting from
:math:`\mathbf u(0^+)`; no projection needs solving.  That state is not
smooth (an :math:`O(\sqrt h)` boundary layer in :math:`L^2`), and its stiff
modes are what the scheme must damp.

Choice of scheme and start, measured on the paper's parameters
(:math:`\xi = 0.5, \lambda_T = 0.05, G = 1`), mesh_size 0.1: error at
t = 0.1 (vector :math:`L^2` norm / :math:`\sqrt{\text{area}}\,U_0`) against
the same mesh with :math:`\Delta t = 10^{-5}`:

=====================  =======  =======  =======  =======  =======
:math:`\Delta t`       1e-2     5e-3     2.5e-3   1.25e-3  6.25e-4
=====================  =======  =======  =======  =======  =======
Crank-Nicolson         9.3e-2   3.4e-2   5.0e-3   3.1e-5   2.4e-7
CN + 2 BE half-steps   2.6e-4   4.1e-5   4.9e-6   5.9e-7   1.5e-7
BDF2, 1 BE step        3.9e-4   5.9e-5   1.3e-5   2.9e-6   7.0e-7
BDF2, 4 BE substeps    3.5e-4   6.7e-5   1.6e-5   3.7e-6   9.0e-7
=====================  =======  =======  =======  =======  =======

* Plain CN rings: :math:`R(\infty) = -1` leaves the stiff modes of
  :math:`\mathbf u(0^+)` undamped, errors up to 9 % of :math:`U_0`, no order.
* CN with two backward-Euler half-steps (Rannacher) is accurate here, but
  its successive ratios (local orders 2.6, 3.1, 3.1, 2.0) are not yet
  asymptotic, and its error grows under mesh refinement: on mesh_size 0.05
  it is 4.6e-5, 7.3e-6 at :math:`\Delta t` = 5e-3, 2.5e-3 (vs 4.1e-5,
  4.9e-6 above) -- the stiffer modes a finer mesh adds are only damped by
  the two BE steps, CN itself keeps them with :math:`|R| \to 1`.
* BDF2 is L-stable: the same errors on both meshes (5.85e-5 and 1.25e-5 at
  5e-3 and 2.5e-3), local orders 2.73, 2.22, 2.11, 2.06.
* Substeps for the start (4 of :math:`\Delta t/4`, or a graded start that
  doubles from :math:`\Delta t/2^j` with variable-step BDF2) improve only the
  value at :math:`t = \Delta t` itself (at :math:`\Delta t` = 1e-3: 1.3e-2
  vs 4.5e-2); from :math:`t = 4\Delta t` on their error is larger than with
  one BE step, by up to a factor 1.9 for 4 substeps and 2.2 for the graded
  start (t = 0.05: 5.5e-5 and 6.3e-5 vs 2.8e-5; t = 0.1: 2.3e-6 and 2.5e-6
  vs 1.8e-6), because the early error is the uniform BDF2 steps' response to
  the non-smooth :math:`\mathbf u(0^+)` (:math:`O(\Delta t^2/t^2)`), not the
  start's.  Hence one BE step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import gmsh
import numpy as np
import scipy.sparse
from scipy.sparse.linalg import splu
from skfem import Basis, ElementTriP2, ElementVector, MeshTri2

from pvfem.mesh import elements, gmsh_model
from pvfem.forms import laplace_grad_div, mass, radial_misfit, unit

START_SUBSTEPS = 1  # backward-Euler substeps covering [0, dt] before BDF2 (module doc)


# ---------------------------------------------------------------------------
# Curved mesh


def disk_mesh(radius: float, mesh_size: float) -> MeshTri2:
    """Isoparametric quadratic triangle mesh of the disk ``|x| < radius``.

    gmsh (OpenCASCADE disk, Frontal-Delaunay, target edge ``mesh_size``) with
    ``Mesh.ElementOrder 2``: the midside nodes of boundary edges are placed on
    the exact circle, so the P2 geometry map is curved there.  Returned as a
    ``skfem.MeshTri2`` whose ``doflocs`` are the 6-node triangles' nodes.
    """
    if radius <= 0.0 or mesh_size <= 0.0:
        raise ValueError("radius and mesh_size must be positive")
    with gmsh_model("pvfem-disk"):
        gmsh.model.occ.addDisk(0.0, 0.0, 0.0, radius, radius)
        gmsh.model.occ.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeMin", mesh_size)
        gmsh.option.setNumber("Mesh.MeshSizeMax", mesh_size)
        gmsh.option.setNumber("Mesh.ElementOrder", 2)
        gmsh.model.mesh.generate(2)
        # gmsh's triangle6 order (vertices, then midsides of edges 01, 12, 20) is
        # the one MeshTri2 accepts as extra rows of t; it renumbers to DOF order.
        points, t, _ = elements(9, 6)
    return MeshTri2(np.ascontiguousarray(points.T), np.ascontiguousarray(t.T))


# ---------------------------------------------------------------------------
# Discrete system


def _component_dofs(basis: Basis) -> tuple[np.ndarray, np.ndarray]:
    """Vector DOFs of each component, in the scalar P2 node order.

    The scalar P2 nodes are the vertices followed by the edge midpoints;
    ``ElementVector`` numbers both components at each of them.
    """
    return tuple(np.concatenate((basis.nodal_dofs[c], basis.facet_dofs[c]))
                 for c in range(2))


@dataclass(frozen=True)
class NetworkSystem:
    """The assembled network-velocity problem on one mesh (shared with :mod:`pvfem.coupled`)."""

    basis: Basis
    M: scipy.sparse.csr_matrix      # mass
    K: scipy.sparse.csr_matrix      # laplace_grad_div
    interior: np.ndarray            # DOFs solved for
    boundary: np.ndarray            # Dirichlet DOFs
    g: np.ndarray                   # full vector, boundary values, zero inside
    components: tuple[np.ndarray, np.ndarray]


def assemble_network(mesh: MeshTri2, u0: float) -> NetworkSystem:
    """Mass, ``laplace_grad_div``, the interior/boundary DOF split and the boundary values ``U0 n``."""
    basis = Basis(mesh, ElementVector(ElementTriP2()))
    M = mass.assemble(basis).tocsr()
    K = laplace_grad_div.assemble(basis).tocsr()
    boundary = basis.get_dofs().flatten()
    interior = basis.complement_dofs(boundary)
    components = _component_dofs(basis)
    g = np.zeros(basis.N)
    for c in range(2):
        on_circle = np.isin(components[c], boundary)
        dofs = components[c][on_circle]
        x = basis.doflocs[:, dofs]
        g[dofs] = u0 * x[c] / np.linalg.norm(x, axis=0)   # U0 n, n = x / |x|
    return NetworkSystem(basis, M, K, interior, boundary, g, components)


class _Stepper:
    """One implicit step ``(c M + a M + b K) u_new = M h`` with u = g on the circle.

    ``c`` is the coefficient of the newest value in the difference quotient,
    ``a = 1/lambda_T``, ``b = G/xi``.  The condensed matrix is factorised once.
    """

    def __init__(self, system: NetworkSystem, c: float, a: float, b: float):
        A = ((c + a) * system.M + b * system.K).tocsr()
        I, B = system.interior, system.boundary
        self._lu = splu(A[I][:, I].tocsc(), permc_spec="MMD_AT_PLUS_A",
                        options={"SymmetricMode": True})
        self._M_I = system.M[I]
        self._lift = A[I][:, B] @ system.g[B]
        self._system = system

    def __call__(self, h: np.ndarray) -> np.ndarray:
        u = self._system.g.copy()
        u[self._system.interior] = self._lu.solve(self._M_I @ h - self._lift)
        return u


def _march(system: NetworkSystem, a: float, b: float, dt: float, n_steps: int,
           out_steps: np.ndarray) -> np.ndarray:
    """BDF2 from u(0) = 0 with a backward-Euler start; DOF vectors at out_steps."""
    out = np.zeros((len(out_steps), system.basis.N))
    wanted = {int(n): [] for n in out_steps}
    for k, n in enumerate(out_steps):
        wanted[int(n)].append(k)
    u_prev = np.zeros(system.basis.N)   # equivalent to u(0+), see module doc
    if n_steps == 0:
        return out
    tau = dt / START_SUBSTEPS
    euler = _Stepper(system, 1.0 / tau, a, b)
    u = u_prev
    for _ in range(START_SUBSTEPS):
        u = euler(u / tau)
    for k in wanted.get(1, []):
        out[k] = u
    bdf2 = _Stepper(system, 1.5 / dt, a, b)
    for n in range(2, n_steps + 1):
        u_prev, u = u, bdf2((4.0 * u - u_prev) / (2.0 * dt))
        for k in wanted.get(n, []):
            out[k] = u
    return out


# ---------------------------------------------------------------------------
# Public interface


@dataclass(frozen=True)
class ExpansionFields:
    """Network velocity of the expansion scene at the output times.

    Attributes
    ----------
    t : ndarray, shape (n_out,)
        Output times (as requested).
    nodes : ndarray, shape (n_nodes, 2)
        The scalar P2 nodes (mesh vertices, then edge midpoints).
    U : ndarray, shape (n_out, n_nodes, 2)
        Velocity at those nodes; ``U[k] = 0`` where ``t[k] = 0``.
    n_dofs : int
        Number of vector velocity DOFs (``2 * n_nodes``).
    n_steps : int
        Number of time steps of the (uniform) step ``t.max() / n_steps``;
        the first of them is made of ``START_SUBSTEPS`` backward-Euler
        substeps.
    basis : skfem.Basis
        The vector P2 basis the velocity lives in (for Functionals).
    """

    t: np.ndarray
    nodes: np.ndarray
    U: np.ndarray
    n_dofs: int
    n_steps: int
    basis: Basis


def time_grid(t_out: np.ndarray, dt: float) -> tuple[int, np.ndarray]:
    """Number of uniform steps (of size <= dt) reaching max(t_out), and the
    step index of every output time; the times must lie on that grid."""
    if dt <= 0.0:
        raise ValueError("dt must be positive")
    if t_out.ndim != 1 or np.any(t_out < 0.0):
        raise ValueError("t_out must be a 1-D array of non-negative times")
    t_max = float(t_out.max()) if t_out.size else 0.0
    if t_max == 0.0:
        return 0, np.zeros(t_out.shape, dtype=np.int64)
    n_steps = int(np.ceil(t_max / dt * (1.0 - 1e-12)))
    step = t_max / n_steps
    out_steps = np.rint(t_out / step).astype(np.int64)
    if np.any(np.abs(out_steps * step - t_out) > 1e-9 * step):
        raise ValueError(
            f"every output time must be a multiple of the step {step:g} "
            f"(= max(t_out) / {n_steps}, the largest step <= dt hitting max(t_out))")
    return n_steps, out_steps


def solve_expansion(mesh: MeshTri2, *, xi: float, relaxation_time: float,
                    shear_modulus: float, u0: float, t_out: np.ndarray,
                    dt: float) -> ExpansionFields:
    """Network velocity of the linear expansion scene on ``mesh`` (module doc).

    ``relaxation_time`` may be ``inf`` (purely elastic network).  The step is
    ``max(t_out) / ceil(max(t_out) / dt)``; every output time must be a
    multiple of it (``ValueError`` otherwise).
    """
    if xi <= 0.0 or shear_modulus <= 0.0 or relaxation_time <= 0.0:
        raise ValueError("xi, shear_modulus and relaxation_time must be positive")
    t_out = np.asarray(t_out, dtype=np.float64)
    n_steps, out_steps = time_grid(t_out, dt)
    system = assemble_network(mesh, u0)
    x = _march(system, 1.0 / relaxation_time, shear_modulus / xi,
               t_out.max() / n_steps if n_steps else dt, n_steps, out_steps)
    U = np.stack([x[:, dofs] for dofs in system.components], axis=-1)
    return ExpansionFields(t=t_out, nodes=np.ascontiguousarray(mesh.doflocs.T),
                           U=U, n_dofs=int(system.basis.N), n_steps=n_steps,
                           basis=system.basis)


def _dof_vector(fields: ExpansionFields, k: int) -> np.ndarray:
    x = np.zeros(fields.n_dofs)
    for c, dofs in enumerate(_component_dofs(fields.basis)):
        x[dofs] = fields.U[k, :, c]
    return x


def radial_error_l2(fields: ExpansionFields, k: int,
                    exact: Callable[[np.ndarray], np.ndarray]) -> float:
    """RMS over the disk of ``U.e_r - exact(r)`` at output ``k``:
    ``sqrt(int (U.e_r - exact(r))^2 dx / area)``, by quadrature (Functional)."""
    u = fields.basis.interpolate(_dof_vector(fields, k))
    misfit = radial_misfit(exact).assemble(fields.basis, u=u)
    area = unit.assemble(fields.basis)
    return float(np.sqrt(misfit / area))
