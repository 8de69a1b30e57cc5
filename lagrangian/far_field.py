r"""The channel's far walls, compressed: once for the cell's corridor, then again around the cell.

Two levels of one construction (:class:`FarFieldExchange`), the second in two forms:

* **The corridor** (:meth:`FarFieldExchange.of_channel`, attached by
  :meth:`lagrangian.stokeslets.ChannelStokeslets.compress_far_field`): the
  channel's points far from the box the cell moves in are eliminated once,
  with one solve of the whole wall system, and a right-hand side of the cell
  then costs sums over the near and skeleton points and a product with one
  matrix ``T``.  The leak's flow uses it, and the right-hand sides where no
  tile holds the cell.
* **The window** (:meth:`FarFieldExchange.window`): the same elimination
  again, inside the corridor's reduced system, for a box around the cell
  where it is now.  The corridor's entries (its near points' components and
  its skeleton) far from the window are eliminated the way the far points
  were, with ``T`` in place of the whole system's inverse, so a window costs
  products with ``T`` and no solve.  The flow Jacobian
  (:meth:`lagrangian.stokeslets.ChannelStokeslets.flow_jacobian_parts`) goes
  through it: its dense products run over the reduced entries (the
  corridor's 3,577 on the converged ladder's finest walls), and a window
  leaves a few hundred of them (``pvcell bench --only cell-jacobian-resolved``
  times one Jacobian; ``docs/benchmarks.md`` has the comparison).

A window is valid for any sources inside its box: its caller keeps it while
they stay there (:class:`lagrangian.cell.CellModel`, one run's own, so that a
run's numbers do not depend on the runs before it on the same walls) and asks
for a new one, around where they are then, when one leaves it.  Where a
window is made depends on the run's history, so the window is the
Jacobian's only: the Jacobian serves Newton's iteration, whose converged step
is the right-hand side's whatever the Jacobian's last digits.

* **The tiles** (:meth:`FarFieldExchange.tile`): windows of fixed boxes, a
  tile's length along the channel and the corridor's height across it,
  starting every quarter of that length.  The right-hand side goes through
  the tile that holds the cell, the one starting last before its rear,
  which depends on the state alone; a tile's matrices depend on its box
  alone, and it is built once for every run on the same walls.  So a run's
  numbers stay its own, and the right-hand side is a function of the state
  exact to the decomposition's tolerance: it jumps by about that where the
  cell passes from one tile to the next (the tests hold a tile's exchange
  within 1e-8 of the corridor's), which an integrator at a relative
  tolerance of 1e-3 or 1e-4 does not see.  On the
  paper's walls a 28 µm tile keeps 330-540 of the corridor's 1,156 entries,
  and a right-hand side's exchange costs about half the corridor's
  (``pvcell bench --only cell-rhs --only cell-rhs-untiled``).  The flow
  Jacobian goes through the tile too where a window of its own does not pay
  (:data:`WINDOW_MIN_FLOP`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

#: ``(targets, sources, epsilon) -> matrix``: the channel's regularized kernel as a matrix
#: (:meth:`lagrangian.stokeslets.ChannelStokeslets.kernel_matrix`), so that this module needs
#: nothing of the channel's but what it is given.
KernelMatrix = Callable[[np.ndarray, np.ndarray, "float | np.ndarray"], np.ndarray]

#: Seed of the randomized interpolative decompositions: the same skeleton in every process.
DECOMPOSITION_SEED = 20_240_229
#: The decomposition's first sketch, in rows, and how far its size must exceed the rank found
#: (:func:`_skeleton`): a Gaussian sketch ``p`` rows past the rank holds the span to within a small
#: factor of the next singular value with probability at least ``1 - 6 p^-p`` (Halko, Martinsson &
#: Tropp, Sec. 10.3), 1 - 3e-19 at 16.  The windows' ranks, about a hundred, fit the first sketch.
SKETCH_ROWS, OVERSAMPLING = 128, 16

#: A corridor entry is far from a window when at least this far from its box (µm).  On the converged
#: ladder's finest cell at its start, with the scene's 2 µm pad, it leaves 432 near entries and a
#: skeleton of 114 of the corridor's 3,577 (``docs/benchmarks.md``, the converged transit).  Half the
#: corridor's own 8 µm, chosen and not tuned: a shorter distance leaves fewer near entries and a
#: larger skeleton.
WINDOW_DISTANCE = 4.0
#: A window is made only for a Jacobian whose dense products through the corridor, about
#: ``2 rows m²`` flop for ``rows`` gathered rows and the corridor's ``m`` entries, reach this
#: (:meth:`FarFieldExchange.window_pays`).  A window's build (the decomposition of its far
#: entries' rows and two products with ``T``, 0.5-0.6 s on the finest walls) pays for itself in
#: one Jacobian of the converged ladder's finest cell (2 × 822 × 3,577² = 21 GFLOP; its transit
#: 1.6 times as fast), but not over the few Jacobians it serves on the paper's cell
#: (2 × 132 × 1,155² = 0.35 GFLOP: its transit took a tenth longer with windows).
WINDOW_MIN_FLOP = 2e9
#: A tile (:meth:`FarFieldExchange.tile`) starts every ``1/TILES_PER_WIDTH`` of its width, so that any
#: cell up to three quarters of a tile long lies inside one.
TILES_PER_WIDTH = 4


def corridor_gap(points: np.ndarray, corridor: tuple[float, float, float, float]) -> np.ndarray:
    """Distance from each point to the box ``corridor = (x0, x1, y0, y1)`` (0 inside)."""
    x0, x1, y0, y1 = corridor
    return np.hypot(np.maximum(np.maximum(x0 - points[:, 0], points[:, 0] - x1), 0.0),
                    np.maximum(np.maximum(y0 - points[:, 1], points[:, 1] - y1), 0.0))


def _box_samples(corridor: tuple[float, float, float, float], distance: float) -> np.ndarray:
    """The box sampled: a grid inside, ``distance/2`` apart, and a line ten times finer on its
    boundary, nearest the far points."""
    x0, x1, y0, y1 = corridor
    step = 0.5 * distance
    gx = np.linspace(x0, x1, max(2, math.ceil((x1 - x0) / step) + 1))
    gy = np.linspace(y0, y1, max(2, math.ceil((y1 - y0) / step) + 1))
    grid = np.stack(np.meshgrid(gx, gy), axis=-1).reshape(-1, 2)
    fine = 0.1 * distance
    edges = []
    for a, b in (((x0, y0), (x1, y0)), ((x1, y0), (x1, y1)), ((x1, y1), (x0, y1)), ((x0, y1), (x0, y0))):
        n = max(2, math.ceil(math.dist(a, b) / fine) + 1)
        edges.append(np.linspace(a, b, n))
    return np.concatenate([grid] + edges)


def _rows_seen_from(kernel: KernelMatrix, points: np.ndarray, epsilons: np.ndarray, entries: np.ndarray,
                    samples: np.ndarray, force_epsilon: float, shared: bool) -> np.ndarray:
    """The kernel's rows of the ``entries`` (``2 p + c``: component ``c`` of point ``p``) seen from
    ``samples``: the samples' forces' flow there and, unless one ε serves both, the transpose of
    their flow at the samples (the entries' own ε), side by side."""
    used, inverse = np.unique(entries // 2, return_inverse=True)
    rows = 2 * inverse + entries % 2
    seen = kernel(points[used], samples, force_epsilon)[rows]
    if shared:
        return seen
    back = kernel(samples, points[used], epsilons[used]).T[rows]
    return np.hstack([seen, back])


def _skeleton(rows: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    r"""``(skeleton, interpolation)`` with ``rows ≈ interpolation @ rows[skeleton]`` to a relative
    ``tolerance``: a randomized interpolative decomposition (Martinsson, Rokhlin & Tygert, Appl.
    Comput. Harmon. Anal. 30, 2011; Halko, Martinsson & Tropp, SIAM Rev. 53, 2011, Sec. 5.2).

    The rows' span is sketched from the other side, ``Y = G rowsᵀ`` with a seeded Gaussian ``G``
    of ``l`` rows.  The sketch's singular values give the rank ``k`` (those above ``tolerance``
    times the largest), and ``l`` doubles from :data:`SKETCH_ROWS` until it exceeds ``k`` by
    :data:`OVERSAMPLING` ``p``.  Then LAPACK's column-pivoted QR of the first ``1.25 k + p`` rows of ``Y``
    (``Y Π = Q R``) picks the skeleton, its pivots with ``|R_jj| > tolerance |R_00|``, and the other
    rows are ``(R_11^{-1} R_12)ᵀ`` of them.  The pivoted QR is most of the cost (it runs at
    matrix-vector speed), so it runs once, on as many of the sketch's rows as the rank asks for.  scipy's
    ``interpolative.interp_decomp`` does the same in its randomized mode with a sketch it sizes by
    trial: on the converged ladder's finest cell's windows, whose decompositions a transit makes about a
    dozen times, it took about twice as long at the same rank and error (``pvcell bench --only
    far-field-window-decomposition-scipy --only far-field-window-decomposition``), and about as long
    on the corridor's, of three times the rank, made once per set of walls.  The seed
    makes the skeleton the same in every process (the unseeded one moved the transit time by 1e-3
    relative from run to run).
    """
    import scipy.linalg

    n, m = rows.shape
    most = min(n, m)
    gauss = np.random.default_rng(DECOMPOSITION_SEED).standard_normal((most, m))  # the same bits whatever l is
    l = min(SKETCH_ROWS, most)
    sketch = gauss[:l] @ rows.T
    while True:
        singular = scipy.linalg.svdvals(scipy.linalg.qr(sketch.T, mode="r", check_finite=False)[0][:l],
                                        check_finite=False)
        rank = int(np.count_nonzero(singular > tolerance * singular[0])) if singular[0] > 0.0 else 0
        if rank + OVERSAMPLING <= l or l == most:
            break
        sketch = np.vstack([sketch, gauss[l:min(2 * l, most)] @ rows.T])
        l = len(sketch)
    # The pivots' diagonal falls more slowly than the singular values: a fifth more rank on the
    # finest corridor (352 against 309 at 1e-10), a few per cent on its windows.
    used = min(l, rank + rank // 4 + OVERSAMPLING)
    while True:
        R, pivots = scipy.linalg.qr(sketch[:used], mode="r", pivoting=True, check_finite=False)
        diagonal = np.abs(np.diag(R))
        k = int(np.count_nonzero(diagonal > tolerance * diagonal[0])) if diagonal[0] > 0.0 else 0
        if k + OVERSAMPLING <= used or used == l:
            break
        used = l  # the pivots found more rank than the singular values: the whole sketch
    interpolation = np.empty((n, k))
    interpolation[pivots[:k]] = np.eye(k)
    interpolation[pivots[k:]] = scipy.linalg.solve_triangular(R[:k, :k], R[:k, k:], check_finite=False).T
    return pivots[:k], interpolation


def scipy_skeleton(rows: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_skeleton` by scipy's randomized ``interpolative.interp_decomp``, seeded alike: the
    design before, kept for the bench's baseline row (``far-field-window-decomposition-scipy``)."""
    import scipy.linalg.interpolative as sli

    k, idx, proj = sli.interp_decomp(np.asfortranarray(rows.T), tolerance,
                                     rng=np.random.default_rng(DECOMPOSITION_SEED))
    return idx[:k], sli.reconstruct_interp_matrix(idx, proj).T


def _reduced_matrix(Z: np.ndarray, near: np.ndarray, far: np.ndarray, interpolation: np.ndarray) -> np.ndarray:
    """``T = Vᵀ Z``: the near outputs as they are, the far ones through the interpolation's
    transpose, the amplitude ``u_max`` last."""
    T = np.empty((len(near) + interpolation.shape[1] + 1, Z.shape[1]))
    T[:len(near)] = Z[near]
    T[len(near):-1] = interpolation.T @ Z[far]
    T[-1] = Z[-1]
    return np.ascontiguousarray(T)


class FarFieldExchange:
    r"""The channel's response at forces inside a corridor, with the far points compressed.

    The exchange of :meth:`lagrangian.stokeslets.ChannelStokeslets.velocity_at_forces`
    is, for forces ``F`` at points ``X``,

    .. math:: U = K(X, P)\,A^{-1} b + K(X, X) F, \qquad
              b = \begin{pmatrix} -K(P, X) F \\ \Delta P - S\Pi(X) F \end{pmatrix},

    with ``A`` the system of Eq. 65 and ``P`` all its points.  Split ``P``
    into near points and **far** points, those at least a distance ``D``
    from a corridor ``Ω`` that holds every ``X``.  Seen from the far points,
    every force in ``Ω`` makes a field that is smooth on the scale ``D``: the
    rows of ``K(P_far, Y)`` for all ``Y ∈ Ω`` span a space of small dimension
    ``k``, and an interpolative decomposition (Cheng, Gimbutas, Martinsson &
    Rokhlin, SIAM J. Sci. Comput. 26, 2005; randomized: :func:`_skeleton`)
    picks ``k`` skeleton rows with ``K(P_far, Y) ≈ I K(Q, Y)`` to a relative
    ``tolerance``.  The kernel is even in the offset with symmetric 2x2
    blocks, so the far points' flow back at ``X`` is the transpose,
    ``K(X, P_far) z_far ≈ K(X, Q) I^T z_far`` (the decomposition is of the
    rows for both blob sizes, the cell's and the walls', stacked).  With
    ``W`` the map from ``(b_near, b_Q, ΔP - SΠF)`` to ``b`` and ``V^T`` the
    map from ``z`` to ``(z_near, I^T z_far, u_max)``, the matrix

    .. math:: T = V^T A^{-1} W

    is computed once (one multi-right-hand-side solve), and then every
    right-hand side costs the Stokeslet sums at the near and skeleton
    points only and one product with ``T``, of order
    ``(2 n_near + k)^2`` instead of ``(2 n)^2``; the mobility likewise.
    This is the far walls' Schur complement, eliminated once, with their
    coupling to the corridor written in its low-rank form.

    A **window** (:meth:`window`) repeats the construction inside this one:
    its entries (the components of :attr:`points` that :attr:`take` picks)
    play the part of the channel's unknowns and ``T`` that of ``A^{-1}``, so
    that ``T_w = V_w^T T W_w`` needs two products and no solve (module doc).

    ``Ω`` is sampled by a grid (the interior) and a finer line of points (its
    boundary, nearest the far points); the tests hold the exchange to the
    exact one to ``1e-8`` of the velocity's size, and a set of forces outside
    ``Ω`` falls back to the exact exchange.

    Attributes
    ----------
    corridor : tuple of float
        ``(x0, x1, y0, y1)``: the box ``Ω``.
    points, epsilons : ndarray
        The points the sums run over (the near ones, then the skeleton's) and their ε.
    take : ndarray of int
        The reduced system's entries among the sums' outputs (two per point, raveled).
    T : ndarray
        The reduced system's matrix, the amplitude ``u_max`` its last row and ``ΔP`` its last column.
    n_near, rank, n_far : int
        Near points (entries, for a window), skeleton rows and far points (entries).
    setup_s : float
        Seconds it took to build.
    """

    def __init__(self, corridor: tuple[float, float, float, float], points: np.ndarray, epsilons: np.ndarray,
                 take: np.ndarray, T: np.ndarray, counts: tuple[int, int, int],
                 kernel: tuple[KernelMatrix, float, bool],
                 tolerance: float, setup_s: float) -> None:
        self.corridor = tuple(float(c) for c in corridor)
        self.points, self.epsilons = np.ascontiguousarray(points), np.ascontiguousarray(epsilons)
        self.take, self.T = take.astype(np.intp), T
        self.n_near, self.rank, self.n_far = counts
        self._kernel, self.tolerance, self.setup_s = kernel, float(tolerance), setup_s
        self._tiles: dict[tuple[float, int], FarFieldExchange] = {}

    @classmethod
    def of_channel(cls, channel: "ChannelStokeslets", corridor: tuple[float, float, float, float],
                   distance: float, tolerance: float) -> "FarFieldExchange":
        """The corridor's exchange: the far points of ``channel`` at least ``distance`` from
        ``corridor`` eliminated with one solve of its whole system (class doc)."""
        start = time.perf_counter()
        P = channel.points
        gap = corridor_gap(P, corridor)
        far, near = np.flatnonzero(gap >= distance), np.flatnonzero(gap < distance)
        near_rows = (2 * near[:, None] + np.arange(2)).ravel()
        far_rows = (2 * far[:, None] + np.arange(2)).ravel()
        # The far rows seen from Ω, for both blob sizes: the cell's forces' flow at the far
        # points and (transposed, by symmetry) the far points' flow at the cell.
        kernel = (channel.kernel_matrix, channel.force_epsilon, channel._shared)
        rows = _rows_seen_from(channel.kernel_matrix, P, channel.epsilons, far_rows, _box_samples(corridor, distance),
                               channel.force_epsilon, channel._shared)
        skeleton, interpolation = _skeleton(rows, tolerance)
        # Z = A⁻¹ W: W is the identity on the near rows (their columns of A⁻¹, which the mirror
        # factor takes a pair at a time: lagrangian.mirror), the interpolation on the far ones, and
        # 1 on the pressure condition.
        m = len(near_rows) + len(skeleton) + 1
        Z = np.empty((channel.n_unknowns, m))
        Z[:, :len(near_rows)] = channel._factor.columns(near_rows)
        W = np.zeros((channel.n_unknowns, len(skeleton) + 1))
        W[far_rows, :-1] = interpolation
        W[-1, -1] = 1.0
        Z[:, len(near_rows):] = channel._factor.solve(W)
        T = _reduced_matrix(Z, near_rows, far_rows, interpolation)
        # The points the sums run over: the near ones and the skeleton rows' points.
        skeleton_points = np.unique(far[skeleton // 2])
        position = {int(p): len(near) + j for j, p in enumerate(skeleton_points)}
        take = np.concatenate([np.arange(2 * len(near)),
                               [2 * position[int(far[r // 2])] + r % 2 for r in skeleton]])
        return cls(corridor, np.concatenate([P[near], P[skeleton_points]]),
                   np.concatenate([channel.epsilons[near], channel.epsilons[skeleton_points]]), take, T,
                   (len(near), len(skeleton), len(far)), kernel, tolerance, time.perf_counter() - start)

    def covers(self, X: np.ndarray) -> bool:
        """Whether every point of ``X`` lies in the corridor."""
        x0, x1, y0, y1 = self.corridor
        return bool(np.all((X[:, 0] >= x0) & (X[:, 0] <= x1) & (X[:, 1] >= y0) & (X[:, 1] <= y1)))

    def window_pays(self, rows: int) -> bool:
        """Whether a window is worth its build for a Jacobian of ``rows`` gathered rows
        (:data:`WINDOW_MIN_FLOP`)."""
        return 2.0 * rows * len(self.take) ** 2 >= WINDOW_MIN_FLOP

    def tile(self, X: np.ndarray, width: float) -> "FarFieldExchange | None":
        """The window of the tile that holds ``X``: the box ``[a_k, a_k + width]`` (within the
        corridor) across the corridor's height, its entries at least :data:`WINDOW_DISTANCE` from
        it eliminated (:meth:`window`'s construction), with ``a_k = x0 + k width /``
        :data:`TILES_PER_WIDTH` and ``k`` the last start at or before ``X``'s left end; ``None``
        if ``X`` is outside the corridor or reaches past that tile's end.

        A tile is built on its first use and kept with this exchange, for every run on these
        walls (the scene shares the channel, :func:`comparisons.scenes.channel_flow.shared_stokeslets`).
        Which tile serves ``X`` depends on ``X`` alone, and a tile's matrices on its box alone
        (the decomposition is seeded), so a run's numbers do not depend on the runs before it,
        as a window built around the cell where it is would make them (module doc): that is
        why the right-hand side can go through a tile and not through such a window.
        """
        if not self.covers(X):
            return None
        x0, x1, y0, y1 = self.corridor
        k = int((float(X[:, 0].min()) - x0) // (width / TILES_PER_WIDTH))
        start = x0 + k * (width / TILES_PER_WIDTH)
        end = min(start + width, x1)
        if float(X[:, 0].max()) > end:
            return None
        key = (float(width), k)
        if key not in self._tiles:
            self._tiles[key] = self._nested((start, end, y0, y1), WINDOW_DISTANCE)
        return self._tiles[key]

    def window(self, X: np.ndarray, pad: float) -> "FarFieldExchange":
        """The exchange of the box around ``X`` widened by ``pad`` on every side (within the
        corridor), its entries at least :data:`WINDOW_DISTANCE` from the box eliminated (module
        doc); this one itself where no entry is that far.  ``X`` must lie in the corridor."""
        return self._nested(self.window_box(X, pad), WINDOW_DISTANCE)

    def far_rows(self, box: tuple[float, float, float, float], distance: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(near, far, rows)``: this exchange's entries nearer ``box`` than ``distance`` and the
        others, and the kernel's rows of the far ones seen from the box (what a window decomposes)."""
        entries = np.arange(len(self.take))
        gap = corridor_gap(self.points[self.take // 2], box)
        far, near = entries[gap >= distance], entries[gap < distance]
        if not len(far):
            return near, far, np.empty((0, 0))
        kernel, force_epsilon, shared = self._kernel
        return near, far, _rows_seen_from(kernel, self.points, self.epsilons, self.take[far],
                                          _box_samples(box, distance), force_epsilon, shared)

    def window_box(self, X: np.ndarray, pad: float) -> tuple[float, float, float, float]:
        """The box around ``X`` widened by ``pad`` on every side, within the corridor."""
        lo, hi = X.min(axis=0) - pad, X.max(axis=0) + pad
        x0, x1, y0, y1 = self.corridor
        return max(x0, lo[0]), min(x1, hi[0]), max(y0, lo[1]), min(y1, hi[1])

    def _nested(self, box: tuple[float, float, float, float], distance: float) -> "FarFieldExchange":
        """This exchange with its entries at least ``distance`` from ``box`` eliminated: ``T``
        stands for the whole system's inverse (class doc)."""
        start = time.perf_counter()
        near, far, rows = self.far_rows(box, distance)
        if not len(far):
            return self
        skeleton, interpolation = _skeleton(rows, self.tolerance)
        # Z = T W_w, column block by column block: W_w is the identity on the near entries, the
        # interpolation on the far ones and 1 on the pressure drop.  (np.take gathers the columns
        # of the C-ordered T about four times faster than fancy indexing does.)
        Z = np.empty((len(self.T), len(near) + len(skeleton) + 1))
        Z[:, :len(near)] = np.take(self.T, near, axis=1)
        Z[:, len(near):-1] = np.take(self.T, far, axis=1) @ interpolation
        Z[:, -1] = self.T[:, -1]
        T = _reduced_matrix(Z, near, far, interpolation)
        used = self.take[np.concatenate([near, far[skeleton]])]  # the kept entries among the sums' outputs
        points, inverse = np.unique(used // 2, return_inverse=True)
        return FarFieldExchange(box, self.points[points], self.epsilons[points], 2 * inverse + used % 2, T,
                                (len(near), len(skeleton), len(far)), self._kernel, self.tolerance,
                                time.perf_counter() - start)
