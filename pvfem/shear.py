r"""Continuum reference for the prescribed-motion (oscillatory shear) scene.

The network velocity :math:`\mathbf U(\mathbf x, t)` is prescribed; for the
paper's scene (Section 3.1) it is the oscillatory linear shear

.. math:: \mathbf U = (\gamma y \cos(2\pi\omega t), 0),          \qquad (38)

whose gradient, with the convention :math:`(\nabla\mathbf U)_{ij} =
\partial U_i / \partial x_j`, is the spatially constant
:math:`\nabla\mathbf U = \begin{pmatrix}0 & \gamma\cos(2\pi\omega t)\\ 0 & 0
\end{pmatrix}` (Eq. 40).  The solver accepts any velocity callable: it is
interpolated into a P2 vector finite-element space :math:`\mathbf U_h` on a
scikit-fem ``MeshTri``, and :math:`\nabla\mathbf U_h` drives, at every
quadrature point, the pointwise constitutive ODEs of one of three models
(:math:`\lambda_T` = ``relaxation_time``, :math:`G` = ``shear_modulus``):

``"relaxation"`` -- the paper's model, relaxation of the deformation gradient
    (Eqs. 21-22) with the neo-Hookean stress (Eqs. 14-15):

    .. math:: \lambda_T\Big(\frac{\partial\mathcal A}{\partial t}
              - \nabla\mathbf U\,\mathcal A\Big) = I - \mathcal A,
              \quad \mathcal A(0) = I, \qquad
              \sigma = G\,\mathcal A\mathcal A^T.

``"linear-maxwell"`` -- the linearised Maxwell model about :math:`\sigma = GI`
    (Eq. 50):

    .. math:: \lambda_T\frac{\partial\tau}{\partial t} + \tau
              = 2\lambda_T G D, \quad D = \tfrac12(\nabla\mathbf U
              + \nabla\mathbf U^T), \quad \tau(0) = 0, \qquad
              \sigma = GI + \tau.

``"ucm"`` -- the upper-convected Maxwell model (Eq. 18):

    .. math:: \lambda_T\Big(\frac{\partial\sigma}{\partial t}
              - \nabla\mathbf U\,\sigma - \sigma\,\nabla\mathbf U^T\Big)
              + \sigma = GI, \quad \sigma(0) = GI.

For the shear of Eq. 38 the paper's model has the closed form of Eqs. 45-49
(:math:`\mathcal A_{12}` of Eq. 46, :math:`\sigma_{11} = G + G\mathcal
A_{12}^2`), and the linearised Maxwell stress is :math:`\tau_{12} = G\mathcal
A_{12}` (Eqs. 51-52).

Scope of the spatial model
--------------------------
The quadrature points are fixed in space and the advection terms
:math:`\mathbf U\cdot\nabla\mathcal A` and :math:`\mathbf U\cdot\nabla\sigma`
of the upper-convected derivatives are dropped.  For the shear scene this is
exact, not an approximation: the velocity gradient is constant in space, so
every field is spatially uniform and the advection term vanishes identically;
the P2 interpolant of the linear velocity is exact too, so the solver has no
spatial error for this scene and only the (tightly controlled) time-integration
error remains.  For a non-uniform flow, dropping the advection term makes this
a *different* model -- the constitutive ODEs integrated at fixed Eulerian
points rather than along material trajectories -- and it is then **not** a
discretisation of Eqs. 18 or 22.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse
from scipy.integrate import solve_ivp
from skfem import Basis, ElementTriP2, ElementVector, MeshTri
from skfem.helpers import mul, transpose

MODELS: tuple[str, ...] = ("relaxation", "linear-maxwell", "ucm")


# Right-hand sides of the pointwise ODEs, d(state)/dt, in the style of
# skfem.models forms: arrays of shape (2, 2, n_points), helpers.mul/transpose
# contracting the leading tensor indices.

def relaxation_rate(A: np.ndarray, grad_u: np.ndarray,
                    inv_relaxation_time: float,
                    shear_modulus: float) -> np.ndarray:
    """dA/dt of Eq. 22 without advection: gradU A + (I - A) / lambda_T."""
    return mul(grad_u, A) + inv_relaxation_time * (_identity_like(A) - A)


def linear_maxwell_rate(tau: np.ndarray, grad_u: np.ndarray,
                        inv_relaxation_time: float,
                        shear_modulus: float) -> np.ndarray:
    """dtau/dt of Eq. 50: 2 G D - tau / lambda_T."""
    return (shear_modulus * (grad_u + transpose(grad_u))
            - inv_relaxation_time * tau)


def ucm_rate(sigma: np.ndarray, grad_u: np.ndarray,
             inv_relaxation_time: float, shear_modulus: float) -> np.ndarray:
    """dsigma/dt of Eq. 18 without advection."""
    return (mul(grad_u, sigma) + transpose(mul(grad_u, sigma))
            + inv_relaxation_time
            * (shear_modulus * _identity_like(sigma) - sigma))


_RATES = {"relaxation": relaxation_rate,
          "linear-maxwell": linear_maxwell_rate,
          "ucm": ucm_rate}


def _identity_like(T: np.ndarray) -> np.ndarray:
    out = np.zeros_like(T)
    out[0, 0] = out[1, 1] = 1.0
    return out


@dataclass(frozen=True)
class ShearFields:
    """Solution of :func:`solve_shear` at the requested output times.

    Attributes
    ----------
    t : ndarray, shape (n_out,)
        Output times.
    A : ndarray, shape (n_out, n_elements, 2, 2), or None
        Element means of the deformation gradient over the element's
        quadrature points; ``None`` for ``"linear-maxwell"`` and ``"ucm"``,
        which carry no deformation gradient.
    sigma : ndarray, shape (n_out, n_elements, 2, 2)
        Element means of the Cauchy stress.
    velocity : ndarray, shape (n_out, n_vertices, 2)
        The interpolated velocity :math:`\\mathbf U_h` at the mesh vertices.
    element_areas : ndarray, shape (n_elements,)
        Element areas.
    n_dofs : int
        Size of the discrete problem: the number of DOFs of the P2 vector
        velocity space plus the number of ODE unknowns (4 tensor components
        per quadrature point).
    """

    t: np.ndarray
    A: np.ndarray | None
    sigma: np.ndarray
    velocity: np.ndarray
    element_areas: np.ndarray
    n_dofs: int

    def mean(self, field: np.ndarray) -> np.ndarray:
        """Area-weighted mean over the elements.

        Parameters
        ----------
        field : ndarray, shape (n_out, n_elements, 2, 2)
            An element field such as :attr:`A` or :attr:`sigma`.

        Returns
        -------
        ndarray, shape (n_out, 2, 2)
        """
        return (np.einsum("e,neij->nij", self.element_areas, field)
                / self.element_areas.sum())


def _gradient_operator(basis: Basis) -> scipy.sparse.csr_matrix:
    """Sparse map from a DOF vector to its gradient at the quadrature points.

    ``(op @ w).reshape(2, 2, n_elements, n_qp)[i, j]`` is dU_i/dx_j, the same
    as ``basis.interpolate(w).grad``; building it once keeps skfem's per-call
    Python loop over local basis functions out of the ODE right-hand side.
    """
    rows = np.arange(4 * basis.nelems * basis.X.shape[1]).reshape(
        2, 2, basis.nelems, -1)
    data, cols = [], []
    for i in range(basis.Nbfun):
        grad = basis.basis[i][0].grad
        data.append(grad.ravel())
        cols.append(np.broadcast_to(basis.element_dofs[i][:, None],
                                    grad.shape).ravel())
    return scipy.sparse.csr_matrix(
        (np.concatenate(data), (np.tile(rows.ravel(), basis.Nbfun),
                                np.concatenate(cols))),
        shape=(rows.size, basis.N))


def solve_shear(mesh: MeshTri,
                velocity: Callable[[np.ndarray, float], np.ndarray], *,
                model: str, relaxation_time: float, shear_modulus: float,
                t_out: np.ndarray, rtol: float = 1e-12,
                atol: float = 1e-15) -> ShearFields:
    """Integrate a constitutive model driven by a prescribed velocity.

    Parameters
    ----------
    mesh : skfem.MeshTri
        Mesh of the network's domain.
    velocity : callable
        ``velocity(x, t)`` with ``x`` of shape (2, N) returns the prescribed
        network velocity, shape (2, N), at time ``t``.
    model : {"relaxation", "linear-maxwell", "ucm"}
        Constitutive model, see the module docstring.
    relaxation_time : float
        :math:`\\lambda_T > 0`; ``float('inf')`` switches relaxation off
        (purely elastic response).
    shear_modulus : float
        :math:`G`.
    t_out : ndarray, shape (n_out,)
        Strictly increasing output times, ``t_out[0] >= 0``, ``t_out[-1] > 0``;
        integration always starts from the initial state at t = 0.
    rtol, atol : float
        Tolerances of the DOP853 integrator.  ``rtol`` controls the O(1)
        components (A ~ I, sigma ~ G I); ``atol`` controls the small ones,
        e.g. :math:`\\mathcal A_{12} \\sim \\gamma` at small amplitude: the
        default resolves :math:`\\gamma = 10^{-3}` to ~1e-10 relative.  Lower
        ``atol`` in proportion for still smaller amplitudes.

    Returns
    -------
    ShearFields

    Raises
    ------
    ValueError
        For an unknown ``model``, a non-positive ``relaxation_time`` or
        invalid ``t_out``.
    """
    if model not in MODELS:
        raise ValueError(f"unknown model {model!r}; valid models: "
                         + ", ".join(MODELS))
    if not relaxation_time > 0:
        raise ValueError("relaxation_time must be positive (or inf)")
    t_out = np.asarray(t_out, dtype=float)
    if (t_out.ndim != 1 or t_out.size == 0 or t_out[0] < 0
            or t_out[-1] <= 0 or np.any(np.diff(t_out) <= 0)):
        raise ValueError("t_out must be strictly increasing, start at >= 0 "
                         "and end at > 0")
    # Python's 1/inf is 0.0, so an infinite relaxation time simply removes
    # the relaxation term instead of producing inf * 0 = NaN.
    inv_relaxation_time = 1.0 / float(relaxation_time)

    basis = Basis(mesh, ElementVector(ElementTriP2()))
    n_points = basis.nelems * basis.X.shape[1]
    grad_op = _gradient_operator(basis)
    # Nodal interpolation: DOF k is component `component[k]` of U at
    # doflocs[:, k]; evaluating at all DOF locations at once keeps it one call.
    component = np.empty(basis.N, dtype=int)
    for c, dofs in enumerate(basis.split_indices()):
        component[dofs] = c
    dof_index = np.arange(basis.N)

    def interpolate(t: float) -> np.ndarray:
        values = np.asarray(velocity(basis.doflocs, t), dtype=float)
        return values[component, dof_index]

    rate = _RATES[model]

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        grad_u = (grad_op @ interpolate(t)).reshape(2, 2, n_points)
        return rate(y.reshape(2, 2, n_points), grad_u, inv_relaxation_time,
                    shear_modulus).ravel()

    identity = _identity_like(np.empty((2, 2, n_points)))
    initial = {"relaxation": identity,
               "linear-maxwell": 0.0 * identity,
               "ucm": shear_modulus * identity}[model]
    solution = solve_ivp(rhs, (0.0, t_out[-1]), initial.ravel(),
                         method="DOP853", t_eval=t_out, rtol=rtol, atol=atol)
    if not solution.success:
        raise RuntimeError(f"time integration failed: {solution.message}")

    # (2, 2, n_points, n_out) -> (n_out, n_el, n_qp, 2, 2), then the
    # quadrature-weighted element mean.
    state = solution.y.reshape(2, 2, basis.nelems, -1, t_out.size)
    state = np.moveaxis(state, (0, 1), (-2, -1)).transpose(2, 0, 1, 3, 4)
    weights = basis.dx / basis.dx.sum(axis=1, keepdims=True)
    state_mean = np.einsum("neqij,eq->neij", state, weights)
    if model == "relaxation":
        A = state_mean
        sigma = shear_modulus * np.einsum("neqik,neqjk,eq->neij",
                                          state, state, weights)
    elif model == "linear-maxwell":
        A = None
        sigma = state_mean + shear_modulus * np.eye(2)
    else:
        A = None
        sigma = state_mean

    vertex_velocity = np.stack(
        [interpolate(t)[basis.nodal_dofs].T for t in t_out])
    return ShearFields(t=t_out, A=A, sigma=sigma, velocity=vertex_velocity,
                       element_areas=basis.dx.sum(axis=1),
                       n_dofs=basis.N + 4 * n_points)
