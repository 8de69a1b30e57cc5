r"""Constitutive laws and the vertex-force kernel of the Lagrangian structure.

The network is a triangle mesh with reference node positions ``s`` and current
positions ``X``; the deformation map is linear on each triangle, so the
deformation gradient is constant there (Eq. 10)

.. math:: (\tilde X^{(1)}\ \tilde X^{(2)}) = \mathcal A\,(\tilde s^{(1)}\ \tilde s^{(2)}),
          \qquad \tilde X^{(i)} = X^{(i)} - X^{(0)},

i.e. :math:`\mathcal A = \sum_k X^{(k)} (\nabla_s N_k)^T` with :math:`N_k` the
linear shape functions of the triangle.  Triangle ``T`` contributes the force
(not force density) at its vertex ``k`` (Eqs. 11-12)

.. math:: (\hat F_T^{(k)})_n = -\sum_{ij} \mathcal P_{ij}
          \frac{\partial \mathcal A_{ij}}{\partial X^{(k)}_n} dA_0(T)
          = -dA_0(T)\,(\mathcal P\,\nabla_s N_k)_n,
          \qquad \mathcal P = \partial W / \partial \mathcal A,

and the force density at node ``k`` divides the summed forces by one third of
the reference area of the triangles at ``k`` (Eq. 13).  For a law with a stored
energy ``W`` these forces are minus the gradient of the discrete energy
:math:`E = \sum_T W(\mathcal A_T)\,dA_0(T)` (Eqs. 7-8).

Laws
----
* :class:`CompressibleNeoHookean`, Eq. 9 as printed:
  :math:`W = \tfrac G2(\operatorname{tr}(\mathcal A\mathcal A^T)/J^2 - 2) + \tfrac K2 (J-1)^2`,
  prestressed at rest (``P(I) = -G I``).
* :class:`StandardNeoHookean`, the usual 2D compressible neo-Hookean:
  :math:`W = \tfrac G2(\operatorname{tr}(\mathcal A\mathcal A^T)/J - 2) + \tfrac K2 (J-1)^2`,
  stress-free at rest (``P(I) = 0``).
* :class:`IncompressibleNeoHookean`, Eq. 20: :math:`\mathcal P = G\mathcal A`,
  with :math:`\sigma = G\mathcal A\mathcal A^T` (Eqs. 14-15).
* :class:`JScaledNeoHookean`, Section 3.2.1: :math:`\mathcal P = JG\mathcal A`,
  equivalent through Eq. 19, :math:`\mathcal P = J\sigma\mathcal A^{-T}`, to
  :math:`\sigma = G\mathcal A\mathcal A^T` (Eq. 54).  It has no stored energy.

All functions are pure and vectorised over leading axes; none checks for
inverted triangles (``J <= 0``).  Callers that must reject them use
:func:`jacobians`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np
import scipy.sparse as sp

__all__ = [
    "CompressibleNeoHookean",
    "ConstitutiveLaw",
    "ForceKernel",
    "IncompressibleNeoHookean",
    "JScaledNeoHookean",
    "LAWS",
    "StandardNeoHookean",
    "deformation_gradient",
    "edge_matrices",
    "gradients_from_edges",
    "inverse",
    "jacobians",
    "reference_gradients",
    "tangent_at_identity",
]


def jacobians(A: np.ndarray) -> np.ndarray:
    """Determinant ``J = det A`` of 2x2 matrices.

    Parameters
    ----------
    A : ndarray, shape (..., 2, 2)
        Deformation gradients.

    Returns
    -------
    ndarray, shape (...)
        ``J``; a value ``<= 0`` marks an inverted or collapsed triangle.
    """
    return A[..., 0, 0] * A[..., 1, 1] - A[..., 0, 1] * A[..., 1, 0]


def _cofactor(A: np.ndarray) -> np.ndarray:
    # cof(A) = J A^{-T} = dJ/dA; in 2D it is a signed permutation of the
    # entries, so it stays finite even where J -> 0.
    return np.stack(
        [
            np.stack([A[..., 1, 1], -A[..., 1, 0]], axis=-1),
            np.stack([-A[..., 0, 1], A[..., 0, 0]], axis=-1),
        ],
        axis=-2,
    )


def inverse(A: np.ndarray) -> np.ndarray:
    """Inverse of 2x2 matrices, ``A^{-1} = cof(A)^T / det A``, shape ``(..., 2, 2)``."""
    return np.swapaxes(_cofactor(A), -1, -2) / jacobians(A)[..., None, None]


def _finger(A: np.ndarray) -> np.ndarray:
    return A @ np.swapaxes(A, -1, -2)


def _trace_finger(A: np.ndarray) -> np.ndarray:
    # tr(A A^T) is the squared Frobenius norm; no need to form A A^T.
    return np.einsum("...ij,...ij->...", A, A)


def _require_nonnegative(**moduli: float) -> None:
    for key, value in moduli.items():
        if not value >= 0.0:  # also rejects NaN
            raise ValueError(f"{key} must be >= 0, got {value!r}")


class ConstitutiveLaw(Protocol):
    """What :class:`ForceKernel` needs from a material law."""

    name: ClassVar[str]
    has_energy: ClassVar[bool]

    def energy_density(self, A: np.ndarray) -> np.ndarray: ...

    def first_piola(self, A: np.ndarray) -> np.ndarray: ...

    def cauchy(self, A: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class _CompressibleNeoHookean2D:
    r"""The two compressible neo-Hookean laws, which differ in the power ``m`` of ``J`` alone:

    .. math:: W = \frac G2\left(\frac{\operatorname{tr}(\mathcal A\mathcal A^T)}{J^m} - 2\right)
              + \frac K2 (J-1)^2,\qquad
              \mathcal P = \frac{G}{J^m}\,\mathcal A + \Big(K (J-1)
              - \frac m2\,\frac{G \operatorname{tr}(\mathcal A\mathcal A^T)}{J^{m+1}}\Big)\operatorname{cof}\mathcal A,

    from ``∂ tr(AAᵀ)/∂A = 2A`` and ``∂J/∂A = cof A = J A^{-T}`` (written with
    the cofactor, which avoids forming an inverse).
    """

    shear_modulus: float
    bulk_modulus: float
    has_energy: ClassVar[bool] = True
    #: ``m``: 2 for Eq. 9 as printed, 1 for the stress-free form.
    isochoric_power: ClassVar[int]

    def __post_init__(self) -> None:
        _require_nonnegative(shear_modulus=self.shear_modulus, bulk_modulus=self.bulk_modulus)

    def energy_density(self, A: np.ndarray) -> np.ndarray:
        """Strain energy density ``W(A)``, shape ``A.shape[:-2]``."""
        J = jacobians(A)
        G, K, m = self.shear_modulus, self.bulk_modulus, self.isochoric_power
        return 0.5 * G * (_trace_finger(A) / J**m - 2.0) + 0.5 * K * (J - 1.0) ** 2

    def first_piola(self, A: np.ndarray) -> np.ndarray:
        """First Piola-Kirchhoff stress ``P = dW/dA`` (Eq. 12), shape ``(..., 2, 2)``."""
        J = jacobians(A)[..., None, None]
        trC = _trace_finger(A)[..., None, None]
        G, K, m = self.shear_modulus, self.bulk_modulus, self.isochoric_power
        return G / J**m * A + (K * (J - 1.0) - (0.5 * m) * G * trC / J ** (m + 1)) * _cofactor(A)

    def cauchy(self, A: np.ndarray) -> np.ndarray:
        """Cauchy stress ``sigma = P A^T / J`` (Eq. 19 inverted), shape ``(..., 2, 2)``."""
        J = jacobians(A)[..., None, None]
        return self.first_piola(A) @ np.swapaxes(A, -1, -2) / J


@dataclass(frozen=True)
class CompressibleNeoHookean(_CompressibleNeoHookean2D):
    r"""2D compressible neo-Hookean material, Eq. 9 exactly as the paper writes it.

    .. math:: W = \frac G2\left(\frac{\operatorname{tr}(\mathcal A\mathcal A^T)}{J^2} - 2\right)
              + \frac K2 (J-1)^2,
    .. math:: \mathcal P = \frac{G}{J^2}\left(\mathcal A
              - \operatorname{tr}(\mathcal A\mathcal A^T)\,\mathcal A^{-T}\right)
              + K J (J-1)\,\mathcal A^{-T}.

    The isochoric term is divided by ``J**2``, not the ``J`` that makes the
    usual 2D neo-Hookean energy stress-free at rest, so the identity is *not*
    a rest state: ``W(I) = 0`` but ``P(I) = -G I``, an isotropic tension that
    drives expansion.  This is kept on purpose: it is the paper's law, and it
    matches its remark (Fig. 9) that positive ``W`` means compression and
    negative ``W`` expansion.

    Parameters
    ----------
    shear_modulus : float
        ``G``.
    bulk_modulus : float
        ``K``.
    """

    name: ClassVar[str] = "neo-hookean"
    isochoric_power: ClassVar[int] = 2


@dataclass(frozen=True)
class StandardNeoHookean(_CompressibleNeoHookean2D):
    r"""The usual 2D compressible neo-Hookean material: Eq. 9 with ``J`` in place of ``J**2``.

    .. math:: W = \frac G2\left(\frac{\operatorname{tr}(\mathcal A\mathcal A^T)}{J} - 2\right)
              + \frac K2 (J-1)^2,
    .. math:: \mathcal P = \frac{G}{J}\,\mathcal A
              + \Big(K (J-1) - \frac{G \operatorname{tr}(\mathcal A\mathcal A^T)}{2J^2}\Big)\operatorname{cof}\mathcal A.

    In 2D, ``tr(C)/J`` is the isochoric invariant (``tr C / J >= 2`` with
    equality only for a rotation times a dilation), so the shear term
    measures shape change alone and the bulk term volume change alone.  At
    rest ``W(I) = 0`` *and* ``P(I) = G I - G I + 0 = 0``: the identity is a
    stress-free state, which a relaxing reference can reach.  Compare
    :class:`CompressibleNeoHookean` (the paper's Eq. 9 as printed), whose
    ``P(I) = -G I`` no relaxation removes.  Linearised about the identity,
    ``δP = G (H + H^T - tr(H) I) + K tr(H) I`` with ``H = δA``: with
    ``K = G`` this is ``G (H + H^T)``, whose divergence ``G (Δu + ∇∇·u)``
    is that of ``P = J G A`` (:class:`JScaledNeoHookean`), the operator of
    Eq. A.8.

    Its strain energy density is non-negative, so the paper's reading of
    Fig. 9 (positive ``W`` compression, negative ``W`` expansion) cannot hold
    for it: that sign remark fits only the paper's ``J**2`` form, whose ``W``
    is negative under pure dilation ``A = a I`` with ``a > 1`` when
    ``K (a^2-1)^2 < 2 G (1 - 1/a^2)``.

    Parameters
    ----------
    shear_modulus : float
        ``G``.
    bulk_modulus : float
        ``K``.
    """

    name: ClassVar[str] = "standard-neo-hookean"
    isochoric_power: ClassVar[int] = 1


@dataclass(frozen=True)
class IncompressibleNeoHookean:
    r"""Incompressible neo-Hookean material in Piola form, Eq. 20: ``P = G A``.

    ``P`` is the derivative of the stored energy
    :math:`W = \frac G2(\operatorname{tr}(\mathcal A\mathcal A^T) - 2)`.
    Nothing here enforces ``J = 1``; at rest ``W(I) = 0`` and ``P(I) = G I``.

    Parameters
    ----------
    shear_modulus : float
        ``G``.
    """

    shear_modulus: float
    name: ClassVar[str] = "incompressible"
    has_energy: ClassVar[bool] = True

    def __post_init__(self) -> None:
        _require_nonnegative(shear_modulus=self.shear_modulus)

    def energy_density(self, A: np.ndarray) -> np.ndarray:
        """Stored energy density ``W = G/2 (tr(A A^T) - 2)``, shape ``A.shape[:-2]``."""
        return 0.5 * self.shear_modulus * (_trace_finger(A) - 2.0)

    def first_piola(self, A: np.ndarray) -> np.ndarray:
        """First Piola-Kirchhoff stress ``P = G A`` (Eq. 20), shape ``(..., 2, 2)``."""
        return self.shear_modulus * np.asarray(A, dtype=float)

    def cauchy(self, A: np.ndarray) -> np.ndarray:
        """Cauchy stress ``sigma = G A A^T`` (Eq. 14), shape ``(..., 2, 2)``.

        Eq. 20 was derived from Eq. 14 by setting ``J = 1``, so Eq. 14 is
        returned as it stands, not ``P A^T / J``; the two differ by the factor
        ``J`` wherever the discrete motion is not exactly area preserving.
        """
        return self.shear_modulus * _finger(A)


@dataclass(frozen=True)
class JScaledNeoHookean:
    r"""The law of Section 3.2.1: ``P = J G A``, i.e. ``sigma = G A A^T`` (Eq. 54).

    Through Eq. 19 it is the compressible counterpart of Eq. 14.  Its tangent
    ``dP/dA`` is not symmetric, so ``P`` is the derivative of no stored energy
    and :meth:`ForceKernel.energy` is not a potential of its forces.
    At rest ``P(I) = G I``.

    Parameters
    ----------
    shear_modulus : float
        ``G``.
    """

    shear_modulus: float
    name: ClassVar[str] = "j-scaled"
    has_energy: ClassVar[bool] = False

    def __post_init__(self) -> None:
        _require_nonnegative(shear_modulus=self.shear_modulus)

    def energy_density(self, A: np.ndarray) -> np.ndarray:
        """Diagnostic ``G/2 (tr(A A^T) - 2)``, shape ``A.shape[:-2]``.

        A strain measure for plots only: it is *not* a potential of
        :meth:`first_piola` (no such potential exists).
        """
        return 0.5 * self.shear_modulus * (_trace_finger(A) - 2.0)

    def first_piola(self, A: np.ndarray) -> np.ndarray:
        """First Piola-Kirchhoff stress ``P = J G A``, shape ``(..., 2, 2)``."""
        return self.shear_modulus * jacobians(A)[..., None, None] * A

    def cauchy(self, A: np.ndarray) -> np.ndarray:
        """Cauchy stress ``sigma = G A A^T`` (Eq. 54; equals ``P A^T / J``), shape ``(..., 2, 2)``."""
        return self.shear_modulus * _finger(A)


LAWS: dict[str, type] = {
    law.name: law for law in (CompressibleNeoHookean, StandardNeoHookean, IncompressibleNeoHookean,
                             JScaledNeoHookean)
}
"""Law classes by their ``name``, for picking a law from the command line."""


def tangent_at_identity(law: ConstitutiveLaw) -> np.ndarray:
    """Tangent ``C[i, j, k, l] = dP_ij/dA_kl`` of a law at ``A = I``, shape ``(2, 2, 2, 2)``.

    Central differences of ``law.first_piola`` with step 1e-5: exact up to
    round-off for the polynomial laws (``P(I + tE)`` is quadratic in ``t`` for
    a single entry ``E``), relative error ~1e-10 for Eq. 9.
    """
    eps = 1e-5
    E = np.eye(4).reshape(4, 2, 2)
    C = (law.first_piola(np.eye(2) + eps * E) - law.first_piola(np.eye(2) - eps * E)) / (2 * eps)
    return np.transpose(C.reshape(2, 2, 2, 2), (2, 3, 0, 1))  # [k, l, i, j] -> [i, j, k, l]


def reference_gradients(s: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shape-function gradients and areas of the triangles in the reference configuration.

    Parameters
    ----------
    s : ndarray, shape (n_nodes, 2)
        Reference node positions.
    triangles : ndarray of int, shape (n_triangles, 3)
        Node indices of each triangle.

    Returns
    -------
    grad_N : ndarray, shape (n_triangles, 3, 2)
        ``grad_N[T, k]`` is the reference gradient of the linear shape
        function of vertex ``k`` of triangle ``T``.
    area0 : ndarray, shape (n_triangles,)
        Signed reference area ``dA0(T)``: positive for counter-clockwise
        triangles, negative for clockwise ones (which would flip the sign of
        that triangle's force and energy, so meshes must be counter-clockwise).
    """
    return gradients_from_edges(edge_matrices(s, triangles))


def edge_matrices(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Edge matrix ``D = (e1 e2)`` of every triangle, ``e_i = p^(i) - p^(0)`` as columns (Eq. 10).

    Returns
    -------
    ndarray, shape (n_triangles, 2, 2)
        ``D[T, :, i]`` is edge ``i + 1`` of triangle ``T``; ``A = D_X D_s^{-1}``.
    """
    p = np.asarray(points, dtype=float)[triangles]
    return np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], axis=-1)


def gradients_from_edges(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shape-function gradients and signed areas of triangles given by reference edge matrices.

    Parameters
    ----------
    S : ndarray, shape (n_triangles, 2, 2)
        Reference edge matrices (:func:`edge_matrices`), one per triangle:
        the triangles need not share nodes in the reference configuration.

    Returns
    -------
    grad_N, area0
        As :func:`reference_gradients`.
    """
    e1, e2 = S[..., 0], S[..., 1]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    # Rows of S^{-1}: the gradients of N_1 and N_2; the three gradients sum to
    # zero because the shape functions sum to one.
    grad_1 = np.stack([e2[:, 1], -e2[:, 0]], axis=-1) / det[:, None]
    grad_2 = np.stack([-e1[:, 1], e1[:, 0]], axis=-1) / det[:, None]
    grad_N = np.stack([-grad_1 - grad_2, grad_1, grad_2], axis=1)
    return grad_N, 0.5 * det


def _gradient_from(X: np.ndarray, triangles: np.ndarray, grad_N: np.ndarray) -> np.ndarray:
    # A = sum_k X^(k) grad_N_k^T as a batched (2,3) @ (3,2) product.
    return np.swapaxes(np.asarray(X, dtype=float)[triangles], 1, 2) @ grad_N


def deformation_gradient(
    X: np.ndarray, s: np.ndarray, triangles: np.ndarray, grad_N: np.ndarray | None = None
) -> np.ndarray:
    """Deformation gradient of each triangle, Eq. 10.

    Parameters
    ----------
    X : ndarray, shape (n_nodes, 2)
        Current node positions.
    s : ndarray, shape (n_nodes, 2)
        Reference node positions.
    triangles : ndarray of int, shape (n_triangles, 3)
        Node indices of each triangle.
    grad_N : ndarray, shape (n_triangles, 3, 2), optional
        :func:`reference_gradients` of ``s``, when the caller already has them.

    Returns
    -------
    ndarray, shape (n_triangles, 2, 2)
        ``A = D_X D_s^{-1} = sum_k X^(k) (grad_N_k)^T``.
    """
    if grad_N is None:
        grad_N, _ = reference_gradients(s, triangles)
    return _gradient_from(X, triangles, grad_N)


class ForceKernel:
    """Elastic vertex forces on a mesh of fixed connectivity (Eqs. 11-13).

    Build once per connectivity and reuse: the node/triangle-vertex incidence
    is kept as a sparse matrix so that scattering to nodes is one sparse
    product (faster than ``np.add.at``).  Positions ``X`` and ``s`` are passed
    on every call because the reference configuration relaxes in time (Eq. 35).

    Parameters
    ----------
    triangles : ndarray of int, shape (n_triangles, 3)
        Node indices of each triangle, counter-clockwise in the reference
        configuration.
    n_nodes : int
        Number of nodes.
    """

    def __init__(self, triangles: np.ndarray, n_nodes: int) -> None:
        triangles = np.asarray(triangles)
        if triangles.ndim != 2 or triangles.shape[1] != 3:
            raise ValueError(f"triangles must have shape (n, 3), got {triangles.shape}")
        if triangles.size and (triangles.min() < 0 or triangles.max() >= n_nodes):
            raise ValueError("triangle node index out of range")
        self.triangles = triangles.astype(np.intp)
        self.n_nodes = int(n_nodes)
        n_slots = self.triangles.size
        # Column 3*T + k (triangle T, local vertex k) holds a 1 in row triangles[T, k].
        self.incidence = sp.csr_matrix(
            (np.ones(n_slots), (self.triangles.ravel(), np.arange(n_slots))),
            shape=(self.n_nodes, n_slots),
        )

    def triangle_forces(self, X: np.ndarray, s: np.ndarray, law: ConstitutiveLaw) -> np.ndarray:
        """Force of each triangle on each of its vertices, Eq. 11.

        Returns
        -------
        ndarray, shape (n_triangles, 3, 2)
            ``F_T^(k) = -dA0(T) P(A_T) grad_N_k``.
        """
        return self._triangle_forces(X, *reference_gradients(s, self.triangles), law)

    def _triangle_forces(
        self, X: np.ndarray, grad_N: np.ndarray, area0: np.ndarray, law: ConstitutiveLaw
    ) -> np.ndarray:
        P = law.first_piola(_gradient_from(X, self.triangles, grad_N))
        return -area0[:, None, None] * (grad_N @ np.swapaxes(P, 1, 2))

    def node_forces(self, X: np.ndarray, s: np.ndarray, law: ConstitutiveLaw) -> np.ndarray:
        """Total elastic force (not density) on each node, shape ``(n_nodes, 2)``."""
        return self.incidence @ self.triangle_forces(X, s, law).reshape(-1, 2)

    def node_areas(self, s: np.ndarray) -> np.ndarray:
        """Node areas ``dA_k``: one third of the reference areas of the triangles at ``k`` (Eq. 13)."""
        return self.areas_from(reference_gradients(s, self.triangles)[1])

    def force_density(self, X: np.ndarray, s: np.ndarray, law: ConstitutiveLaw) -> np.ndarray:
        """Lagrangian elastic force density, Eq. 13, shape ``(n_nodes, 2)``."""
        # One reference-geometry evaluation serves both the forces and the node areas:
        # this is the hot path of every particle time step.
        return self.force_density_from(X, *reference_gradients(s, self.triangles), law)

    def force_density_from(self, X: np.ndarray, grad_N: np.ndarray, area0: np.ndarray,
                           law: ConstitutiveLaw) -> np.ndarray:
        """Eq. 13 from the reference geometry of each triangle (:func:`gradients_from_edges`)."""
        forces = self.incidence @ self._triangle_forces(X, grad_N, area0, law).reshape(-1, 2)
        return forces / self.areas_from(area0)[:, None]

    def areas_from(self, area0: np.ndarray) -> np.ndarray:
        """Node areas ``dA_k`` from the triangles' reference areas (Eq. 13)."""
        return self.incidence @ np.repeat(area0 / 3.0, 3)

    def node_average(self, values: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """Weighted mean, at each node, of per-triangle ``values`` over the triangles at the node.

        Parameters
        ----------
        values : ndarray, shape (n_triangles, ...)
        weights : ndarray, shape (n_triangles,)

        Returns
        -------
        ndarray, shape (n_nodes, ...)
        """
        flat = (weights[:, None] * values.reshape(len(values), -1)).repeat(3, axis=0)
        total = self.incidence @ np.repeat(weights, 3)
        return ((self.incidence @ flat) / total[:, None]).reshape((self.n_nodes, *values.shape[1:]))

    def stiffness(self, s: np.ndarray, law: ConstitutiveLaw) -> sp.csr_matrix:
        r"""Jacobian of :meth:`node_forces` with respect to ``X`` at rest, ``X = s``.

        Differentiating Eq. 11 with ``A`` linear in ``X`` (Eq. 10),

        .. math:: \frac{\partial F_{m i}}{\partial X_{n k}} = -\sum_T dA_0(T)
                  \sum_{jl} \mathbb C_{ijkl}\, \partial_j N_m\, \partial_l N_n,
                  \qquad \mathbb C_{ijkl} = \frac{\partial \mathcal P_{ij}}{\partial \mathcal A_{kl}}(I),

        the P1 stiffness of the law's tangent at the identity (for ``P = J G A``,
        :math:`\mathbb C : H = G(H + \operatorname{tr}H\, I)`, whose divergence is
        :math:`G(\Delta u + \nabla\nabla\cdot u)`, the operator of Eq. A.8).
        The tangent is :func:`tangent_at_identity`.

        Returns
        -------
        scipy.sparse.csr_matrix, shape (2 n_nodes, 2 n_nodes)
            Rows and columns ordered as ``X.reshape(-1)``: ``2 node + component``.
        """
        C = tangent_at_identity(law)
        grad_N, area0 = reference_gradients(s, self.triangles)
        # local[T, m, i, n, k] for vertices m, n of T and components i, k.
        local = -np.einsum("t,ijkl,tmj,tnl->tmink", area0, C, grad_N, grad_N)
        dof = 2 * self.triangles[:, :, None] + np.arange(2)  # (T, vertex, component)
        rows = np.broadcast_to(dof[:, :, :, None, None], local.shape)
        cols = np.broadcast_to(dof[:, None, None, :, :], local.shape)
        n = 2 * self.n_nodes
        return sp.csr_matrix((local.ravel(), (rows.ravel(), cols.ravel())), shape=(n, n))

    def energy(self, X: np.ndarray, s: np.ndarray, law: ConstitutiveLaw) -> float:
        """Discrete energy ``E = sum_T W(A_T) dA0(T)`` (Eq. 8).

        For a law with ``has_energy = False`` this sums its diagnostic density
        and is not a potential of :meth:`node_forces`.
        """
        grad_N, area0 = reference_gradients(s, self.triangles)
        W = law.energy_density(_gradient_from(X, self.triangles, grad_N))
        return float(W @ area0)
