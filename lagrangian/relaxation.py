r"""Stress relaxation by relaxing the reference configuration: three strategies.

The paper's model of viscoelasticity is the deformation relaxation (Eq. 22)

.. math:: \lambda_T \overset{\nabla}{\mathcal{A}} = I - \mathcal{A},
          \qquad \overset{\nabla}{\mathcal{A}} = \frac{D\mathcal A}{Dt} - \nabla\mathbf U\,\mathcal A,

which it realises, for a deformation gradient constant per triangle, as an
ODE for the reference positions (Eq. 23 = Eq. 35)

.. math:: \mathcal{A}\,\frac{\partial \mathbf{s}}{\partial t} = \frac{1}{\lambda_T}(\mathbf{X} - \mathbf{s}).

Every strategy below is one class with one interface (:class:`Relaxation`):
the reference state it keeps, its rate, the reference geometry the forces of
Eqs. 11–13 use, and the packing of ``(X, reference)`` into the integrators'
state.  Scenes pick one by name (:data:`RELAXATIONS`, the ``relaxation``
parameter) and never handle its layout.

``node``: the paper's Eq. 35 at the nodes
-----------------------------------------
The reference positions ``s`` live at the nodes while ``A`` lives on the
triangles, so Eq. 35 needs ``A`` at a node; the paper leaves that open.
``A^{-1} = ∂s/∂X`` is averaged over the triangles that share node ``k``,
weighted by their reference areas ``dA0(T)`` (the weights of Eq. 13):

.. math:: \dot{\mathbf{s}}_k = \frac{1}{\lambda_T}\,
   \frac{\sum_{T\ni k} dA_0(T)\,\mathcal{A}_T^{-1}}{\sum_{T\ni k} dA_0(T)}
   (\mathbf{X}_k - \mathbf{s}_k).

Averaging the inverse, not inverting the average, keeps the rate linear in
the quantity that is actually a gradient of ``s`` and needs no node-level
inversion; the alternative (``average="direct"``: invert the averaged ``A``)
is kept for measuring how much the choice matters.  Both are exact for a
homogeneous deformation, where every triangle has the same ``A``: then the
reference map stays affine, ``s = S(t) α``, and with ``A = F S^{-1}`` Eq. 35
gives ``λ_T (dA/dt - ∇U A) = I - A`` — Eq. 22 with ``U·∇A = 0`` — which the
tests check.

The step from Eq. 27 to Eq. 28 moves ``A`` through ``∂/∂α``, which holds only
where ``A`` is uniform; on a mesh it jumps from triangle to triangle, and the
rate multiplies the *absolute* displacement ``X − s``.  A rigid translation
``X → X + c`` therefore changes the rate by ``(B_k − B_j) c/λ_T`` between
neighbours with different averages ``B``: the node-level relaxation depends
on how far the network has travelled, which no material law may.  The report
(section "Frame independence") measures it against travel distance.

``element``: Eq. 22 exactly, per triangle
-----------------------------------------
Every triangle ``T`` keeps its own reference edge matrix ``S_T`` (2×2, its
columns the reference edges ``e_1, e_2``; initially the mesh's), and
``A_T = E_T S_T^{-1}`` with ``E_T`` the current edges.  The reference relaxes by

.. math:: \frac{dS_T}{dt} = \frac{1}{\lambda_T}\,(I - \mathcal A_T^{-1})\,S_T .

Then, with ``dE_T/dt = ∇U_T E_T`` for the piecewise-linear motion,

.. math:: \frac{d\mathcal A_T}{dt} = \dot E_T S_T^{-1} - E_T S_T^{-1}\dot S_T S_T^{-1}
          = \nabla\mathbf U_T\,\mathcal A_T - \mathcal A_T\,\frac{(I - \mathcal A_T^{-1})}{\lambda_T}
          = \nabla\mathbf U_T\,\mathcal A_T + \frac{I - \mathcal A_T}{\lambda_T},

which is Eq. 22 exactly (the material derivative of a per-triangle quantity
is its time derivative).  A rigid translation leaves ``E_T`` and so every
``S_T`` unchanged; no node average is needed.  The forces (Eqs. 11–13) use
``S_T`` in place of the nodal reference: shape-function gradients are the
rows of ``S_T^{-1}`` and ``dA0(T) = det(S_T)/2`` enters Eq. 13 as before.  The
reference triangles need no longer fit together, which is what lets a
relaxing network forget its shape locally.  It is not objective: a rigid
rotation ``E → Q E`` turns ``A`` into ``Q A`` and the rate into
``(I − A^{-1}Q^T) S/λ_T`` (Eq. 22 shares this with the paper).

``ucm``: the upper-convected Maxwell model (Eq. 17), per triangle
-----------------------------------------------------------------
Every triangle keeps the inverse of its reference metric,
``H_T = (S_T^T S_T)^{-1}`` (symmetric positive definite), relaxing by

.. math:: \frac{dH_T}{dt} = \frac{1}{\lambda_T}\,\big(E_T^{-1}E_T^{-T} - H_T\big).

The Finger tensor is ``C_T = A_T A_T^T = E_T H_T E_T^T``, and

.. math:: \frac{dC_T}{dt} = \nabla\mathbf U\,C_T + C_T\,\nabla\mathbf U^T
          + E_T\,\dot H_T\,E_T^T
          = \nabla\mathbf U\,C_T + C_T\,\nabla\mathbf U^T + \frac{I - C_T}{\lambda_T},

i.e. ``λ_T C^∇ = I − C``, Eq. 17, exactly; with ``σ = G C`` it is Eq. 18.  A
rigid motion ``E → Q E`` leaves ``E^{-1}E^{-T}`` and so ``H`` unchanged, and
``C → Q C Q^T``: the model is objective.

The forces need an ``S`` with ``S^T S = H^{-1}``; any one will do.  Two
choices differ by a rotation, ``S' = R S`` (``R^T R = I``, ``det R = 1``), so
``A' = E S'^{-1} = A R^T``, ``C' = A R^T R A^T = C``, ``J' = J`` and
``dA0' = det(S')/2 = dA0``; the energy of every isotropic law, Eq. 9
included, depends on ``A`` only through ``C`` and ``J``, so the discrete
energy ``E = Σ_T W(A_T) dA0(T)`` and its gradient, the forces of Eq. 11, are
the same.  For laws given by ``P`` alone (``P = J G A``) the same holds from
``P(A R^T) = P(A) R^T`` and ``∇N' = R ∇N``: ``P' ∇N'_k = P ∇N_k``.  The code
takes the upper-triangular Cholesky factor of ``H^{-1}`` (positive diagonal,
so ``det S > 0``).

``relaxation_time = inf`` is the poroelastic (purely elastic) network for
every strategy: the reference does not move at all.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
import scipy.sparse as sp

from lagrangian.diagnostics import check_mesh
from lagrangian.elasticity import (
    ForceKernel, deformation_gradient, edge_matrices, gradients_from_edges, inverse, reference_gradients,
)

AVERAGES = ("inverse", "direct")


def reference_rate(
    X: np.ndarray,
    s: np.ndarray,
    kernel: ForceKernel,
    relaxation_time: float,
    average: str = "inverse",
) -> np.ndarray:
    """Rate of change of the reference positions, ``ds/dt`` of Eq. 35 at the nodes.

    Parameters
    ----------
    X, s : ndarray, shape (n_nodes, 2)
        Current and reference node positions.
    kernel : ForceKernel
        The mesh's kernel (its triangles and node scatter).
    relaxation_time : float
        ``λ_T``; ``inf`` gives zero rate.
    average : {"inverse", "direct"}
        Average ``A^{-1}`` over the node's triangles, or invert the average of ``A``.

    Returns
    -------
    ndarray, shape (n_nodes, 2)
    """
    if math.isinf(relaxation_time):
        return np.zeros_like(s)
    grad_N, area0 = reference_gradients(s, kernel.triangles)
    A = deformation_gradient(X, s, kernel.triangles, grad_N)
    if average == "inverse":
        B = kernel.node_average(inverse(A), area0)
    elif average == "direct":
        B = inverse(kernel.node_average(A, area0))
    else:
        raise ValueError(f"unknown average '{average}'; expected one of {', '.join(AVERAGES)}")
    return np.einsum("nij,nj->ni", B, X - s) / relaxation_time


def element_rate(X: np.ndarray, S: np.ndarray, triangles: np.ndarray, relaxation_time: float) -> np.ndarray:
    """``dS_T/dt = (I - A_T^{-1}) S_T / λ_T`` for every triangle (module doc, ``element``).

    Parameters
    ----------
    X : ndarray, shape (n_nodes, 2)
        Current positions.
    S : ndarray, shape (n_triangles, 2, 2)
        Reference edge matrices.
    triangles : ndarray, shape (n_triangles, 3)
    relaxation_time : float
        ``λ_T``; ``inf`` gives zero rate.
    """
    if math.isinf(relaxation_time):
        return np.zeros_like(S)
    A = edge_matrices(X, triangles) @ inverse(S)
    return (S - inverse(A) @ S) / relaxation_time


def cholesky_factors(H: np.ndarray) -> np.ndarray:
    """Upper-triangular ``S`` with ``S^T S = H^{-1}`` for every triangle (module doc, ``ucm``).

    A metric that is not positive definite gives NaN entries, which the
    soundness checks flag as a degenerate reference.
    """
    M = inverse(H)
    with np.errstate(invalid="ignore"):
        a = np.sqrt(M[:, 0, 0])
        b = M[:, 0, 1] / a
        c = np.sqrt(M[:, 1, 1] - b * b)
    S = np.zeros_like(H)
    S[:, 0, 0], S[:, 0, 1], S[:, 1, 1] = a, b, c
    return S


def ucm_rate(X: np.ndarray, H: np.ndarray, triangles: np.ndarray, relaxation_time: float) -> np.ndarray:
    """``dH_T/dt = (E_T^{-1} E_T^{-T} - H_T) / λ_T`` for every triangle (module doc, ``ucm``)."""
    if math.isinf(relaxation_time):
        return np.zeros_like(H)
    E_inv = inverse(edge_matrices(X, triangles))
    return (E_inv @ np.swapaxes(E_inv, -1, -2) - H) / relaxation_time


def triangle_incidence(triangles: np.ndarray, n_nodes: int) -> sp.csr_matrix:
    """``T[t, k] = 1`` where node ``k`` is a vertex of triangle ``t``, shape ``(n_triangles, n_nodes)``."""
    n_tri = len(triangles)
    return sp.csr_matrix((np.ones(3 * n_tri), (np.repeat(np.arange(n_tri), 3), np.ravel(triangles))),
                         shape=(n_tri, n_nodes))


class Relaxation:
    """One reference-relaxation strategy on one mesh: its state, rate and reference geometry.

    Subclasses set :attr:`name`, :attr:`per_triangle` and implement
    :meth:`initial`, :meth:`geometry` and :meth:`rate`.

    Parameters
    ----------
    kernel : ForceKernel
        The mesh's kernel (its triangles and node scatter).
    """

    name: ClassVar[str]
    #: Whether the reference lives on the triangles (shape ``(n_triangles, 2, 2)``)
    #: or at the nodes (shape ``(n_nodes, 2)``).
    per_triangle: ClassVar[bool]

    def __init__(self, kernel: ForceKernel) -> None:
        self.kernel = kernel
        self.triangles = kernel.triangles
        self.n_nodes = kernel.n_nodes

    # -- the strategy
    def initial(self, points: np.ndarray) -> np.ndarray:
        """The reference state of a network at rest at ``points``."""
        raise NotImplementedError

    def geometry(self, reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Reference shape-function gradients ``(n_triangles, 3, 2)`` and signed areas ``dA0(T)``."""
        raise NotImplementedError

    def rate(self, X: np.ndarray, reference: np.ndarray, relaxation_time: float) -> np.ndarray:
        """The reference's rate of change at current positions ``X``."""
        raise NotImplementedError

    # -- derived from the strategy
    @property
    def reference_shape(self) -> tuple[int, ...]:
        return (len(self.triangles), 2, 2) if self.per_triangle else (self.n_nodes, 2)

    def deformation_gradient(self, X: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """``A_T`` of every triangle (Eq. 10), shape ``(n_triangles, 2, 2)``."""
        return deformation_gradient(X, None, self.triangles, self.geometry(reference)[0])

    def reference_areas(self, reference: np.ndarray) -> np.ndarray:
        """Signed reference area ``dA0(T)`` of every triangle."""
        return self.geometry(reference)[1]

    def node_areas(self, reference: np.ndarray) -> np.ndarray:
        """Node areas ``dA_k`` of Eq. 13."""
        return self.kernel.areas_from(self.reference_areas(reference))

    def pack(self, X: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """The integrators' state (or its rate) from positions and reference (or their rates)."""
        return np.concatenate([np.ravel(X), np.ravel(reference)])

    def unpack(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Views ``(X, reference)`` of a state made by :meth:`pack`."""
        y = np.ravel(y)
        n = 2 * self.n_nodes
        return y[:n].reshape(self.n_nodes, 2), y[n:].reshape(self.reference_shape)

    def initial_state(self, points: np.ndarray) -> np.ndarray:
        """The state of a network at rest at ``points``."""
        return self.pack(points, self.initial(points))

    def check(self, t: float, X: np.ndarray, reference: np.ndarray, likely_cause: str) -> None:
        """Raise :class:`~lagrangian.diagnostics.NumericalFailure` on a non-finite state or an
        inverted current or reference triangle, naming this relaxation."""
        check_mesh(t, X, reference, self.triangles, likely_cause,
                   reference_area=self.reference_areas(reference) if self.per_triangle else None,
                   relaxation=self.name)

    def reference_edges(self, X: np.ndarray, reference: np.ndarray) -> tuple[np.ndarray, bool]:
        """Each triangle's reference edges ``e_1, e_2`` as columns, shape ``(n_triangles, 2, 2)``, and
        whether the reference fixes their orientation (``False``: known up to a turn, and given turned
        as the triangle is now), for drawing the reference (:func:`comparisons.frames.reference_shape`)."""
        raise NotImplementedError

    def support(self) -> sp.csr_matrix:
        """Which triangles each reference unit (a node, or a triangle) enters: shape
        ``(n_units, n_triangles)``, for the sparsity of finite-difference Jacobians."""
        if self.per_triangle:
            return sp.identity(len(self.triangles), format="csr")
        return triangle_incidence(self.triangles, self.n_nodes).T.tocsr()


class NodeRelaxation(Relaxation):
    """The paper's Eq. 35 at the nodes (module doc, ``node``); the state stacks ``(X, s)``."""

    name = "node"
    per_triangle = False

    def __init__(self, kernel: ForceKernel, average: str = "inverse") -> None:
        super().__init__(kernel)
        self.average = average

    def initial(self, points: np.ndarray) -> np.ndarray:
        return np.array(points, dtype=float)

    def geometry(self, reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return reference_gradients(reference, self.triangles)

    def rate(self, X: np.ndarray, reference: np.ndarray, relaxation_time: float) -> np.ndarray:
        return reference_rate(X, reference, self.kernel, relaxation_time, self.average)

    def reference_edges(self, X: np.ndarray, reference: np.ndarray) -> tuple[np.ndarray, bool]:
        return edge_matrices(reference, self.triangles), True

    # The node state keeps the layout ``np.stack([X, s])`` of shape (2, n_nodes, 2) that
    # earlier results were computed in (the same numbers, in the same order, as ``pack``).
    def pack(self, X: np.ndarray, reference: np.ndarray) -> np.ndarray:
        return np.stack([X, reference])

    def unpack(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        y = np.reshape(y, (2, self.n_nodes, 2))
        return y[0], y[1]


class ElementRelaxation(Relaxation):
    """Eq. 22 exactly per triangle: each keeps its reference edge matrix ``S_T`` (module doc)."""

    name = "element"
    per_triangle = True

    def initial(self, points: np.ndarray) -> np.ndarray:
        return edge_matrices(points, self.triangles)

    def geometry(self, reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return gradients_from_edges(reference)

    def rate(self, X: np.ndarray, reference: np.ndarray, relaxation_time: float) -> np.ndarray:
        return element_rate(X, reference, self.triangles, relaxation_time)

    def reference_edges(self, X: np.ndarray, reference: np.ndarray) -> tuple[np.ndarray, bool]:
        return reference, True  # S_T, in the fixed frame (Eq. 22)


class UpperConvectedRelaxation(Relaxation):
    """The upper-convected Maxwell model per triangle: each keeps ``H_T = (S_T^T S_T)^{-1}``."""

    name = "ucm"
    per_triangle = True

    def initial(self, points: np.ndarray) -> np.ndarray:
        S = edge_matrices(points, self.triangles)
        return inverse(np.swapaxes(S, -1, -2) @ S)

    def geometry(self, reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return gradients_from_edges(cholesky_factors(reference))

    def rate(self, X: np.ndarray, reference: np.ndarray, relaxation_time: float) -> np.ndarray:
        return ucm_rate(X, reference, self.triangles, relaxation_time)

    def reference_edges(self, X: np.ndarray, reference: np.ndarray) -> tuple[np.ndarray, bool]:
        """``H_T`` is a metric, with no orientation: the current edges with the stretch removed,
        ``V⁻¹ D`` (``A = V R``, ``V = (A Aᵀ)^½``): the triangle at rest, turned as it is now."""
        A = self.deformation_gradient(X, reference)
        values, vectors = np.linalg.eigh(A @ np.swapaxes(A, -1, -2))
        inverse_stretch = vectors @ np.swapaxes(vectors / np.sqrt(values)[:, None, :], -1, -2)
        return inverse_stretch @ edge_matrices(X, self.triangles), False


RELAXATIONS: dict[str, type[Relaxation]] = {
    cls.name: cls for cls in (NodeRelaxation, ElementRelaxation, UpperConvectedRelaxation)
}
"""Relaxation strategies by name, for the ``relaxation`` parameter of the scenes."""

RELAXATION_DOC = ("reference relaxation: node = the paper's Eq. 35 at the nodes; element = Eq. 22 exactly "
                  "per triangle; ucm = upper-convected Maxwell (Eq. 17) per triangle (lagrangian.relaxation)")
