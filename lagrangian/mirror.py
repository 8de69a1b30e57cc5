r"""The channel's wall system factorised whole, or by its mirror symmetry about the axis.

Two factorisations of the system of Eqs. 65-67 behind one interface
(:class:`DenseFactor`, :class:`MirrorFactor`): ``solve(b, trans, single)``
(``A z = b``, or ``A^T z = b``, in double or single precision) and
``columns(rows)`` (the columns ``A^{-1} e_i`` of the unknowns ``rows``, which
the far field's elimination needs: :mod:`lagrangian.far_field`).
:class:`lagrangian.stokeslets.ChannelStokeslets` picks one by its ``mirror``
flag; the scenes by ``mirror_solve`` (:mod:`comparisons.scenes.channel_flow`).

The symmetry
------------
The stepped channel is symmetric about its axis ``y = 0``, and so are its
points (the walls' and the inlet and outlet lines', to the round-off of their
construction, 1e-14 µm): every point ``p`` has a mirror image ``σ(p)`` at
``(x, -y)``, a point on the axis being its own.  The reflection
``(x, y) → (x, -y)`` maps a regularized Stokeslet of force ``(f_x, f_y)`` to
one of force ``(f_x, -f_y)`` at the mirror point, so with ``R`` the matrix
that moves unknown ``2p + c`` to ``2σ(p) + c`` with the sign ``s_c = (+1,
-1)[c]`` (and leaves ``u_max`` alone: the Poiseuille profile is even in ``y``
and the mean pressures are taken on lines symmetric about the axis),

.. math:: R A = A R, \qquad R^2 = I, \qquad R^T = R.

The unknowns split into the symmetric ones (``R z = z``) and the
antisymmetric ones (``R z = -z``), and ``A`` maps each space to itself.  With
``Q = (Q_s\; Q_a)`` the orthonormal basis of the two (for a pair of mirror
unknowns ``(e_i ± s_i e_{σ(i)})/\sqrt2``; on the axis ``e_i``, the ``x``
components symmetric and the ``y`` ones antisymmetric; ``u_max``
symmetric),

.. math:: Q^T A Q = \begin{pmatrix} B_s & 0 \\ 0 & B_a \end{pmatrix}, \qquad
          A^{-1} = Q_s B_s^{-1} Q_s^T + Q_a B_a^{-1} Q_a^T,

and ``A^T`` likewise with the blocks transposed: the even and odd parts of
one reflection, the simplest case of the reduction of a boundary-element
system by its geometry's symmetry group (Lobry & Broche, Eng. Anal. Bound.
Elem. 14, 229-238, 1994; Bonnet, Int. J. Numer. Meth. Eng. 57, 1053-1083,
2003, for a plane of symmetry and partial symmetry).  Each block has half the
unknowns: the two LUs cost a quarter of the whole one (``2 (n/2)^3`` against
``n^3``), a solve half.  Only the rows of one point of each pair (and of the
axis points and the pressure condition) are assembled: a row of a symmetric
vector's image fixes its mirror row, so ``B_s = D_s A[r_s, :] Q_s`` with
``r_s`` the unknowns that carry the symmetric basis and ``D_s`` their
normalisation (``\sqrt2`` for a pair, 1 on the axis), and ``B_a`` likewise.

The columns of a pair of mirror unknowns are mirror images,
``A^{-1} e_{σ(i)} = s_i R A^{-1} e_i``, and both come from the same two
half-size solves (:meth:`MirrorFactor.columns`), so the far field's solve
with its corridor's near unknowns (a set that is its own mirror image, the
corridor being symmetric) takes a quarter of the dense factor's work.

Exactness: the points are snapped to exact mirror images
(:class:`MirrorSymmetry`: the points of the lower half are set to the mirror
images of the upper half's, a change of their round-off), so that the
assembled kernel's rows commute with ``R`` to the last bit (an offset and its
mirror image have the same square, the kernel's coefficients depend on
nothing else).  The mean-pressure row is symmetric to its round-off (its
Gauss points are mirror images to theirs); its antisymmetric part, of that
size, is what the halves leave out.  So the two halves are those of the
system the dense factor solves, to its round-off
(``tests/lagrangian/test_mirror.py``).  Channels without the symmetry (a mismatch beyond
:data:`MIRROR_TOLERANCE`, or blob sizes that differ between mirror points) take
the dense factor.
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from scipy.spatial import cKDTree

__all__ = ["DenseFactor", "MirrorFactor", "MirrorSymmetry", "mirror_pairing"]

#: Two points are mirror images when ``(x, -y)`` of one is within this fraction of the points'
#: largest coordinate of the other: in the scenes' channel (70 µm) 7e-11 µm, over three orders above
#: the 1e-14 µm of the points' construction and far below any spacing a channel has.
MIRROR_TOLERANCE = 1e-12


def mirror_pairing(points: np.ndarray, epsilons: np.ndarray) -> np.ndarray | None:
    """``σ``: the index of each point's mirror image ``(x, -y)``, or ``None`` if some point has none
    within :data:`MIRROR_TOLERANCE` of the points' extent, or a blob size other than its image's
    (to ``1e-12`` relative)."""
    if not len(points):
        return None
    distance, sigma = cKDTree(points).query(points * [1.0, -1.0])
    if distance.max() > MIRROR_TOLERANCE * max(float(np.abs(points).max()), 1.0):
        return None
    if not np.array_equal(sigma[sigma], np.arange(len(points))):
        return None
    if not np.allclose(epsilons[sigma], epsilons, rtol=1e-12, atol=0.0):
        return None
    return sigma


class DenseFactor:
    """The whole system's LU (LAPACK's ``getrf``): the factor of channels without the symmetry,
    and the design before :class:`MirrorFactor`.

    Parameters
    ----------
    A : ndarray, shape (n, n)
        The system (overwritten by its factors).
    """

    def __init__(self, A: np.ndarray) -> None:
        start = time.perf_counter()
        self.n = len(A)
        self._lu = scipy.linalg.lu_factor(A, overwrite_a=True, check_finite=False)
        self._single = None  # the factors rounded to single precision, on first use
        self.factorisation_s = time.perf_counter() - start

    def solve(self, b: np.ndarray, trans: bool = False, single: bool = False) -> np.ndarray:
        """``A^{-1} b`` (``A^{-T} b`` with ``trans``); with ``single``, in single precision with the
        factors rounded to it (a float32 result)."""
        if single and self._single is None:
            self._single = (self._lu[0].astype(np.float32), self._lu[1])
        lu = self._single if single else self._lu
        return scipy.linalg.lu_solve(lu, b.astype(np.float32) if single else b, trans=int(trans),
                                     check_finite=False)

    def columns(self, rows: np.ndarray) -> np.ndarray:
        """``A^{-1}[:, rows]``, shape ``(n, len(rows))``."""
        unit = np.zeros((self.n, len(rows)))
        unit[rows, np.arange(len(rows))] = 1.0
        return self.solve(unit)


class MirrorSymmetry:
    """The mirror pairing of a channel's points and the two bases of its unknowns (module doc).

    Parameters
    ----------
    sigma : ndarray of int
        The mirror image of each point (:func:`mirror_pairing`).
    points : ndarray, shape (n_points, 2)
        The points; the lower one of each pair is replaced by its partner's exact image.
    epsilons : ndarray, shape (n_points,)
        Their blob sizes; the lower one of each pair takes its partner's.

    Attributes
    ----------
    points, epsilons : ndarray
        The snapped points and blob sizes (module doc: exactness).
    row_points : ndarray of int
        The points whose rows of the system the factor needs: one of each pair (the upper) and
        those on the axis.
    """

    def __init__(self, sigma: np.ndarray, points: np.ndarray, epsilons: np.ndarray) -> None:
        on_axis = sigma == np.arange(len(sigma))
        upper = (~on_axis) & ((points[:, 1] > points[sigma, 1])
                              | ((points[:, 1] == points[sigma, 1]) & (np.arange(len(sigma)) < sigma)))
        self.points = points.copy()
        self.points[sigma[upper]] = points[upper] * [1.0, -1.0]
        self.points[on_axis, 1] = 0.0
        self.epsilons = epsilons.copy()
        self.epsilons[sigma[upper]] = epsilons[upper]
        self.row_points = np.flatnonzero(upper | on_axis)
        n = 2 * len(points) + 1
        self.n = n
        pairs, axis = np.flatnonzero(upper), np.flatnonzero(on_axis)
        # Each basis vector as (its leading unknown, its partner or -1, the partner's coefficient):
        # the leading unknown is where its row is read, the coefficient the sign of R times ±1.
        lead_s = np.concatenate([2 * pairs, 2 * pairs + 1, 2 * axis, [n - 1]])
        lead_a = np.concatenate([2 * pairs, 2 * pairs + 1, 2 * axis + 1])
        partner = np.concatenate([2 * sigma[pairs], 2 * sigma[pairs] + 1])
        sign = np.concatenate([np.ones(len(pairs)), -np.ones(len(pairs))])  # s_c of R
        self.basis_s = self._basis(lead_s, partner, sign, n)
        self.basis_a = self._basis(lead_a, partner, -sign, n)
        self._columns_s = (lead_s, partner, sign)
        self._columns_a = (lead_a, partner, -sign)
        # Rows of the assembled block (2 per row point, then the pressure row) that lead each basis.
        position = np.full(n, -1)
        position[(2 * self.row_points[:, None] + np.arange(2)).ravel()] = np.arange(2 * len(self.row_points))
        position[n - 1] = 2 * len(self.row_points)
        self.lead_rows_s, self.lead_rows_a = position[lead_s], position[lead_a]

    @staticmethod
    def _basis(lead: np.ndarray, partner: np.ndarray, coefficient: np.ndarray, n: int) -> sp.csr_matrix:
        """``Q``, shape ``(n, len(lead))``: ``(e_lead + coefficient e_partner)/√2`` for the first
        ``len(partner)`` columns, ``e_lead`` for the rest."""
        paired = len(partner)
        c = 1.0 / math.sqrt(2.0)
        rows = np.concatenate([lead[:paired], partner, lead[paired:]])
        cols = np.concatenate([np.arange(paired), np.arange(paired), np.arange(paired, len(lead))])
        values = np.concatenate([np.full(paired, c), c * coefficient, np.ones(len(lead) - paired)])
        return sp.csr_matrix((values, (rows, cols)), shape=(n, len(lead)))

    @staticmethod
    def _times_basis(M: np.ndarray, columns: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
        """``M Q`` for the basis ``columns`` (:meth:`_basis`' arguments): two column gathers, as
        ``Q`` has at most two entries a column (scipy's sparse product first copied ``M``)."""
        lead, partner, coefficient = columns
        c = 1.0 / math.sqrt(2.0)
        out = np.take(M, lead, axis=1)
        out[:, :len(partner)] += np.take(M, partner, axis=1) * coefficient
        out[:, :len(partner)] *= c
        return out

    def factor(self, rows: np.ndarray) -> "MirrorFactor":
        """The factor from the system's rows of :attr:`row_points` (two each, in order) and the
        pressure condition's row last, shape ``(2 len(row_points) + 1, n)``."""
        return MirrorFactor(self, rows)


class MirrorFactor:
    """``A`` factorised as its symmetric and antisymmetric halves (module doc).

    Parameters
    ----------
    symmetry : MirrorSymmetry
    rows : ndarray, shape (2 len(symmetry.row_points) + 1, n)
        The system's rows that :meth:`MirrorSymmetry.factor` names.
    """

    def __init__(self, symmetry: MirrorSymmetry, rows: np.ndarray) -> None:
        start = time.perf_counter()
        self.n = symmetry.n
        self._Q = (symmetry.basis_s, symmetry.basis_a)
        self._QT = tuple(Q.T.tocsr() for Q in self._Q)
        self._lu = []
        for columns, lead in ((symmetry._columns_s, symmetry.lead_rows_s),
                              (symmetry._columns_a, symmetry.lead_rows_a)):
            # B = D A[r, :] Q, the columns first: the row gather then copies the smaller matrix.
            # D is √2 on a mirror pair's rows (the first len(partner) basis vectors), 1 on the axis.
            block = np.take(symmetry._times_basis(rows, columns), lead, axis=0)
            block[:len(columns[1])] *= math.sqrt(2.0)
            self._lu.append(scipy.linalg.lu_factor(block, overwrite_a=True, check_finite=False))
        self._single = None
        self.factorisation_s = time.perf_counter() - start

    def _halves(self, single: bool) -> list:
        if not single:
            return self._lu
        if self._single is None:
            self._single = [(lu.astype(np.float32), piv) for lu, piv in self._lu]
        return self._single

    def solve(self, b: np.ndarray, trans: bool = False, single: bool = False) -> np.ndarray:
        """``A^{-1} b`` (``A^{-T} b`` with ``trans``) as ``Σ Q B^{-1} Qᵀ b`` over the two halves;
        with ``single``, in single precision with the factors rounded to it (a float32 result)."""
        out = None
        for Q, QT, lu in zip(self._Q, self._QT, self._halves(single)):
            half = QT @ b
            half = scipy.linalg.lu_solve(lu, half.astype(np.float32) if single else half, trans=int(trans),
                                         check_finite=False)
            part = Q @ half
            out = part if out is None else out + part
        return out.astype(np.float32) if single else out

    def columns(self, rows: np.ndarray) -> np.ndarray:
        """``A^{-1}[:, rows]``, shape ``(n, len(rows))``, with one solve per half for each pair of
        mirror unknowns among ``rows`` (module doc)."""
        rows = np.asarray(rows)
        out = None
        for Q, lu in zip(self._Q, self._lu):
            # Row i of Q has at most one entry: e_i's coordinate in this half, at one basis vector
            # (none for an axis point's component of the other half: coefficient 0).
            of_rows = Q[rows].tocsr()
            has = np.diff(of_rows.indptr) > 0
            basis = np.zeros(len(rows), dtype=np.intp)
            coefficient = np.zeros(len(rows))
            basis[has], coefficient[has] = of_rows.indices, of_rows.data
            used, where = np.unique(basis, return_inverse=True)
            unit = np.zeros((lu[0].shape[0], len(used)))
            unit[used, np.arange(len(used))] = 1.0
            part = np.take(Q @ scipy.linalg.lu_solve(lu, unit, check_finite=False), where, axis=1)
            part *= coefficient
            if out is None:
                out = part
            else:
                out += part
        return out
