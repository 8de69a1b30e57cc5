r"""Continuum reference for the cell-relaxation scene: the cell model linearised about the circle.

The cell of Section 4.1 (network, cytosol, membrane-cortex) alone in
unbounded Stokes fluid, linearised about its rest state: the disk
:math:`\Omega = \{|\mathbf x| < R\}` with a stress-free network
(:class:`lagrangian.elasticity.StandardNeoHookean`) and the membrane
:math:`\Gamma = \{|\mathbf x| = R\}` at tension ``γ``.  Fields on the
undeformed configuration: fluid velocity :math:`\mathbf u` and pressure
:math:`p` in the whole plane (truncated to the disk :math:`|\mathbf x| <
R_\infty`), network velocity :math:`\mathbf U`, network displacement
:math:`\mathbf d = \mathbf X - \mathbf x` and elastic displacement
:math:`\mathbf e = \mathbf X - \mathbf s` in :math:`\Omega`.

Equations
---------
Eq. 37 with Eqs. 56 and 61: the drag on the fluid equals the network's
elastic force, so the fluid is one Stokes fluid (viscosity ``μ`` inside and
out) driven by the network's force and the membrane's,

.. math:: \mu\Delta\mathbf u - \nabla p + \nabla\cdot\tau(\mathbf e)\,\chi_\Omega
          + \mathbf f_{\Gamma} = 0, \qquad \nabla\cdot\mathbf u = 0,

with the linearised stress of the law (``δP = G(H + H^T - tr H I) + K tr H I``)

.. math:: \tau(\mathbf e) = 2G\,\varepsilon(\mathbf e) + (K - G)\,(\nabla\cdot\mathbf e)\,I .

The network moves with the fluid plus its elastic force over ``ξ``
(Eq. 63) and, at the membrane, with the fluid (Eq. 62):

.. math:: \xi(\mathbf U - \mathbf u) = \nabla\cdot\tau(\mathbf e) \text{ in } \Omega,
          \qquad \mathbf U = \mathbf u \text{ on } \Gamma .

Eq. 35 linearised (``A = I``): :math:`\partial_t\mathbf s = (\mathbf X - \mathbf
s)/\lambda_T`, so

.. math:: \partial_t\mathbf d = \mathbf U, \qquad
          \partial_t\mathbf e = \mathbf U - \mathbf e/\lambda_T,

which is the linear Maxwell network, :math:`\partial_t\tau + \tau/\lambda_T =
\tau(\mathbf U)` (``λ_T = inf``: elastic).

Membrane (Eqs. 58-59 linearised)
--------------------------------
The membrane's reference is the circle (arc length ``s = Rα``), its
displacement :math:`\mathbf w = \mathbf d|_\Gamma = w_r\mathbf e_r + w_\theta\mathbf
e_\theta`.  Its energy is :math:`E = \oint[\gamma|\mathbf X_s| + \tfrac k2(|\mathbf
X_s| - 1)^2]ds`.  The rest pressure jump ``γ/R`` moves with the interface:
writing the pressure as :math:`(\gamma/R)\chi_{\Omega(t)} + p`, its work
:math:`-(\gamma/R)\oint_{\Gamma(t)}\mathbf v\cdot\mathbf n` joins the
membrane's, which is then the first variation of :math:`E - (\gamma/R)A(t)`,
stationary at the circle.  With :math:`|\mathbf X_\alpha| = R + (w_\theta' +
w_r) + (w_r' - w_\theta)^2/(2R) + \dots` and the enclosed area
:math:`A = \pi R^2 + R\oint w_r + \tfrac12\oint(w_r^2 + w_\theta^2 -
2w_\theta w_r')\,d\alpha`, the linear terms cancel and the quadratic ones
give :math:`\tfrac1{2R}\oint[\gamma(w_r'^2 - w_r^2) + k(w_\theta' + w_r)^2]d\alpha`.
Its Hessian is the membrane's (linear) force on the fluid,
:math:`\langle\mathbf f_\Gamma, \mathbf v\rangle = -S(\mathbf w, \mathbf v)`,

.. math:: S(\mathbf w, \mathbf v) = \oint_\Gamma \gamma\Big(\partial_s w_r\,\partial_s v_r
          - \frac{w_r v_r}{R^2}\Big) + k\,(\partial_s\mathbf w\cdot\mathbf e_\theta)
          (\partial_s\mathbf v\cdot\mathbf e_\theta)\,ds,

with :math:`\partial_s w_r = \partial_s\mathbf w\cdot\mathbf e_r + w_\theta/R`
and :math:`\partial_s\mathbf w\cdot\mathbf e_\theta = \partial_s w_\theta +
w_r/R` (the stretch).  For ``k = 0`` and :math:`w_r = aR\cos n\theta` this
is the normal force :math:`-\gamma(n^2-1)w_r/R^2` of the scene's exact rate.

Weak form
---------
For all :math:`\mathbf v` vanishing on :math:`|\mathbf x| = R_\infty`, all
:math:`\mathbf V` vanishing on :math:`\Gamma` and all :math:`q`:

.. math:: \mu(\nabla\mathbf u, \nabla\mathbf v) - (p, \nabla\cdot\mathbf v)
          + (\tau(\mathbf e), \varepsilon(\mathbf v))_\Omega + S(\mathbf d, \mathbf v) = 0,

.. math:: \xi(\mathbf U - \mathbf u, \mathbf V)_\Omega + (\tau(\mathbf e), \varepsilon(\mathbf V))_\Omega = 0,
          \qquad (\nabla\cdot\mathbf u, q) = 0 .

The network's term :math:`(\tau, \varepsilon(\mathbf v))_\Omega` is
:math:`-(\nabla\cdot\tau, \mathbf v)_\Omega + \oint_\Gamma\tau\mathbf n\cdot\mathbf v`:
its force on the fluid inside and its traction on the membrane, as the
particle method's boundary nodes hand their network force to the fluid.

Space: one isoparametric quadratic mesh of the outer disk that contains
``Γ`` as a curve of its edges (gmsh, midside nodes on both circles);
vector P2 for :math:`\mathbf u` over the whole disk and for
:math:`\mathbf U, \mathbf d, \mathbf e` on the cell's elements (sharing the
DOFs, ``U = u`` on ``Γ`` by identification); P1 pressure, *discontinuous
across* ``Γ`` (one P1 space on the cell's elements, one outside): the
membrane's normal force and the network's traction make the pressure jump
there, which a continuous P1 pressure cannot represent.  The pressure is
fixed by pinning one outer DOF (the continuity rows sum to
:math:`\oint_{R_\infty}\mathbf u\cdot\mathbf n = 0`).  Element size ``h`` in
the cell, growing like ``h r / R`` outside, so that a far outer boundary
costs little.

Truncation: no-slip at :math:`R_\infty` in place of rest at infinity.  For
mode ``n`` the outside flow decays like :math:`r^{1-n}`.  Measured (h = 2
µm, mode 2): the membrane-only rate is off by 1.18e-2, 8.7e-4 and 1.5e-4 at
:math:`R_\infty/R` = 16, 64, 256 (the last at the mesh's floor), the whole
cell's amplitude history by 3.5e-4 and 1.7e-5 ``a0`` at 64 and 256 against
1024: an :math:`(R/R_\infty)^2` law (:mod:`comparisons.studies.cell_relaxation`).
The element size grows like ``r`` outside, so the far disk costs few DOFs
(6 195, 7 725, 9 363 at 64, 256, 1024 with h = 2).

Solver: ``splu`` with its default COLAMD ordering, the unknowns ordered
(u, U, p) against the rows (fluid, network, continuity) so that the
diagonal blocks are each equation's own.  Its fill is large (1.8e6 factor
entries for 4 353 unknowns); ``MMD_AT_PLUS_A`` did not finish within two
minutes on 23 000 unknowns, so the default ordering stays.  SuperLU's
diagonal pivot threshold is lowered from 1 (partial pivoting) to
:data:`DIAG_PIVOT_THRESH`, so that it keeps a diagonal pivot within a
factor 100 of the column's largest: on the report's reference system (h =
1 µm, 29 357 unknowns) the factors hold 13.6e6 entries instead of 18.0e6
and each of the time loop's solves costs about a sixth less, with a
residual of 1e-10 against 3e-9 of the right-hand side.

Time: BDF2 in ``d`` and ``e``, the fluid and the network velocity at the new
level, started from the rates at ``t = 0`` (the same system with no time
terms) and the level one Taylor step before (the data are smooth, so the
start keeps the second order; a backward-Euler start step left 1.3e-3 a0 at
``dt = 2.5e-4`` s): with :math:`\mathbf e^{n+1} = \alpha
\mathbf U^{n+1} + \mathbf h_e`, :math:`\mathbf d^{n+1} = \beta\mathbf U^{n+1}
+ \mathbf h_d` substituted, one linear system in
:math:`(\mathbf U_I, \mathbf u, p)` per step, factorised once per scheme
(``splu``) as in :mod:`pvfem.expansion`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import gmsh
import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu
from skfem import (Basis, BilinearForm, ElementTriP1, ElementTriP2, ElementVector, FacetBasis,
                   Functional, MeshTri2)
from skfem.helpers import ddot, div, dot, grad, sym_grad

from pvfem.expansion import time_grid
from pvfem.forms import divergence, mass, vector_laplace
from pvfem.mesh import elements, gmsh_model

#: SuperLU's diagonal pivot threshold for the coupled system (module doc, "Solver").
DIAG_PIVOT_THRESH = 0.01


# ---------------------------------------------------------------------------
# Forms



def network_stiffness(shear_modulus: float, bulk_modulus: float) -> BilinearForm:
    """``(τ(e), ε(v))`` with ``τ = 2G ε + (K - G) tr ε I`` (the standard law linearised)."""

    @BilinearForm
    def stiffness(u, v, w):
        return 2.0 * shear_modulus * ddot(sym_grad(u), sym_grad(v)) + (bulk_modulus - shear_modulus) * div(u) * div(v)

    return stiffness


def _polar(x):
    r = np.sqrt(x[0] ** 2 + x[1] ** 2)
    e_r = x / r
    return r, e_r, np.array([-e_r[1], e_r[0]])


def membrane_form(gamma: float, k: float) -> BilinearForm:
    """``S(w, v)`` of the module doc on the facets of ``Γ``."""

    def parts(u, x):
        r, e_r, e_t = _polar(x)
        ds = np.einsum("ij...,j...->i...", grad(u), e_t)       # ∂_s w = (grad w) e_θ
        w_r, w_t = dot(u, e_r), dot(u, e_t)
        return dot(ds, e_r) + w_t / r, dot(ds, e_t), w_r, r

    @BilinearForm
    def form(u, v, w):
        du_r, stretch_u, u_r, r = parts(u, w.x)
        dv_r, stretch_v, v_r, _ = parts(v, w.x)
        return gamma * (du_r * dv_r - u_r * v_r / r**2) + k * stretch_u * stretch_v

    return form


def mode_functional(n: int) -> Functional:
    """``∮ (d·e_r) cos nθ ds`` of the field ``w['d']`` on ``Γ``."""

    @Functional
    def coefficient(w):
        r, e_r, _ = _polar(w.x)
        theta = np.arctan2(w.x[1], w.x[0])
        return dot(w["d"], e_r) * np.cos(n * theta)

    return coefficient


def start_displacement(x: np.ndarray, radius: float, n: int, a: float) -> np.ndarray:
    """The start's displacement ``a R (Re f', -Im f')``, ``f' = ((x + iy)/R)^(n-1)``, at points ``x`` (2, ...).

    The gradient of the harmonic ``φ = a R Re(z^n) / (n R^(n-1))``: on the circle
    ``a R (cos nθ e_r - sin nθ e_θ)``; divergence-free, and its linearised
    stress ``2G ∇∇φ`` is divergence-free (scene doc of ``cell-relaxation``).
    """
    z = (x[0] + 1j * x[1]) / radius
    derivative = z ** (n - 1)
    return a * radius * np.array([derivative.real, -derivative.imag])


# ---------------------------------------------------------------------------
# Mesh


def cell_mesh(radius: float, outer_radius: float, mesh_size: float) -> tuple[MeshTri2, np.ndarray]:
    """Curved P2 mesh of ``|x| < outer_radius`` with the circle ``|x| = radius`` on its edges.

    Size ``mesh_size`` in the cell, ``mesh_size r / radius`` outside.
    Returns the mesh and a boolean mask of the cell's elements.
    """
    with gmsh_model("pvfem-cell"):
        occ = gmsh.model.occ
        outer = occ.addDisk(0.0, 0.0, 0.0, outer_radius, outer_radius)
        inner = occ.addDisk(0.0, 0.0, 0.0, radius, radius)
        occ.fragment([(2, outer)], [(2, inner)])
        occ.synchronize()
        field = gmsh.model.mesh.field.add("MathEval")
        gmsh.model.mesh.field.setString(field, "F", f"{mesh_size}*Max(1, Sqrt(x*x+y*y)/{radius})")
        gmsh.model.mesh.field.setAsBackgroundMesh(field)
        for name in ("Mesh.MeshSizeExtendFromBoundary", "Mesh.MeshSizeFromPoints", "Mesh.MeshSizeFromCurvature"):
            gmsh.option.setNumber(name, 0)
        gmsh.option.setNumber("Mesh.ElementOrder", 2)
        gmsh.model.mesh.generate(2)
        points, t, _ = elements(9, 6)
    mesh = MeshTri2(np.ascontiguousarray(points.T), np.ascontiguousarray(t.T))
    centres = mesh.p[:, mesh.t].mean(axis=1)
    inside = np.hypot(centres[0], centres[1]) < radius
    return mesh, inside


# ---------------------------------------------------------------------------
# Problem and solution


@dataclass(frozen=True)
class CellProblem:
    """Physical parameters (units of :mod:`lagrangian.cell`: µm, s, pN/µm)."""

    radius: float
    mode: int
    amplitude: float
    shear_modulus: float
    bulk_modulus: float
    gamma: float
    k: float
    mu: float
    xi: float
    relaxation_time: float


@dataclass(frozen=True)
class CellFields:
    """The membrane's mode amplitude at the output times, and the size of the discretisation."""

    t: np.ndarray
    amplitude: np.ndarray
    n_dofs: int
    n_steps: int


def _selector(rows: int, columns: np.ndarray) -> sp.csr_matrix:
    return sp.csr_matrix((np.ones(len(columns)), (columns, np.arange(len(columns)))), shape=(rows, len(columns)))


def solve_cell_relaxation(problem: CellProblem, *, mesh_size: float, outer_radius: float, t_out: np.ndarray,
                          dt: float) -> CellFields:
    """March the linearised cell (module doc) and return the membrane's mode-``n`` amplitude.

    Parameters
    ----------
    problem : CellProblem
        The cell; ``relaxation_time`` may be ``inf``, the moduli, ``γ`` and
        ``k`` zero.
    mesh_size : float
        Element size ``h`` in the cell (µm); ``h r / R`` outside.
    outer_radius : float
        Radius of the no-slip outer disk (µm).
    t_out : array_like
        Output times (s), each a multiple of the step
        ``max(t_out) / ceil(max(t_out) / dt)`` (:func:`pvfem.expansion.time_grid`).
    dt : float
        Largest time step (s).

    Returns
    -------
    CellFields
        ``amplitude[k] = ∮ (d·e_r) cos nθ ds / (π R²)`` at ``t_out[k]``.
    """
    pr = problem
    t_out = np.asarray(t_out, dtype=float)
    n_steps, out_steps = time_grid(t_out, dt)
    step = t_out.max() / n_steps if n_steps else dt
    mesh, inside = cell_mesh(pr.radius, outer_radius, mesh_size)
    element = ElementVector(ElementTriP2())
    V = Basis(mesh, element)
    cell_elements = np.flatnonzero(inside)
    outer_elements = np.flatnonzero(~inside)
    Vc = Basis(mesh, element, elements=cell_elements)
    Qc = Basis(mesh, ElementTriP1(), elements=cell_elements, quadrature=Vc.quadrature)
    Vo = Basis(mesh, element, elements=outer_elements)
    Qo = Basis(mesh, ElementTriP1(), elements=outer_elements, quadrature=Vo.quadrature)
    # Facets of Γ: between a cell element and an outer one.
    f2t = mesh.f2t
    interior_facets = np.flatnonzero(f2t[1] >= 0)
    gamma_facets = interior_facets[inside[f2t[0, interior_facets]] != inside[f2t[1, interior_facets]]]
    Vg = FacetBasis(mesh, element, facets=gamma_facets)

    N = V.N
    L = vector_laplace.assemble(V)
    M = mass.assemble(Vc)
    K = network_stiffness(pr.shear_modulus, pr.bulk_modulus).assemble(Vc)
    S = membrane_form(pr.gamma, pr.k).assemble(Vg)
    Bc = divergence.assemble(Vc, Qc).tocsr()
    Bo = divergence.assemble(Vo, Qo).tocsr()

    cell_dofs = np.unique(Vc.element_dofs)
    gamma_dofs = V.get_dofs(gamma_facets).flatten()
    interior = np.setdiff1d(cell_dofs, gamma_dofs)
    outer_boundary = V.get_dofs().flatten()
    free = np.setdiff1d(np.arange(N), outer_boundary)
    pc = np.unique(Qc.element_dofs)
    po = np.unique(Qo.element_dofs)
    pinned = po[np.argmax(np.hypot(*Qo.doflocs[:, po]))]
    po = po[po != pinned]

    ZI = _selector(N, interior)
    ZF = _selector(N, free)
    ZG = sp.diags(np.isin(np.arange(N), gamma_dofs).astype(float))
    a_lambda = 0.0 if math.isinf(pr.relaxation_time) else 1.0 / pr.relaxation_time

    def system(c: float):
        # e_new = alpha U + h_e, d_new = beta U + h_d, c the newest-value coefficient
        # (c = inf: the static system giving U from given e, d).
        alpha, beta = (0.0, 0.0) if math.isinf(c) else (1.0 / (c + a_lambda), 1.0 / c)
        E = alpha * K + beta * S
        # Unknowns (u, U_I, p_cell, p_outer), rows (fluid, network, continuity): the
        # diagonal blocks are the fluid's and the network's own (SuperLU pivots on them).
        A = sp.bmat([
            [ZF.T @ (pr.mu * L + E @ ZG) @ ZF, ZF.T @ E @ ZI, -(Bc[pc] @ ZF).T, -(Bo[po] @ ZF).T],
            [ZI.T @ (pr.xi * M @ (ZG - sp.identity(N)) + alpha * K @ ZG) @ ZF, ZI.T @ (pr.xi * M + alpha * K) @ ZI,
             None, None],
            [-(Bc[pc] @ ZF), None, None, None],
            [-(Bo[po] @ ZF), None, None, None],
        ], format="csc")
        return splu(A, diag_pivot_thresh=DIAG_PIVOT_THRESH), alpha, beta

    nI, nF = len(interior), len(free)

    def solve(lu, h_e, h_d):
        # U from e = alpha U + h_e and d = beta U + h_d (alpha = beta = 0: e = h_e, d = h_d).
        rhs = np.zeros(nI + nF + len(pc) + len(po))
        rhs[:nF] = -(ZF.T @ (K @ h_e + S @ h_d))
        rhs[nF:nF + nI] = -(ZI.T @ (K @ h_e))
        x = lu.solve(rhs)
        u, U_I = x[:nF], x[nF:nF + nI]
        return ZI @ U_I + ZG @ (ZF @ u)

    # Start: the nodal interpolant of start_displacement at the cell's DOFs.
    start = np.zeros(N)
    comp = np.asarray(V.nodal_dofs), np.asarray(V.facet_dofs)
    for c in range(2):
        dofs = np.concatenate([comp[0][c], comp[1][c]])
        start[dofs] = start_displacement(V.doflocs[:, dofs], pr.radius, pr.mode, pr.amplitude)[c]
    on_cell = np.zeros(N)
    on_cell[cell_dofs] = 1.0
    d = start * on_cell
    e = d.copy()

    coefficient = mode_functional(pr.mode)

    def amplitude(d_vec):
        return coefficient.assemble(Vg, d=Vg.interpolate(d_vec)) / (math.pi * pr.radius**2)

    out = np.zeros(len(t_out))
    for kk in np.flatnonzero(out_steps == 0):
        out[kk] = amplitude(d)
    if n_steps:
        # The start: the rates at t = 0 from the static system, and the level before it
        # by one Taylor step back, so that BDF2 starts with its own order (the data are
        # smooth; a backward-Euler start step left 1.3e-3 a0 at dt = 2.5e-4 s).
        lu, _, _ = system(math.inf)
        U0 = solve(lu, e, d)
        d_prev, e_prev = d - step * U0, e - step * (U0 - a_lambda * e)
        lu, alpha, beta = system(1.5 / step)
        for n in range(1, n_steps + 1):
            h_e = alpha * (4.0 * e - e_prev) / (2.0 * step)
            h_d = beta * (4.0 * d - d_prev) / (2.0 * step)
            U = solve(lu, h_e, h_d)
            d_prev, e_prev = d, e
            d, e = beta * U + h_d, alpha * U + h_e
            for kk in np.flatnonzero(out_steps == n):
                out[kk] = amplitude(d)
    n_dofs = int(N + nI + len(pc) + len(po) + 1)
    return CellFields(t=t_out, amplitude=out, n_dofs=n_dofs, n_steps=int(n_steps))
