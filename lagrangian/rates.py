"""The rates of a free network: elastic force density (Eq. 13) and reference rate (Eq. 35).

One object per mesh and law, with two interchangeable backends:

``numba``
    The fused, compiled kernel of :mod:`lagrangian.compiled` (the default).
``numpy``
    :class:`lagrangian.elasticity.ForceKernel` and
    :func:`lagrangian.relaxation.reference_rate`: the readable reference the
    compiled kernel is tested against, and the baseline of ``pvcell bench``.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from lagrangian.diagnostics import signed_areas
from lagrangian.elasticity import ConstitutiveLaw, ForceKernel
from lagrangian.relaxation import reference_rate

BACKENDS = ("numba", "numpy")


class NetworkRates:
    """Force density and reference rate of a network at every node.

    Parameters
    ----------
    kernel : ForceKernel
        The mesh's vectorised kernel (also used for VTK frames and energies).
    law : ConstitutiveLaw
        The material law.
    relaxation_time : float
        ``λ_T``; ``inf`` freezes the reference configuration.
    backend : {"numba", "numpy"}
    """

    def __init__(self, kernel: ForceKernel, law: ConstitutiveLaw, relaxation_time: float,
                 backend: str = "numba") -> None:
        if backend not in BACKENDS:
            raise ValueError(f"unknown backend '{backend}'; expected one of {', '.join(BACKENDS)}")
        self.kernel, self.law, self.relaxation_time, self.backend = kernel, law, relaxation_time, backend
        if backend == "numba":
            from lagrangian.compiled import LAW_CODES  # numba compiles on first use only

            self._code = LAW_CODES[type(law)]
            self._moduli = (float(law.shear_modulus), float(getattr(law, "bulk_modulus", 0.0)))
            self._inv_lambda = 0.0 if math.isinf(relaxation_time) else 1.0 / relaxation_time

    def __call__(self, X: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """``(force_density, ds_dt, bad)`` at positions ``X`` and reference ``s``.

        ``bad`` is the index of a triangle whose reference or current area is
        not positive (or not finite), -1 when every triangle is sound; the
        caller turns it into a :class:`~lagrangian.diagnostics.NumericalFailure`
        with the time and the likely cause.
        """
        if self.backend == "numba":
            from lagrangian.compiled import network_rates

            force, rate = np.empty_like(X), np.empty_like(s)
            bad = network_rates(X, s, self.kernel.triangles, self._code, *self._moduli,
                                self._inv_lambda, force, rate)
            return force, rate, int(bad)
        triangles = self.kernel.triangles
        sound = (signed_areas(s, triangles) > 0) & (signed_areas(X, triangles) > 0)
        bad = -1 if sound.all() else int(np.flatnonzero(~sound)[0])
        force = self.kernel.force_density(X, s, self.law)
        return force, reference_rate(X, s, self.kernel, self.relaxation_time), bad

    def jacobian_at_rest(self, s: np.ndarray, xi: float, prescribed: np.ndarray) -> sp.csr_matrix:
        r"""Jacobian of ``d(X, s)/dt`` at rest (``X = s``), for the linearly implicit schemes.

        With the state ``y = (X, s)`` flattened as ``np.stack([X, s]).ravel()``
        and ``K`` the law's stiffness (:meth:`ForceKernel.stiffness`), ``M`` the
        node areas,

        .. math:: W = \begin{pmatrix} P\,M^{-1}K/\xi & -P\,M^{-1}K/\xi \\
                  I/\lambda_T & -I/\lambda_T \end{pmatrix},

        where ``P`` zeroes the rows of the ``prescribed`` nodes (their velocity
        does not depend on the state).  The force depends on ``s`` as on
        ``-X`` up to the prestress ``P(I)``, whose nodal forces cancel at
        interior nodes (``Σ_T dA0 ∇N_k = 0``), so ``-K`` is the ``s`` block.
        Eq. 35 at rest has ``A = I``.  The W-methods keep their order for any
        ``W``; this one is exact for the linearised problem.

        Parameters
        ----------
        s : ndarray, shape (n_nodes, 2)
            The rest configuration.
        xi : float
            Drag coefficient ``ξ``.
        prescribed : ndarray of bool, shape (n_nodes,)
            Nodes whose velocity is given.
        """
        n = 2 * self.kernel.n_nodes
        free = np.repeat(~np.asarray(prescribed, dtype=bool), 2).astype(float)
        scale = free / (xi * np.repeat(self.kernel.node_areas(s), 2))
        elastic = sp.diags(scale) @ self.kernel.stiffness(s, self.law)
        rate = 0.0 if math.isinf(self.relaxation_time) else 1.0 / self.relaxation_time
        relax = rate * sp.identity(n)
        return sp.bmat([[elastic, -elastic], [relax, -relax]], format="csr")
