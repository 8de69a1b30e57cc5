"""The rates of a free network: elastic force density (Eq. 13) and the reference's rate.

One object per mesh, law and relaxation strategy (:mod:`lagrangian.relaxation`:
``node`` is the paper's Eq. 35, ``element`` Eq. 22 per triangle, ``ucm`` the
upper-convected Maxwell model per triangle), with two interchangeable backends:

``numba``
    The fused, compiled kernels of :mod:`lagrangian.compiled` (the default).
``numpy``
    :class:`lagrangian.elasticity.ForceKernel` and the strategy's own rate:
    the readable reference the compiled kernels are tested against, and the
    baseline of ``pvcell bench``.

The strategy (:attr:`NetworkRates.relaxation`) owns the state's layout:
callers build states with ``relaxation.initial_state`` and read them with
``relaxation.unpack``.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from lagrangian.diagnostics import signed_areas
from lagrangian.elasticity import ConstitutiveLaw, ForceKernel
from lagrangian.relaxation import RELAXATIONS, Relaxation, triangle_incidence

BACKENDS = ("numba", "numpy")


class NetworkRates:
    """Force density and reference rate of a network at every node (or triangle).

    Parameters
    ----------
    kernel : ForceKernel
        The mesh's vectorised kernel (also used for VTK frames and energies).
    law : ConstitutiveLaw
        The material law.
    relaxation_time : float
        ``λ_T``; ``inf`` freezes the reference configuration.
    backend : {"numba", "numpy"}
    relaxation : str
        Name of the strategy in :data:`lagrangian.relaxation.RELAXATIONS`.
    """

    def __init__(self, kernel: ForceKernel, law: ConstitutiveLaw, relaxation_time: float,
                 backend: str = "numba", relaxation: str = "node") -> None:
        if backend not in BACKENDS:
            raise ValueError(f"unknown backend '{backend}'; expected one of {', '.join(BACKENDS)}")
        if relaxation not in RELAXATIONS:
            raise ValueError(f"unknown relaxation '{relaxation}'; expected one of {', '.join(RELAXATIONS)}")
        self.kernel, self.law, self.relaxation_time, self.backend = kernel, law, relaxation_time, backend
        self.relaxation: Relaxation = RELAXATIONS[relaxation](kernel)
        if backend == "numba":
            from lagrangian.compiled import LAW_CODES  # numba compiles on first use only

            self._code = LAW_CODES[type(law)]
            self._moduli = (float(law.shear_modulus), float(getattr(law, "bulk_modulus", 0.0)))
            self._inv_lambda = 0.0 if math.isinf(relaxation_time) else 1.0 / relaxation_time

    def __call__(self, X: np.ndarray, reference: np.ndarray, areas: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray, int]:
        """``(force_density, reference_rate, bad)`` at positions ``X`` and ``reference``.

        ``bad`` is the index of a triangle whose reference or current area is
        not positive (or not finite), -1 when every triangle is sound; the
        caller turns it into a :class:`~lagrangian.diagnostics.NumericalFailure`
        with the time and the likely cause.  ``areas``, shape ``(n_nodes,)``,
        if given, receives the node areas ``dA_k`` of Eq. 13 (the compiled
        kernel forms them on its way to the density: the nodal force, density
        times area, then costs nothing more).
        """
        relaxation = self.relaxation
        if self.backend == "numba":
            from lagrangian.compiled import network_rates, network_rates_per_triangle

            force, rate = np.empty_like(X), np.empty_like(reference)
            area = np.empty(len(X)) if areas is None else areas
            if relaxation.per_triangle:
                bad = network_rates_per_triangle(X, reference, self.kernel.triangles, self._code, *self._moduli,
                                                 self._inv_lambda, relaxation.name == "ucm", force, rate, area)
            else:
                bad = network_rates(X, reference, self.kernel.triangles, self._code, *self._moduli,
                                    self._inv_lambda, force, rate, area)
            return force, rate, int(bad)
        triangles = self.kernel.triangles
        grad_N, area0 = relaxation.geometry(reference)
        sound = (area0 > 0) & (signed_areas(X, triangles) > 0)
        bad = -1 if sound.all() else int(np.flatnonzero(~sound)[0])
        force = self.kernel.force_density_from(X, grad_N, area0, self.law)
        if areas is not None:
            areas[:] = self.kernel.areas_from(area0)
        return force, relaxation.rate(X, reference, self.relaxation_time), bad

    def jacobian_at_rest(self, s: np.ndarray, xi: float, prescribed: np.ndarray) -> sp.csr_matrix:
        r"""Jacobian of the state's rate at rest (``X = s``), for the linearly implicit schemes.

        For ``node``, with the state ``y = (X, s)`` flattened as
        ``np.stack([X, s]).ravel()``, ``K`` the law's stiffness
        (:meth:`ForceKernel.stiffness`) and ``M`` the node areas,

        .. math:: W = \begin{pmatrix} P\,M^{-1}K/\xi & -P\,M^{-1}K/\xi \\
                  I/\lambda_T & -I/\lambda_T \end{pmatrix},

        where ``P`` zeroes the rows of the ``prescribed`` nodes (their velocity
        does not depend on the state).  The force depends on ``s`` as on
        ``-X`` up to the prestress ``P(I)``, whose nodal forces cancel at
        interior nodes (``Σ_T dA0 ∇N_k = 0``), so ``-K`` is the ``s`` block.
        Eq. 35 at rest has ``A = I``.  The W-methods keep their order for any
        ``W``; this one is exact for the linearised problem.

        For the per-triangle strategies the same blocks are taken by grouped
        forward differences of the rates at rest (:class:`GroupedDifferences`
        with the mesh's sparsity): exact to the difference error, prestress
        terms included, at a few dozen rate evaluations.

        Parameters
        ----------
        s : ndarray, shape (n_nodes, 2)
            The rest configuration.
        xi : float
            Drag coefficient ``ξ``.
        prescribed : ndarray of bool, shape (n_nodes,)
            Nodes whose velocity is given.
        """
        free = np.repeat(~np.asarray(prescribed, dtype=bool), 2).astype(float)
        if self.relaxation.per_triangle:
            return self._differenced_jacobian(s, xi, free)
        n = 2 * self.kernel.n_nodes
        scale = free / (xi * np.repeat(self.kernel.node_areas(s), 2))
        elastic = sp.diags(scale) @ self.kernel.stiffness(s, self.law)
        rate = 0.0 if math.isinf(self.relaxation_time) else 1.0 / self.relaxation_time
        relax = rate * sp.identity(n)
        return sp.bmat([[elastic, -elastic], [relax, -relax]], format="csr")

    def _differenced_jacobian(self, s: np.ndarray, xi: float, free: np.ndarray) -> sp.csr_matrix:
        relaxation = self.relaxation
        y0 = relaxation.initial_state(s)

        def f(y: np.ndarray) -> np.ndarray:
            X, reference = relaxation.unpack(y)
            force, rate, _ = self(X, reference)
            return relaxation.pack(free.reshape(-1, 2) * force / xi, rate)

        return GroupedDifferences(state_sparsity(relaxation))(f, y0).tocsr()


def state_sparsity(relaxation: Relaxation, extra_node_links: sp.spmatrix | None = None) -> sp.csr_matrix:
    """Which entries of a network's packed rate can change with which entries of its packed state.

    With ``T`` the triangle-node incidence and ``Z`` the reference units'
    support (:meth:`~lagrangian.relaxation.Relaxation.support`), node forces
    depend on the positions of ``TᵀT`` and the references of ``TᵀZᵀ``; the
    reference rates on the positions of ``Z T`` and the references of
    ``Z Zᵀ``.  ``extra_node_links`` (nodes × nodes) adds couplings of other
    node forces, such as the membrane's along its loop.

    Returns
    -------
    scipy.sparse.csr_matrix of bool, shape (packed size, packed size)
    """
    T = triangle_incidence(relaxation.triangles, relaxation.n_nodes)
    Z = relaxation.support()
    node_node = T.T @ T
    if extra_node_links is not None:
        node_node = node_node + extra_node_links
    unit = int(np.prod(relaxation.reference_shape[1:]))
    blocks = [[sp.kron(node_node, np.ones((2, 2))), sp.kron(T.T @ Z.T, np.ones((2, unit)))],
              [sp.kron(Z @ T, np.ones((unit, 2))), sp.kron(Z @ Z.T, np.ones((unit, unit)))]]
    pattern = sp.bmat(blocks, format="csr")
    pattern.data[:] = 1.0
    return pattern.astype(bool)


def column_groups(pattern: sp.spmatrix) -> list[np.ndarray]:
    """Columns that share no row of ``pattern``: a greedy colouring of its column intersection
    graph (Curtis, Powell & Reid 1974), so one difference gives every column of a group."""
    pattern = sp.csc_matrix(pattern, dtype=float)
    overlap = (pattern.T @ pattern).tocsr()
    colour = np.full(pattern.shape[1], -1)
    for j in range(pattern.shape[1]):
        taken = set(colour[overlap.indices[overlap.indptr[j]:overlap.indptr[j + 1]]])
        colour[j] = next(c for c in range(pattern.shape[1]) if c not in taken)
    return [np.flatnonzero(colour == c) for c in range(colour.max() + 1)]


class GroupedDifferences:
    """Forward-difference Jacobians of functions with the sparsity ``pattern``, one evaluation
    per column group.

    ``pattern`` (rows × columns) bounds where each column can reach; the
    columns of a group (:func:`column_groups`) reach disjoint rows, so each
    entry equals its column-by-column difference.  Each group's stored
    entries are listed once, here, so that a Jacobian scatters each group's
    difference in one indexed assignment, into the data of a sparse matrix
    with ``pattern``'s structure (the dense form of the cell's Jacobian is
    mostly zeros: its product with the mobility and BDF's Newton matrix use
    the sparse one).  Steps are ``sqrt(eps) max(|y_j|, 1)``.
    """

    def __init__(self, pattern: sp.spmatrix) -> None:
        self.pattern = pattern = sp.csc_matrix(pattern)
        self.groups = column_groups(pattern)
        counts = np.diff(pattern.indptr)
        self._entries = []
        for group in self.groups:
            # Column j's run of ``pattern.indices`` is ``indptr[j]:indptr[j + 1]``.
            n = counts[group]
            runs = np.repeat(pattern.indptr[group] - (np.cumsum(n) - n), n) + np.arange(n.sum())
            self._entries.append((runs, pattern.indices[runs], np.repeat(group, n)))

    def __call__(self, f, y: np.ndarray) -> sp.csc_matrix:
        """The Jacobian of ``f`` (flat array to flat array) at ``y``, shape ``(f(y).size, y.size)``,
        with ``pattern``'s structure (an entry the differences leave at zero is stored)."""
        v = np.ravel(y).astype(float)
        f0 = np.ravel(f(v))
        data = np.zeros(self.pattern.nnz)
        steps = np.sqrt(np.finfo(float).eps) * np.maximum(np.abs(v), 1.0)
        for group, (runs, rows, cols) in zip(self.groups, self._entries):
            w = v.copy()
            w[group] += steps[group]
            data[runs] = (np.ravel(f(w)) - f0)[rows] / steps[cols]
        return sp.csc_matrix((data, self.pattern.indices, self.pattern.indptr), shape=(f0.size, v.size))
