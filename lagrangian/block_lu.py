r"""The cell's Jacobian in two parts, and the block elimination of BDF's Newton matrix.

A node's velocity depends on every force through the fluid, a reference's
rate only on its own triangle or node neighbourhood: :class:`SplitJacobian`
keeps the dense rows of the positions and the sparse rows of the references
apart, and :class:`BlockSchurLU` factorises BDF's Newton matrix ``I - cJ``
from the two parts by eliminating the references' small blocks
(:mod:`lagrangian.bdf` calls it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse as sp

__all__ = ["BlockSchurLU", "SplitJacobian", "as_matrix"]

Matrix = np.ndarray | sp.spmatrix | sp.sparray


@dataclass(frozen=True)
class SplitJacobian:
    """A Jacobian whose leading rows are dense and the rest sparse, kept apart.

    The cell's: a node's velocity depends on every force through the fluid
    (``dense``, the positions' rows), a reference's rate only on its own
    triangle or node neighbourhood (``sparse``, the references' rows).
    ``bdf`` with ``newton_blocks`` factorises its Newton matrix from the two
    parts (:meth:`BlockSchurLU.factor`); every other use takes
    :meth:`toarray`.
    """

    dense: np.ndarray
    sparse: sp.csr_matrix

    @property
    def shape(self) -> tuple[int, int]:
        return self.dense.shape[0] + self.sparse.shape[0], self.dense.shape[1]

    @classmethod
    def of(cls, J: Matrix, n_dense: int) -> "SplitJacobian":
        """A matrix split after its first ``n_dense`` rows."""
        if sp.issparse(J):
            J = J.toarray()
        return cls(np.asarray(J[:n_dense]), sp.csr_matrix(J[n_dense:]))

    def toarray(self) -> np.ndarray:
        return np.vstack([self.dense, self.sparse.toarray()])


def as_matrix(J):
    """A Jacobian as the Rosenbrock and dense BDF paths take it."""
    return J.toarray() if isinstance(J, SplitJacobian) else J


class BlockSchurLU:
    r"""Factor and solve a Newton matrix ``I - cJ`` whose trailing unknowns couple within small blocks.

    With the state split as ``(x, r)``, ``x`` its first ``n_dense`` entries
    and ``r`` blocks of ``block`` entries, the matrix

    .. math:: A = I - cJ = \begin{pmatrix} A_{11} & A_{12} \\ A_{21} & A_{22} \end{pmatrix},
              \qquad A_{22} \approx \operatorname{diag}(B_1, \dots, B_m),

    is solved through the Schur complement ``S = A11 - A12 A22⁻¹ A21``:
    ``y = A22⁻¹ r2``, ``S x1 = r1 - A12 y``, ``x2 = y - A22⁻¹ A21 x1``.  For
    the cell with a per-triangle reference, ``x`` is the node positions
    (coupled to one another through the fluid: dense) and each block one
    triangle's reference (its rate depends on its own reference and its three
    nodes), so ``A22`` is block diagonal, ``A22⁻¹ A21`` has six non-zero
    columns per row and ``S`` is the size of the positions alone.  Measured
    on the paper's cell with ``relaxation=ucm``: the dense LU of scipy's BDF
    took 3.8, 25 and 100 ms at mesh sizes 2.3, 1.6 and 1.2 (564, 1,094 and
    1,774 unknowns), scipy's sparse LU 4.9, 18 and 50 ms (the positions'
    rows are dense).  ``A22`` is ``I - c ∂(rate)/∂r``, the identity plus the
    relaxation's ``c/λ_T``: eliminating it without pivoting across blocks is
    stable.

    With the node-level reference (blocks of 2, one node's ``s``), a node's
    rate also depends on its neighbours' ``s`` (the reference areas and
    gradients of its triangles), and those entries of ``A22``, of size
    ``c/λ_T`` against its unit diagonal, are dropped: the Newton matrix is
    then approximate, as the Jacobian may be.  The Newton iteration still
    converges to the same implicit step (its residual is the exact
    right-hand side); only its rate changes, by a factor of order ``c/λ_T``
    (a few 1e-5 for the λ_T = 2 min transit at Table 1's drive, whose steps
    average about 4 ms against λ_T = 120 s; a creeping cell's steps of
    seconds make it 1e-2).  Measured on that transit, the step count stayed
    within its run-to-run spread (1,423-1,467 steps against 1,410-1,447 with
    the dense LU, the transit time 0.0851 min in both; 1,568 and 1,568 steps
    on the 195-node mesh).  ``pvcell bench`` (rows ``channel-transit-2min``
    and ``channel-transit-2min-fine``) times the transits with it.
    """

    def __init__(self, n_dense: int, block: int) -> None:
        self.n_dense, self.block = n_dense, block
        self._parts: tuple | None = None

    def _split(self, J: SplitJacobian) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``J``'s diagonal blocks ``(m, b, b)`` on the references, and its references' rows on the
        positions block by block: ``(m, b, w)`` values over each block's ``w`` columns, with the
        ``indices`` and ``indptr`` of that layout as a CSR matrix.  Computed once per Jacobian (BDF
        factorises each several times); the layout makes ``A22⁻¹ A21`` one batched product (scipy's
        sparse products cost more than the dense LU on the paper's cell)."""
        if self._parts is None or self._parts[0] is not J:
            n, b = self.n_dense, self.block
            size = J.shape[0]
            m = (size - n) // b
            if n + m * b != size or J.dense.shape[0] != n:
                raise ValueError(f"a matrix of size {size} with {J.dense.shape[0]} dense rows is not "
                                 f"{n} dense unknowns and blocks of {b}")
            rows = np.arange(m * b).reshape(m, b)
            blocks = np.asarray(J.sparse[np.repeat(rows, b, axis=1).ravel(), n + np.tile(rows, (1, b)).ravel()])
            toward = J.sparse[:, :n].tocsr()
            toward.sum_duplicates()
            row = np.repeat(np.arange(m * b), np.diff(toward.indptr))
            group = row // b
            pairs, slot_of = np.unique(group * n + toward.indices, return_inverse=True)
            owner, column = np.divmod(pairs, n)
            counts = np.bincount(owner, minlength=m)
            slot = np.arange(len(pairs)) - np.repeat(np.cumsum(counts) - counts, counts)
            width = max(int(counts.max(initial=0)), 1)
            columns = np.zeros((m, width), dtype=np.int32)  # padding: column 0 with a zero value
            columns[owner, slot] = column
            values = np.zeros((m, b, width))
            values[group, row % b, slot[slot_of]] = toward.data
            indptr = np.arange(m * b + 1, dtype=np.int32) * width
            self._parts = (J, blocks.reshape(m, b, b), values, np.repeat(columns, b, axis=0).ravel(), indptr)
        return self._parts[1:]

    def factor(self, c: float, J: SplitJacobian):
        """The factors of ``I - cJ`` for :meth:`solve`."""
        n, b = self.n_dense, self.block
        blocks, toward, indices, indptr = self._split(J)
        m = len(blocks)
        A11 = -c * J.dense[:, :n]
        A11[np.diag_indices(n)] += 1.0
        A12 = -c * J.dense[:, n:]
        inverse = np.linalg.inv(np.eye(b) - c * blocks)
        # A22⁻¹ A21, kept sparse: each block row reaches only its own nodes' columns.
        coupling = sp.csr_matrix(((inverse @ (-c * toward)).ravel(), indices, indptr), shape=(m * b, n))
        schur = A11 - (coupling.T @ A12.T).T
        return scipy.linalg.lu_factor(schur, overwrite_a=True, check_finite=False), inverse, coupling, A12

    def solve(self, factors, rhs: np.ndarray) -> np.ndarray:
        lu, inverse, coupling, A12 = factors
        n = self.n_dense
        y = (inverse @ rhs[n:].reshape(len(inverse), -1, 1)).ravel()
        x1 = scipy.linalg.lu_solve(lu, rhs[:n] - A12 @ y, check_finite=False)
        return np.concatenate([x1, y - coupling @ x1])
