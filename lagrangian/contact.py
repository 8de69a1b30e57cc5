r"""How the membrane touches the channel's walls: the paper's Eq. 60, or a barrier that cannot be crossed.

A contact strategy (:data:`CONTACTS`, the ``channel`` scene's ``contact``
parameter) gives the force the walls put on the membrane, its derivative for
the implicit schemes, and, for the barrier, the set of states the force is
defined on.  Both evaluate the membrane at ``q`` points per segment,
``p_{j,k} = (1 - t_k) B_j + t_k B_{j+1}`` with ``t_k = k/q`` (``k = 0`` the
node itself: :class:`SegmentPoints`), the points where the ``segments``
membrane puts its forces (:mod:`lagrangian.spreading`), so that a measure of
contact sees the segments and not only the nodes (:func:`penetration`).

``paper``: Eq. 60 at the nodes
------------------------------
:math:`\mathbf f = k_{rep}(\delta_w - d)\,\hat{\mathbf m}` within ``δ_w`` of a
wall, at the membrane's nodes, each with its reference length
(:mod:`lagrangian.walls` has the reading of the paper's units and
direction).  Measured on Table 1's cell, its three properties are what
stops a cell pressed into the entrance:

* a ceiling: the force per unit length is at most ``k_rep δ_w`` = 19 000 ×
  0.05 = 950 Pa, so a contact load above that presses the membrane through;
* a kink: its derivative jumps from 0 to ``k_rep`` at ``d = δ_w``;
* the nodes only: a chord of the paper's 2 µm spacing cuts a 2 µm corner by
  0.29 µm, six ``δ_w``, between two nodes that both stay in the fluid.

``barrier``: the log-barrier of Incremental Potential Contact
-------------------------------------------------------------
The walls store an energy per unit reference length of membrane
(Li et al., ACM Trans. Graph. 39(4), 2020, Eq. 6, with the activation
distance ``d̂ = δ_w``)

.. math:: \phi(d) = \kappa\,b(d), \qquad
          b(d) = -(d - \hat d)^2 \ln\frac{d}{\hat d} \quad (0 < d < \hat d),
          \qquad b = 0 \quad (d \ge \hat d),

integrated along the membrane by the trapezoidal rule on the points above,
:math:`E = \sum_{j,k} w_{jk}\,\phi(d(\mathbf p_{jk}))` with the weights of the
reference lengths (``w = ds_j/q``, and ``(ds_{j-1} + ds_j)/(2q)`` at a node),
which stay fixed as the membrane moves, as Eq. 60's do.  Its derivatives:

.. math:: b' = -2(d - \hat d)\ln\frac d{\hat d} - \frac{(d - \hat d)^2}{d}, \qquad
          b'' = -2\ln\frac d{\hat d} - \frac{4(d - \hat d)}{d} + \frac{(d - \hat d)^2}{d^2},

both zero at ``d = d̂`` (``b`` is C², where Eq. 60 is C⁰: no kink for a
Jacobian to miss), and ``b' ≈ -d̂²/d`` as ``d → 0``: the force grows without
bound, so no load presses the membrane through, where a load ``p`` (Pa)
holds it at ``d ≈ κ d̂²/p``.  The force on the fluid at each point is

.. math:: \mathbf f_{jk} = -w_{jk}\,\phi'(d)\,\hat{\mathbf m}, \qquad
          -\frac{\partial\mathbf f_{jk}}{\partial\mathbf p_{jk}}
          = w_{jk}\big[\phi''(d)\,\hat{\mathbf m}\hat{\mathbf m}^T + \phi'(d)\,\nabla^2 d\big],

with ``m̂`` the unit vector from the nearest wall point and
:math:`\nabla^2 d = (I - \hat{\mathbf m}\hat{\mathbf m}^T)/d` where that point is
a wall vertex, 0 on a flat stretch (:func:`barrier_forces`; the tests check
both against finite differences of the energy).  The point forces are
collected at the membrane's nodes with the hat weights (the energy's exact
nodal gradient) and go to the fluid with the nodes' other forces, through
the membrane strategy's spreading, whose transpose gathers the nodes'
velocities: the barrier then acts through the same symmetric positive
mobility as the nodes move by, so that (the closure's projection aside)
its energy grows only by the drive's finite work, and no gap closes.  Put
on the fluid at the points themselves, the barrier let a node of the default transit creep through the narrow section's flat wall at
t = 0.57 s: the force's own flow pointed out of the wall, the node's
gathered velocity (cubic weights, negative two segments away) into it.
Their exact derivative goes into the Jacobian
(:meth:`lagrangian.cell.CellModel.jacobian`).

``κ`` is matched to Eq. 60 at half its range: ``κ |b'(δ_w/2)| = k_rep δ_w/2``,
so ``κ = k_rep/(1 + 2 ln 2)`` (0.419 ``k_rep``).  With Table 1's values the
barrier holds a load of 950 Pa, Eq. 60's ceiling, at ``d = 0.019`` µm and
ten times that at 0.002 µm.

The walls' corners
    A rounded corner is a polyline of short wall edges, and a sharp one a
    single vertex: either can pass between two membrane points while both
    stay in the fluid (a first trial without the term below failed in the
    first second of the 40 Pa run, with a corner-arc vertex 0.002 µm inside
    the membrane polygon).  Each wall vertex that points into the fluid
    (:meth:`comparisons.geometry.ChannelGeometry.protruding_vertices`) carries
    the same barrier against its nearest membrane segment, with the exact
    point-to-segment distance (:func:`point_segment_distance`) and the weight
    of half its two wall edges, capped at the spacing of the points
    (:func:`corner_forces`); the force acts on the segment's two ends.

The admissible set
    The barrier is defined where every point is in the fluid (``d > 0`` on
    the channel's side) and no wall vertex is inside the membrane polygon
    (:func:`vertex_depth`): the two ways a wall can cross the membrane.  A
    step must also leave at least :data:`GAP_CLOSING` (a tenth) of the
    smallest gap it started from (or of ``δ_w``, if less): Incremental
    Potential Contact's conservative step, which never lets a step land at
    a gap far below the one it resolved.  The reason, measured on the 40 Pa
    poroelastic cell: the error control weighs positions at ``atol + rtol
    |x|``, about 0.01 µm, while a load of 40 Pa holds the membrane at gaps
    near 1e-3 µm; without this bound an accepted step put a wall corner
    1e-6 µm from a segment, where the barrier's stiffness is 1e12 times
    its value at ``d̂``, and the steps collapsed at t = 1.7 s.  ``bdf`` tests
    every predictor, Newton iterate and step's result against the set
    (:mod:`lagrangian.bdf`): a correction that would leave it is damped (the
    barrier's line search), a step whose predictor leaves it is halved, so
    a step that would cross a wall is rejected before it is taken; the
    embedded schemes reject an inadmissible trial state as they reject a
    non-finite one (:mod:`lagrangian.adaptive`).

``frictionless``: the barrier without its part along the membrane
-----------------------------------------------------------------
A frictionless wall pushes along its normal only, so along a membrane it
touches the tension is one: :math:`dT/ds = -\mathbf f\cdot\hat{\mathbf t} = 0`
where the membrane lies on the wall (:math:`\hat{\mathbf t}` its tangent).  The
barrier's nodal forces, the energy's exact gradient, are not normal to the
membrane at a node where it turns: the points of its two segments are
weighted by the hats and pushed along the walls' normals there, which differ
between the two segments wherever the contact starts or ends on a segment
(the corner's edge nodes, a segment leaving the wall).  Their part along the
membrane changes the tension across the node by as much, and a held body
carries the difference: the membrane-only body at the entrance holds a
third more drive than Laplace's law allows (``docs/channel-entrance.md``
measures it: 413 pN/µm on the rear meniscus, 428 on the front), on every
mesh.  It is an artefact of the discrete contact, and it is exactly what
decides a blocking pressure.

``frictionless`` keeps the barrier's points, weights, admissible set and
step filter, and removes that part at each node,

.. math:: \mathbf F_j = (I - \tau_j\tau_j^T)\,\mathbf F^b_j, \qquad
          \tau_j = \frac{\mathbf B_{j+1} - \mathbf B_{j-1}}{|\mathbf B_{j+1} - \mathbf B_{j-1}|},

with ``F^b`` the barrier's nodal forces and ``τ_j`` the node's central
tangent (:class:`FrictionlessBarrier`; its exact derivative, the projection's
turn with the tangent included, goes into the Jacobian).  Where the
membrane lies along a wall the barrier's push is already nearly normal to
it, so the projection changes it by the square of the angle between the two
normals; what it removes is the slide.  The force is no longer an energy's
gradient, so the argument above that its energy grows only by the drive's
work is lost; the admissible set and the step filter, which hold for any
force, still keep every accepted state off the walls.  The comparison of the
two on the membrane-only body's threshold, against its exact Laplace value
on a ladder of meshes, is the report's blocking-pressure section
(:mod:`comparisons.studies.blocking`).
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
import scipy.sparse as sp

from lagrangian.ring import following, preceding


__all__ = ["BARRIER_STIFFNESS_RATIO", "GAP_CLOSING", "GAP_RESOLUTION", "CONTACTS", "CONTACT_DOC", "BarrierContact",
           "FrictionlessBarrier", "PaperContact", "SegmentPoints", "node_tangents",
           "barrier", "barrier_forces", "corner_forces", "make_contact", "penetration", "point_segment_distance",
           "vertex_depth"]

GAP_RESOLUTION = 0.1
"""A membrane node within ``δ_w`` of a wall is resolved to this fraction of its gap: the cap on its error
scale (:meth:`lagrangian.cell.CellModel.gap_resolution`, module doc)."""

GAP_CLOSING = 0.1
"""The smallest fraction of its gap (or of ``δ_w``, if less) a step may leave: a step may close the
membrane's smallest gap to the walls at most tenfold (module doc, "The admissible set")."""

BARRIER_STIFFNESS_RATIO = 1.0 / (1.0 + 2.0 * math.log(2.0))
"""``κ / k_rep``: the barrier's force at ``d = δ_w/2`` equals Eq. 60's (module doc)."""

#: ``(distance, direction, curvature)`` of points to the nearest wall (:meth:`ChannelGeometry.wall_contact`).
WallContact = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def barrier(d: np.ndarray, d_hat: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """IPC's ``b(d)``, ``b'(d)`` and ``b''(d)`` (module doc): 0 from ``d_hat`` on, ``inf`` or NaN at ``d <= 0``."""
    d = np.asarray(d, dtype=float)
    active = d < d_hat
    b, b1, b2 = np.zeros_like(d), np.zeros_like(d), np.zeros_like(d)
    if active.any():
        x = d[active]
        with np.errstate(divide="ignore", invalid="ignore"):
            r, log = x - d_hat, np.log(x / d_hat)
            b[active] = -r * r * log
            b1[active] = -2.0 * r * log - r * r / x
            b2[active] = -2.0 * log - 4.0 * r / x + r * r / (x * x)
    return b, b1, b2


def equilibrium_gap(load: float, k_repulsive: float, delta_w: float) -> float:
    """The gap at which the barrier holds a membrane pressed on a flat wall by ``load`` (Pa).

    Per unit length the barrier pushes with :math:`\\kappa |b'(d)|`, which falls monotonically from
    infinity at ``d = 0`` to 0 at ``d = δ_w``; the gap is its root against ``load`` (Brent's method).
    Near ``δ_w``, :math:`|b'| \\approx 3(\\hat d - d)^2/\\hat d`, so a light load leaves a gap close
    to ``δ_w`` (the film by which :mod:`comparisons.menisci` offsets the walls); a heavy one
    :math:`\\kappa \\hat d^2/p`.
    """
    from scipy.optimize import brentq

    if not load > 0.0:
        raise ValueError(f"the load must be positive, got {load}")
    kappa = BARRIER_STIFFNESS_RATIO * k_repulsive

    def excess(d: float) -> float:
        return -kappa * float(barrier(np.array([d]), delta_w)[1][0]) - load

    return float(brentq(excess, delta_w * 1e-12, delta_w, xtol=1e-15 * delta_w, rtol=1e-14))


def barrier_forces(points: np.ndarray, weights: np.ndarray, kappa: float, d_hat: float, wall: WallContact,
                   stiffness: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """The barrier's force on the fluid at each point and its stiffness ``-∂f/∂p`` (module doc).

    Parameters
    ----------
    points : ndarray, shape (n, 2)
    weights : ndarray, shape (n,)
        Each point's share of the reference length (µm).
    kappa, d_hat : float
        ``κ`` (pN/µm³) and the activation distance (µm).
    wall : callable
        ``wall(points) -> (distance, direction, curvature)``.
    stiffness : bool
        Whether to form the stiffness blocks too (the Jacobian's call; the right-hand side's skips them).

    Returns
    -------
    forces : ndarray, shape (n, 2)
        pN/µm; zero beyond ``d_hat``.
    stiffness : ndarray, shape (n, 2, 2), or None
        Symmetric blocks (pN/µm per µm): ``∂f/∂p = -stiffness``; ``None`` unless asked for.
    """
    distance, direction, curvature = wall(points)
    _, b1, b2 = barrier(distance, d_hat)
    forces = -(kappa * weights * b1)[:, None] * direction
    if not stiffness:  # the right-hand side's call: the blocks are for the Jacobian only
        return forces, None
    outer = direction[:, :, None] * direction[:, None, :]
    flat = np.eye(2)[None] - outer
    stiffness = (kappa * weights)[:, None, None] * (b2[:, None, None] * outer
                                                     + (b1 * curvature)[:, None, None] * flat)
    return forces, stiffness


class SegmentPoints:
    """``q`` points per segment of a closed membrane of ``n`` nodes, ``p_{j,k} = (1 - k/q) B_j + (k/q) B_{j+1}``.

    Point ``j q + k`` lies on segment ``j``; ``k = 0`` is node ``j``.  :attr:`interpolation` is the
    constant matrix with ``points(B).ravel() = interpolation @ B.ravel()``.
    """

    def __init__(self, n: int, q: int) -> None:
        if q < 1:
            raise ValueError(f"a segment needs at least one point, got {q}")
        self.n, self.q = int(n), int(q)
        self.t = np.arange(self.q) / self.q
        segment = np.repeat(np.arange(self.n), self.q)
        t = np.tile(self.t, self.n)
        rows = np.repeat(np.arange(self.n * self.q), 2)
        cols = np.column_stack([segment, (segment + 1) % self.n]).ravel()
        values = np.column_stack([1.0 - t, t]).ravel()
        hats = sp.csr_matrix((values, (rows, cols)), shape=(self.n * self.q, self.n))
        hats.eliminate_zeros()
        self.hats = hats
        self.interpolation = sp.kron(hats, sp.identity(2), format="csr")

    def points(self, B: np.ndarray) -> np.ndarray:
        """The points on the membrane ``B`` (nodes counter-clockwise), shape ``(n q, 2)``."""
        e = following(B) - B
        return (B[:, None, :] + self.t[None, :, None] * e[:, None, :]).reshape(-1, 2)

    def to_nodes(self, forces: np.ndarray) -> np.ndarray:
        """Point forces collected at the nodes with the hat weights (their energy's nodal gradient)."""
        return np.asarray(self.hats.T @ forces)

    def weights(self, reference_lengths: np.ndarray) -> np.ndarray:
        """The trapezoidal weights of the points over the reference lengths (module doc)."""
        ds = np.asarray(reference_lengths, dtype=float)
        w = np.repeat(ds / self.q, self.q)
        w[:: self.q] = 0.5 * (ds + preceding(ds)) / self.q
        return w


class PaperContact:
    """``paper``: Eq. 60 at the membrane's nodes (module doc; the force in :mod:`lagrangian.walls`).

    Parameters
    ----------
    k_repulsive, delta_w : float
        Eq. 60's stiffness (pN/µm³) and range (µm).
    points : SegmentPoints
        Where :func:`penetration` measures the membrane (the force acts at the nodes).
    """

    name = "paper"

    def __init__(self, k_repulsive: float, delta_w: float, points: SegmentPoints) -> None:
        self.k_repulsive, self.delta_w, self.segment_points = float(k_repulsive), float(delta_w), points

    #: Eq. 60's stiffness at the nodes, for :func:`lagrangian.compiled.membrane_wall_forces`.
    @property
    def nodal_stiffness(self) -> float:
        return self.k_repulsive

    #: Whether the contact is a barrier with an admissible set (steps filtered, gaps resolved).
    has_admissible_set = False

    def point_forces(self, B: np.ndarray, wall: WallContact, stiffness: bool = False):
        """No force at the points: Eq. 60 acts at the nodes."""
        return None

    def nodal_forces(self, B: np.ndarray, point_forces: np.ndarray) -> np.ndarray:
        """The forces at the points collected at the membrane's nodes with the hat weights (their
        energy's exact nodal gradient), shape ``(n, 2)``."""
        return self.segment_points.to_nodes(point_forces)

    def nodal_derivative(self, B: np.ndarray, wall: WallContact) -> sp.csr_matrix:
        """``∂F/∂B`` of :meth:`nodal_forces` (pN/µm per µm), shape ``(2 n, 2 n)``: the points'
        stiffness through their interpolation, collected at the nodes."""
        return self._collected(self.point_forces(B, wall, stiffness=True)[1])

    def _collected(self, stiffness: sp.csr_matrix) -> sp.csr_matrix:
        """The points' stiffness ``-∂f/∂p`` as ``∂F/∂B`` of the hat-collected nodal forces."""
        points = self.segment_points
        to_nodes = sp.kron(points.hats.T, sp.identity(2), format="csr")
        return (to_nodes @ (-stiffness) @ points.interpolation).tocsr()

    def bind(self, wall: WallContact) -> None:
        """Nothing to bind: Eq. 60 needs no clearance."""

    def node_gaps(self, B: np.ndarray) -> None:
        """``None``: Eq. 60's steps are not resolved to the gap (its force is bounded)."""
        return None

    def admissible(self, B: np.ndarray, contains, wall_vertices: np.ndarray, B_from: np.ndarray | None = None
                   ) -> bool:
        """Every state: Eq. 60 is defined everywhere (a crossing is caught after the step)."""
        return True


class BarrierContact(PaperContact):
    """``barrier``: IPC's log-barrier along the segments and at the walls' corners (module doc).

    Parameters
    ----------
    k_repulsive, delta_w : float
        Table 1's ``k_rep`` (``κ = BARRIER_STIFFNESS_RATIO k_rep``) and ``δ_w`` (``d̂``).
    points : SegmentPoints
        The points the barrier acts at.
    reference_lengths : ndarray
        The membrane segments' reference lengths (the weights).
    corners : (ndarray, ndarray), optional
        The walls' vertices that point into the fluid and the wall length at each
        (:meth:`comparisons.geometry.ChannelGeometry.protruding_vertices`).
    """

    name = "barrier"
    has_admissible_set = True

    def __init__(self, k_repulsive: float, delta_w: float, points: SegmentPoints, reference_lengths: np.ndarray,
                 corners: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        super().__init__(k_repulsive, delta_w, points)
        self.kappa = BARRIER_STIFFNESS_RATIO * self.k_repulsive
        self.point_weights = points.weights(reference_lengths)
        spacing = float(np.max(reference_lengths)) / points.q
        vertices, share = corners if corners is not None else (np.zeros((0, 2)), np.zeros(0))
        self.corners = np.asarray(vertices, dtype=float).reshape(-1, 2)
        self.corner_weights = np.minimum(np.asarray(share, dtype=float), spacing)
        self._wall: WallContact | None = None
        self._start: tuple[np.ndarray, float] | None = None

    def bind(self, wall: WallContact) -> None:
        """The walls :meth:`clearance` and :meth:`node_gaps` measure against (the cell model binds its own)."""
        self._wall = wall

    @property
    def nodal_stiffness(self) -> float:
        return 0.0

    def point_forces(self, B: np.ndarray, wall: WallContact, stiffness: bool = False
                     ) -> tuple[np.ndarray, sp.csr_matrix | None]:
        """The barrier's forces at the points of the membrane ``B`` (the points against the walls,
        :func:`barrier_forces`, and the walls' corners against the segments between the points,
        :func:`corner_forces`) and, with ``stiffness``, their stiffness ``-∂f/∂p``, shape
        ``(2 n_points, 2 n_points)``."""
        P = self.segment_points.points(B)
        forces, blocks = barrier_forces(P, self.point_weights, self.kappa, self.delta_w, wall, stiffness)
        n = len(P)
        K = sp.bsr_matrix((blocks, np.arange(n), np.arange(n + 1)), shape=(2 * n, 2 * n)).tocsr() \
            if stiffness else None
        if len(self.corners):
            corner_f, corner_k = corner_forces(P, self.corners, self.corner_weights, self.kappa, self.delta_w,
                                               stiffness)
            forces = forces + corner_f
            if stiffness:
                K = K + corner_k
        return forces, K

    def energy(self, B: np.ndarray, wall: WallContact) -> float:
        """``E`` of the module doc (pN: energy per unit depth), for the tests."""
        P = self.segment_points.points(B)
        total = self.kappa * self.point_weights @ barrier(wall(P)[0], self.delta_w)[0]
        if len(self.corners):
            distance = _nearest_segments(P, self.corners, self.delta_w)[0]
            total += self.kappa * self.corner_weights @ barrier(distance, self.delta_w)[0]
        return float(total)

    def clearance(self, B: np.ndarray, contains, wall_vertices: np.ndarray) -> float:
        """The smallest gap between the membrane ``B`` and the walls (µm): the points' distances to the
        walls and the wall vertices' to the membrane; ``-inf`` when a point is outside the fluid or a
        wall vertex inside the membrane polygon (module doc)."""
        if self._wall is None:
            raise RuntimeError("the barrier measures its gaps against the walls it is bound to: call bind(wall) first")
        P = self.segment_points.points(B)
        if not np.all(contains(P)):
            return -math.inf
        depth = vertex_depth(B, wall_vertices, self.delta_w)
        if depth >= 0.0:
            return -math.inf
        return min(float(np.min(self._wall(P)[0])), -depth)

    def admissible(self, B: np.ndarray, contains, wall_vertices: np.ndarray, B_from: np.ndarray | None = None
                   ) -> bool:
        """Whether ``B`` is in the barrier's set, and, from the step's start ``B_from``, closes its
        smallest gap by at most :data:`GAP_CLOSING` (module doc)."""
        gap = self.clearance(B, contains, wall_vertices)
        if not gap > 0.0:
            return False
        if B_from is None:
            return True
        start = self._start_clearance(B_from, contains, wall_vertices)
        return gap >= GAP_CLOSING * min(start, self.delta_w)

    def node_gaps(self, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each node's smallest barrier distance (µm) over its two segments (their points to the walls
        and the walls' corners to them) and the unit normal of that distance, away from the wall,
        shape ``(n, 2)``: what :meth:`lagrangian.cell.CellModel.gap_resolution` reads."""
        n, q = self.segment_points.n, self.segment_points.q
        P = self.segment_points.points(B)
        distance, direction, _ = self._wall(P)
        rows = np.arange(n)
        nearest_point = distance.reshape(n, q).argmin(axis=1) + q * rows
        segment, normal = distance[nearest_point], direction[nearest_point]
        if len(self.corners):
            gap, nearest, u = _nearest_segments(P, self.corners, self.delta_w)
            owner = nearest // q
            a, e = P[nearest], following(P)[nearest] - P[nearest]
            away = a + u[:, None] * e - self.corners
            for c in np.argsort(-gap):  # the smallest gap of each segment is written last
                if gap[c] < segment[owner[c]]:
                    segment[owner[c]] = gap[c]
                    normal[owner[c]] = away[c] / max(gap[c], 1e-300)
        previous = preceding(rows)
        take_previous = segment[previous] < segment
        gaps = np.where(take_previous, segment[previous], segment)
        normals = np.where(take_previous[:, None], normal[previous], normal)
        return gaps, normals

    def _start_clearance(self, B_from: np.ndarray, contains, wall_vertices: np.ndarray) -> float:
        # One step tests many trial states from the same start.
        if self._start is None or not np.array_equal(self._start[0], B_from):
            self._start = (B_from.copy(), self.clearance(B_from, contains, wall_vertices))
        return self._start[1]


def node_tangents(B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each node's unit tangent along the closed membrane ``B``, the central difference
    ``τ_j = t_j / |t_j|`` with ``t_j = B_{j+1} - B_{j-1}``, and ``|t_j|``."""
    t = following(B) - preceding(B)
    length = np.hypot(t[:, 0], t[:, 1])
    return t / length[:, None], length


class FrictionlessBarrier(BarrierContact):
    r"""``frictionless``: the barrier's nodal forces without their part along the membrane (module doc).

    :math:`\mathbf F_j = (I - \tau_j\tau_j^T)\,\mathbf F^b_j`, ``F^b`` the barrier's nodal forces
    (:meth:`BarrierContact.nodal_forces`) and ``τ_j`` the node's tangent (:func:`node_tangents`).
    The points, the admissible set and the step filter are the barrier's.
    """

    name = "frictionless"

    def nodal_forces(self, B: np.ndarray, point_forces: np.ndarray) -> np.ndarray:
        raw = super().nodal_forces(B, point_forces)
        tau, _ = node_tangents(B)
        return raw - np.einsum("jk,jk->j", raw, tau)[:, None] * tau

    def nodal_derivative(self, B: np.ndarray, wall: WallContact) -> sp.csr_matrix:
        r"""``∂F/∂B``: with ``P = I - ττᵀ``, :math:`d\mathbf F = P\,d\mathbf F^b
        - [\tau\,\mathbf F^{bT} + (\mathbf F^b\cdot\tau) I]\,P\,d\mathbf t/|\mathbf t|`
        (:math:`d\tau = P\,d\mathbf t/|\mathbf t|`), ``dt = dB_{j+1} - dB_{j-1}``."""
        n = len(B)
        forces, stiffness = self.point_forces(B, wall, stiffness=True)
        raw, raw_derivative = super().nodal_forces(B, forces), self._collected(stiffness)
        tau, length = node_tangents(B)
        P = np.eye(2)[None] - tau[:, :, None] * tau[:, None, :]
        blocks = sp.bsr_matrix((P, np.arange(n), np.arange(n + 1)), shape=(2 * n, 2 * n))
        along = np.einsum("jk,jk->j", raw, tau)
        turn = -(tau[:, :, None] * raw[:, None, :] + along[:, None, None] * np.eye(2)[None]) @ P
        turn /= length[:, None, None]
        rows = np.arange(n)
        # dt_j = dB_{j+1} - dB_{j-1}: the block ``turn_j`` at column j+1, minus it at j-1.
        tangent_change = sp.bsr_matrix((np.stack([turn, -turn], axis=1).reshape(-1, 2, 2),
                                        np.column_stack([(rows + 1) % n, (rows - 1) % n]).ravel(),
                                        np.arange(0, 2 * n + 1, 2)), shape=(2 * n, 2 * n))
        return (blocks @ raw_derivative + tangent_change).tocsr()


def _nearest_segments(P: np.ndarray, V: np.ndarray, reach: float = math.inf
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each point of ``V``, its distance to the closed polygon ``P`` (segment ``j`` from ``P[j]`` to
    ``P[j+1]``), the nearest segment and the parameter ``u`` of the nearest point on it.  With a finite
    ``reach``, a point of ``V`` outside the bounding box of ``P`` widened by ``reach`` (so farther than
    ``reach`` from the polygon) gets ``inf``, segment 0 and ``u = 0`` without the
    segments being searched (every point of the polygon is in the bounding box of ``P``): the barrier
    needs only the points within ``d̂``."""
    distance = np.full(len(V), math.inf)
    nearest, u_nearest = np.zeros(len(V), dtype=int), np.zeros(len(V))
    e = following(P) - P
    if math.isfinite(reach):
        lo, hi = P.min(axis=0) - reach, P.max(axis=0) + reach
        candidates = np.flatnonzero(np.all((V >= lo) & (V <= hi), axis=1))
    else:
        candidates = np.arange(len(V))
    if candidates.size == 0:
        return distance, nearest, u_nearest
    w = V[candidates, None, :] - P[None]
    u = np.clip(np.einsum("vpk,pk->vp", w, e) / np.einsum("pk,pk->p", e, e), 0.0, 1.0)
    d = np.linalg.norm(w - u[..., None] * e[None], axis=-1)
    best = d.argmin(axis=1)
    rows = np.arange(len(candidates))
    distance[candidates], nearest[candidates], u_nearest[candidates] = d[rows, best], best, u[rows, best]
    return distance, nearest, u_nearest


def point_segment_distance(v: np.ndarray, a: np.ndarray, b: np.ndarray
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""The distance from each ``v`` to the segment ``ab``, and its gradient (m, 4) and Hessian (m, 4, 4)
    in ``(a, b)``, for arrays of shape ``(m, 2)`` (or one point and segment, shape ``(2,)``).

    Where the nearest point is inside the segment, with ``w = v - a``, ``e = b - a``,
    ``W = w·e`` and ``E = e·e``, the squared distance is ``g = w·w - W²/E``, whose derivatives in
    ``(w, e)`` are

    .. math:: g_w = 2w - 2\frac WE e, \quad g_e = -2\frac WE w + 2\frac{W^2}{E^2} e,
              \quad g_{ww} = 2I - \frac2E ee^T, \quad
              g_{we} = -\frac2E(ew^T + WI) + \frac{4W}{E^2}ee^T,
    .. math:: g_{ee} = -\frac2E ww^T + \frac{4W}{E^2}(we^T + ew^T) + \frac{2W^2}{E^2}I - \frac{8W^2}{E^3}ee^T,

    mapped to ``(a, b)`` by ``∂/∂a = -∂/∂w - ∂/∂e``, ``∂/∂b = ∂/∂e``; then ``∇d = ∇g/(2d)`` and
    ``∇²d = ∇²g/(2d) - ∇g∇gᵀ/(4d³)``.  Where it is an end, ``d = |v - a|`` (or ``b``).
    """
    single = np.ndim(v) == 1
    v, a, b = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (v, a, b))
    m = len(v)
    eye = np.eye(2)[None]
    w, e = v - a, b - a
    E, W = np.einsum("mk,mk->m", e, e), np.einsum("mk,mk->m", w, e)
    u = W / E
    grad, hess, d = np.zeros((m, 4)), np.zeros((m, 4, 4)), np.zeros(m)
    for end, rows, slot in ((a, u <= 0.0, slice(0, 2)), (b, u >= 1.0, slice(2, 4))):
        if rows.any():
            r = end[rows] - v[rows]
            d[rows] = np.hypot(r[:, 0], r[:, 1])
            n = r / d[rows, None]
            grad[rows, slot] = n
            hess[np.ix_(rows, np.arange(slot.start, slot.stop), np.arange(slot.start, slot.stop))] = (
                (eye - n[:, :, None] * n[:, None, :]) / d[rows, None, None])
    rows = (u > 0.0) & (u < 1.0)
    if rows.any():
        w, e, E, W, u = w[rows], e[rows], E[rows, None, None], W[rows, None, None], u[rows, None]
        outer = lambda x, y: x[:, :, None] * y[:, None, :]  # noqa: E731
        g_w, g_e = 2.0 * w - 2.0 * u * e, -2.0 * u * w + 2.0 * u * u * e
        g_ww = 2.0 * eye - 2.0 * outer(e, e) / E
        g_we = -2.0 * (outer(e, w) + W * eye) / E + 4.0 * W * outer(e, e) / E**2
        g_ee = (-2.0 * outer(w, w) / E + 4.0 * W * (outer(w, e) + outer(e, w)) / E**2
                + 2.0 * W * W * eye / E**2 - 8.0 * W * W * outer(e, e) / E**3)
        # (a, b) = L (w, e) with ∂/∂a = -∂/∂w - ∂/∂e, ∂/∂b = ∂/∂e.
        L = np.block([[-np.eye(2), -np.eye(2)], [np.zeros((2, 2)), np.eye(2)]])
        grad_g = np.concatenate([g_w, g_e], axis=1) @ L.T
        hess_g = L @ np.block([[g_ww, g_we], [np.swapaxes(g_we, 1, 2), g_ee]]) @ L.T
        dd = np.sqrt(np.maximum(np.einsum("mk,mk->m", w, w) - W[:, 0, 0] ** 2 / E[:, 0, 0], 0.0))
        d[rows] = dd
        grad[rows] = grad_g / (2.0 * dd[:, None])
        hess[rows] = hess_g / (2.0 * dd[:, None, None]) - outer(grad_g, grad_g) / (4.0 * dd[:, None, None] ** 3)
    if single:
        return d[0], grad[0], hess[0]
    return d, grad, hess


def corner_forces(P: np.ndarray, corners: np.ndarray, weights: np.ndarray, kappa: float, d_hat: float,
                  stiffness: bool = True) -> tuple[np.ndarray, sp.csr_matrix | None]:
    """The barrier between each wall corner and the nearest segment of the closed polygon of points ``P``:
    the forces on the fluid at the points (each corner's on the two ends of its segment) and, with
    ``stiffness``, their stiffness ``-∂f/∂P``, shape ``(2 n, 2 n)`` (:func:`point_segment_distance`)."""
    n = len(P)
    forces = np.zeros_like(P)
    distance, nearest, _ = _nearest_segments(P, corners, d_hat)
    active = np.flatnonzero(distance < d_hat)
    if active.size == 0:
        return forces, sp.csr_matrix((2 * n, 2 * n)) if stiffness else None
    j = nearest[active]
    k = (j + 1) % n
    d, grad, hess = point_segment_distance(corners[active], P[j], P[k])
    _, b1, b2 = barrier(d, d_hat)
    scale = kappa * weights[active]
    np.add.at(forces, j, -(scale * b1)[:, None] * grad[:, :2])
    np.add.at(forces, k, -(scale * b1)[:, None] * grad[:, 2:])
    if not stiffness:
        return forces, None
    blocks = scale[:, None, None] * (b2[:, None, None] * grad[:, :, None] * grad[:, None, :]
                                     + b1[:, None, None] * hess)
    index = np.column_stack([2 * j, 2 * j + 1, 2 * k, 2 * k + 1])
    rows = np.repeat(index, 4, axis=1).ravel()
    cols = np.tile(index, (1, 4)).ravel()
    return forces, sp.csr_matrix((blocks.ravel(), (rows, cols)), shape=(2 * n, 2 * n))


def vertex_depth(B: np.ndarray, wall_vertices: np.ndarray, reach: float = math.inf) -> float:
    """How deep the deepest wall vertex lies inside the closed membrane ``B`` (its distance to the
    nearest segment, µm), or, when none is inside, minus the smallest distance from a wall vertex to
    the membrane (``-inf`` without vertices; at most ``reach``: the vertices outside the membrane's
    bounding box widened by ``reach`` are not searched)."""
    from matplotlib.path import Path

    if math.isfinite(reach) and len(wall_vertices):
        lo, hi = B.min(axis=0) - reach, B.max(axis=0) + reach
        wall_vertices = wall_vertices[np.all((wall_vertices >= lo) & (wall_vertices <= hi), axis=1)]
        if len(wall_vertices) == 0:
            return -reach
    if len(wall_vertices) == 0:
        return -math.inf
    inside = Path(B).contains_points(wall_vertices)
    a, ab = B, following(B) - B
    q = wall_vertices[:, None, :]
    u = np.clip(np.einsum("pij,ij->pi", q - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    distance = np.linalg.norm(a + u[..., None] * ab - q, axis=-1).min(axis=1)
    if inside.any():
        return float(distance[inside].max())
    return -float(min(distance.min(), reach))


def penetration(B: np.ndarray, points: SegmentPoints, contains, wall_distance, wall_vertices: np.ndarray) -> float:
    """The membrane's deepest penetration into the walls (µm): positive when a membrane point (node or
    segment point) is inside a wall, or a wall vertex inside the membrane polygon (how deep), else minus
    the gap between the membrane polygon and the walls (the smaller of the points' distances to the
    walls and the wall vertices' distances to the membrane: two polylines that do not cross are
    nearest at a vertex of one of them)."""
    p = points.points(B)
    distance = wall_distance(p)[0]
    in_fluid = contains(p)
    deepest = float(np.max(np.where(in_fluid, -distance, distance)))
    return max(deepest, vertex_depth(B, wall_vertices))


#: The contact strategies by name (module doc).
CONTACTS = {"paper": PaperContact, "barrier": BarrierContact, "frictionless": FrictionlessBarrier}

CONTACT_DOC = ("how the walls push the membrane (lagrangian.contact): frictionless (the barrier without its "
               "part along the membrane at each node: a frictionless wall), barrier (IPC's C² log-barrier along "
               "the segments, unbounded as the gap closes, steps that would cross a wall rejected) or paper "
               "(Eq. 60 at the nodes, as printed)")


def make_contact(name: str, k_repulsive: float, delta_w: float, points: SegmentPoints,
                 reference_lengths: np.ndarray, corners: tuple[np.ndarray, np.ndarray] | None = None
                 ) -> PaperContact:
    """The strategy ``name`` of :data:`CONTACTS`; ``corners`` for the barrier (:class:`BarrierContact`)."""
    if name not in CONTACTS:
        raise ValueError(f"unknown contact '{name}'; expected one of {', '.join(CONTACTS)}")
    if name == "paper":
        return PaperContact(k_repulsive, delta_w, points)
    return CONTACTS[name](k_repulsive, delta_w, points, reference_lengths, corners)
