r"""Time-step limit of explicit schemes for the free network (Eqs. 6, 11-13, 35).

Linearised at rest, with ``w = X - s`` and the P1 stiffness ``K`` of the
law's tangent (:meth:`lagrangian.elasticity.ForceKernel.stiffness`) and the
node areas ``M`` (Eq. 13), the interior nodes obey

.. math:: \dot{\mathbf X} = \frac{1}{\xi} M^{-1} K\,\mathbf w, \qquad
          \dot{\mathbf s} = \frac{1}{\lambda_T}\mathbf w
          \quad\Rightarrow\quad
          \dot{\mathbf w} = \Big(\frac{1}{\xi} M^{-1}K - \frac{1}{\lambda_T}\Big)\mathbf w,

(Eq. 35 at rest has ``A = I``), so every eigenvalue is real and
non-positive, the most negative being
:math:`-(\rho_h/\xi + 1/\lambda_T)` with :math:`\rho_h` the spectral radius
of :math:`M^{-1}K`.  A Runge-Kutta scheme whose stability function satisfies
:math:`|R(-x)| \le 1` on :math:`[0, \beta]` is stable iff

.. math:: \Delta t \le \frac{\beta}{\rho_h/\xi + 1/\lambda_T}
          \approx C\,\frac{\xi h^2}{G}, \qquad C = \frac{\beta}{\kappa}.

The constant :math:`\kappa = \rho_h h^2/G` (von Neumann analysis)
---------------------------------------------------------------------
On the equilateral lattice of edge ``h`` a Fourier mode
:math:`\mathbf u_n = \hat{\mathbf u}\,e^{i\mathbf k\cdot\mathbf x_n}` has a
constant gradient on each triangle, and the Rayleigh quotient of ``K``
against ``M`` (node area :math:`\sqrt3 h^2/2`, one node per lattice cell)
is a 2x2 Hermitian symbol whose largest eigenvalue over the Brillouin zone
is :math:`\rho_h`.  For ``P = J G A`` the tangent is
:math:`\mathbb C : H = G(H + \operatorname{tr}H\, I)` (energy density
:math:`G(|H|^2 + (\operatorname{tr} H)^2)`), and the maximum sits at the M
point :math:`\mathbf k = (2\pi/h, 0)`: the nodal values are
:math:`\pm\hat{\mathbf u}` in alternate rows, the gradient on *every*
triangle is :math:`\hat{\mathbf u}\otimes(0, 4/(\sqrt3 h))`, and with
:math:`\hat{\mathbf u} = \mathbf e_y` (longitudinal) the quotient is
:math:`2G\cdot 16/(3h^2)`:

.. math:: \kappa_{JGA} = 32/3 \approx 10.67, \qquad C_{\text{Euler}} = 2/\kappa = 0.1875,
          \qquad C_{\text{RK4}} = 2.785/\kappa = 0.261.

(For ``P = G A``, a pure vector Laplacian, the maximum is at the K point
instead: :math:`\kappa = 6`.)  :func:`lattice_kappa` evaluates the symbol for
any law, so the closed forms above are its tests.

Which ``h`` on an unstructured mesh
-----------------------------------
The fastest mode localises where the mesh is finest, so ``h`` is the
shortest edge (:attr:`comparisons.meshing.TriangleMesh.min_edge`).  Measured
on the gmsh disks of ``mesh_size`` 0.26 to 0.04 (78 to 2406 nodes), the true
:math:`\rho_h h_{min}^2/G` of the interior block is 7.7 to 9.6, below the
lattice's 10.67 because the short edge's neighbours are longer: the predicted
limit is safe and within a factor 1.4 of the true one.  With the *mean* edge
instead the ratio drifts from 1.3 to 1.9 as the mesh is refined (13.4 to 20.7).
The stability study of the report measures the limit by bisection.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy.optimize import brentq

from lagrangian.elasticity import ConstitutiveLaw, tangent_at_identity
from lagrangian.integrators import ExplicitRungeKutta


def stability_function(scheme: ExplicitRungeKutta, z: complex) -> complex:
    """``R(z) = 1 + z bᵀ (I - z A)⁻¹ 1`` of an explicit Runge-Kutta tableau."""
    n = len(scheme.b)
    A = np.zeros((n, n))
    for i, row in enumerate(scheme.a):
        A[i, : len(row)] = row
    return 1.0 + z * np.asarray(scheme.b) @ np.linalg.solve(np.eye(n) - z * A, np.ones(n))


@functools.cache
def real_stability_limit(scheme) -> float:
    """Largest ``β`` with ``|R(-x)| <= 1`` on ``[0, β]``; ``inf`` for linearly implicit schemes.

    The Rosenbrock-W schemes are L-stable when ``W`` is the exact Jacobian,
    which for the linearised network it is.
    """
    if scheme.needs_jacobian:
        return math.inf
    x = np.linspace(0.0, 20.0, 20001)[1:]
    excess = np.array([abs(stability_function(scheme, -v)) - 1.0 for v in x])
    first = int(np.argmax(excess > 1e-12))
    if excess[first] <= 1e-12:
        return math.inf
    return float(brentq(lambda v: abs(stability_function(scheme, -v)) - 1.0, x[first - 1], x[first]))


@functools.cache
def lattice_kappa(law: ConstitutiveLaw, n_k: int = 96) -> float:
    """``κ = h² ρ_h / G``: the largest eigenvalue of the law's P1 stiffness over the
    node area on the equilateral lattice of edge ``h`` (module doc), in units of ``G``.

    The symbol is evaluated on an ``n_k x n_k`` grid of the reciprocal cell,
    which contains the M and K points for ``n_k`` divisible by 6.
    """
    a1, a2 = np.array([1.0, 0.0]), np.array([0.5, math.sqrt(3.0) / 2.0])
    triangles = [np.array([[0.0, 0.0], a1, a2]), np.array([a1, a1 + a2, a2])]
    node_area = math.sqrt(3.0) / 2.0
    C = tangent_at_identity(law)
    # Reciprocal basis b_i with a_i . b_j = 2 pi delta_ij.
    b = 2.0 * math.pi * np.linalg.inv(np.array([a1, a2])).T
    f = np.arange(n_k) / n_k
    k = (f[:, None, None] * b[0] + f[None, :, None] * b[1]).reshape(-1, 2)
    S = np.zeros((len(k), 2, 2), dtype=complex)
    for P in triangles:
        e1, e2 = P[1] - P[0], P[2] - P[0]
        det = e1[0] * e2[1] - e1[1] * e2[0]
        g1 = np.array([e2[1], -e2[0]]) / det
        g2 = np.array([-e1[1], e1[0]]) / det
        grads = np.array([-g1 - g2, g1, g2])
        d = np.exp(1j * k @ P.T) @ grads        # (n, 2): grad of the phase field
        # grad u = û ⊗ d, so the energy is û* (Σ_jl C_ijkl d̄_j d_l) û.
        S += 0.5 * det * np.einsum("ijkl,nj,nl->nik", C, d.conj(), d)
    rho = np.linalg.eigvalsh(S).max() / node_area
    return float(rho / law.shear_modulus)


def predicted_dt_limit(scheme, law: ConstitutiveLaw, xi: float, h: float, relaxation_time: float) -> float:
    """``β / (κ G / (ξ h²) + 1/λ_T)``, the explicit step limit of the module doc."""
    beta = real_stability_limit(scheme)
    if math.isinf(beta):
        return math.inf
    rate = lattice_kappa(law) * law.shear_modulus / (xi * h * h)
    if not math.isinf(relaxation_time):
        rate += 1.0 / relaxation_time
    return beta / rate
