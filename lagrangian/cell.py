r"""The cell in the channel: the right-hand side of Eqs. 56-63 with Eq. 35 (paper Section 4.1).

State: the cytoskeleton's node positions ``X`` and its reference (one
triangle mesh; its boundary loop is the membrane-cortex, Section 4.1): the
reference positions ``s`` for the paper's node-level Eq. 35, or one reference
per triangle for ``element`` and ``ucm`` (:mod:`lagrangian.relaxation`, whose
strategy packs the two into the integrators' state).
Forces on the fluid (Eq. 56), as regularized Stokeslets at the sources of the
membrane strategy (:mod:`lagrangian.spreading`: at the nodes, the paper as
printed, or along the membrane's segments):

* the network's drag on the fluid, equal to its elastic force (Eq. 37): the
  force density of Eq. 13 times each node's reference area;
* the membrane-cortex force, Eqs. 58-59 (:mod:`lagrangian.membrane`), at the
  boundary nodes;
* the walls' push on the membrane (:mod:`lagrangian.contact`): Eq. 60 at the
  boundary nodes (``paper``, :mod:`lagrangian.walls`), or the log-barrier at
  the membrane's points and the walls' corners (``barrier``), collected at the
  boundary nodes;
* with the ``+traction`` closure, the uniform pressure that holds the
  enclosed area (``+correction`` holds it by a normal velocity instead).

With the fluid velocity ``u`` gathered to the nodes from one channel solve
(:class:`lagrangian.stokeslets.ChannelStokeslets`), boundary nodes move with
the fluid (Eq. 62), interior nodes with ``u + F_elastic/ξ`` (Eq. 63), and the
reference relaxes by the network's strategy.  The membrane keeps its
initial reference lengths, or, with ``membrane_relaxes`` (node-level
relaxation only: the per-triangle references have no node positions), takes
those of its nodes' relaxing reference positions.

Units: µm, s, pN per µm of depth; ``ξ`` in pN·s/µm⁴ (= μ/κ), moduli in Pa.
The ``channel`` scene (:mod:`comparisons.scenes.channel`) runs it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from lagrangian import membrane, walls
from lagrangian.block_lu import SplitJacobian
from lagrangian.contact import GAP_RESOLUTION, PaperContact, SegmentPoints, penetration
from lagrangian.far_field import FarFieldExchange
from lagrangian.rates import GroupedDifferences, NetworkRates, state_sparsity
from lagrangian.ring import following
from lagrangian.spreading import NodeMembrane, local_leak
from lagrangian.stokeslets import ChannelStokeslets


class LastResult:
    """``function`` of arrays that returns its last result again for equal arguments (an array, or a
    tuple whose arrays are made read-only; a sparse part is shared as it is)."""

    def __init__(self, function: Callable[..., np.ndarray]) -> None:
        self.function, self._arguments, self._result = function, None, None

    def __call__(self, *arguments: np.ndarray) -> np.ndarray:
        if self._arguments is None or not all(
                np.array_equal(a, b) for a, b in zip(arguments, self._arguments)):
            self._result = self.function(*arguments)
            for part in self._result if isinstance(self._result, tuple) else (self._result,):
                if isinstance(part, np.ndarray):
                    part.setflags(write=False)
            self._arguments = [np.array(a) for a in arguments]
        return self._result


class Evaluation(NamedTuple):
    """One right-hand side of :class:`CellModel`, with what the frames show."""

    velocity: np.ndarray        #: node velocities (µm/s), Eqs. 62-63
    reference_rate: np.ndarray  #: the reference's rate
    forces: np.ndarray          #: nodal forces on the fluid (pN/µm), the closure's pressure included
    pressure: float             #: the traction closure's pressure p_c (Pa), else 0 (lagrangian.spreading)
    correction_speed: float     #: the correction closure's normal speed c (µm/s), else 0


def boundary_loop(points: np.ndarray, boundary: np.ndarray) -> np.ndarray:
    """The boundary nodes of a star-shaped mesh (a disk) in counter-clockwise order."""
    centre = points.mean(axis=0)
    offset = points[boundary] - centre
    return np.asarray(boundary)[np.argsort(np.arctan2(offset[:, 1], offset[:, 0]))]


@dataclass
class CellModel:
    """Right-hand side ``d(X, s)/dt`` of the cell in the channel (module doc).

    Parameters
    ----------
    rates : NetworkRates
        The cytoskeleton's elastic force density and Eq. 35 rate (its kernel holds the mesh).
    loop : ndarray of int
        Boundary nodes in counter-clockwise order: the membrane.
    membrane_lengths : ndarray
        Reference length of each membrane segment ``loop[j] -> loop[j+1]`` (µm).
    xi : float
        Drag coefficient ``ξ = μ/κ`` (pN·s/µm⁴).
    gamma, k : float
        Membrane resting tension and stiffness (pN/µm, Eq. 59).
    k_repulsive, delta_w : float
        Wall repulsion (Eq. 60; pN/µm³ and µm, :mod:`lagrangian.walls`).
    channel : ChannelStokeslets
        The factorised channel.
    pressure_drop : float
        ``ΔP`` (Pa).
    wall_distance : callable
        ``points -> (distance, direction)`` to the nearest wall.
    contains : callable
        ``points -> inside`` (bool per point): whether each point is inside the channel.
    membrane_relaxes : bool
        Take the membrane's reference lengths from the reference positions ``s``
        of its nodes (which relax by Eq. 35) instead of ``membrane_lengths``.
    wall_vertices : ndarray, shape (m, 2)
        The walls' vertices, which must stay outside the membrane (a corner can
        pass between two membrane nodes: :func:`lagrangian.walls.check_not_pierced`).
    pierce_tolerance, corner_radius : float
        A wall vertex may sit ``pierce_tolerance`` (µm) inside the membrane
        polygon, or the sagitta of its membrane chord over a corner of
        ``corner_radius`` if that is more.
    full_jacobian : bool
        :meth:`jacobian` with the flow's own change as the points move (the channel's
        :meth:`~lagrangian.stokeslets.ChannelStokeslets.flow_jacobian`), not only the forces'.
    membrane : NodeMembrane, optional
        Where the forces sit and how the velocities are gathered
        (:mod:`lagrangian.spreading`); the paper's nodes by default.
    contact : PaperContact or BarrierContact, optional
        How the walls push the membrane (:mod:`lagrangian.contact`); Eq. 60 with
        ``k_repulsive`` and ``delta_w`` at the nodes by default.
    wall_contact : callable, optional
        ``points -> (distance, direction, curvature)`` to the nearest wall, for the barrier
        (:meth:`comparisons.geometry.ChannelGeometry.wall_contact`); by default
        ``wall_distance`` with a flat wall's zero curvature.
    mobility_refresh : float
        :meth:`jacobian` forms the channel's mobility again once a node has
        moved more than this (µm, any component) since it was last formed;
        0 forms it at every Jacobian.  The Jacobian already drops the
        mobility's change with the positions (:meth:`jacobian`); keeping it
        over a short travel drops a little more.  Each mobility is a product
        with the far-field exchange's 1,155-square matrix, about half a
        Jacobian, and BDF forms a Jacobian every second step or so.  The
        scene passes ``mobility_refresh_ratio`` × ε (the walls' blob size and
        point spacing, the scale on which the mobility varies along a wall).
        Measured on the λ_T = 2 min transit at the paper's resolution with the
        printed membrane (``membrane=nodes``), ratio by ratio (0, 0.5, 0.75, 1,
        1.5, 2.5, 4, 6): steps 1295, 1391, 1315,
        1441, 1374, 1396, 1533, 1562 (their spread up to 2.5 is round-off's:
        a different code path moves the count by ±5 %); mobilities 760,
        364, 170, 145, 99, 67, 45, 32; wall time 24.2 s at 0 falling to
        16-18 s at 2.5 and beyond; the transit time 0.0849-0.0851 min
        throughout.  The default 2.5 (1 µm, half the membrane's node
        spacing) is the largest before the step count grows.
    jacobian_window : float
        The full Jacobian's flow part goes through a window of the channel's
        far field around the sources, widened by this much (µm) on every side
        (:meth:`lagrangian.far_field.FarFieldExchange.window`, whose module doc
        has the reasons).  The run keeps its window while every source stays
        inside it and makes a new one when one leaves; only where a window
        pays for its build (:data:`lagrangian.far_field.WINDOW_MIN_FLOP`: the
        converged ladder's finest cell, not the paper's); elsewhere through
        the far field's tile (``far_field_tile``).  0 goes through the
        corridor's exchange.
    far_field_tile : float
        The flow of :meth:`evaluate` (every right-hand side and sample) goes
        through the far field's tile that holds the sources, this long (µm)
        across the corridor (:meth:`lagrangian.far_field.FarFieldExchange.tile`),
        and through the corridor's exchange where none does (a cell longer
        than three quarters of a tile) or with 0.  A tile keeps the corridor's
        entries within :data:`lagrangian.far_field.WINDOW_DISTANCE` of its box
        and a skeleton of the rest (on the paper's walls, with 28 µm, 330-540
        of the corridor's 1,156), so a right-hand side costs a fraction of
        the sums and of the product with ``T``.  A tile is exact to the
        decomposition's tolerance: the right-hand side jumps by about that
        where the sources pass from one tile to the next (the tests hold a
        tile's exchange within 1e-8 of the corridor's), far below any
        integrator's tolerance here.  28 µm holds
        the cell (16-18 µm long on the paper's drive) with a quarter's overlap.
    """

    rates: NetworkRates
    loop: np.ndarray
    membrane_lengths: np.ndarray
    xi: float
    gamma: float
    k: float
    k_repulsive: float
    delta_w: float
    channel: ChannelStokeslets
    pressure_drop: float
    wall_distance: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
    contains: Callable[[np.ndarray], np.ndarray]
    membrane_relaxes: bool = False
    wall_vertices: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    pierce_tolerance: float = 0.0
    corner_radius: float = 0.0
    mobility_refresh: float = 0.0
    full_jacobian: bool = False
    jacobian_window: float = 0.0
    far_field_tile: float = 0.0
    membrane: NodeMembrane | None = None
    contact: PaperContact | None = None
    wall_contact: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None
    pierced_cause: str = "a wall corner passed between two membrane nodes: round the corners or refine the cell"
    likely_cause: str = "time step or tolerance too large for the membrane and repulsion stiffness"

    def __post_init__(self) -> None:
        relaxation = self.rates.relaxation
        if self.membrane_relaxes and relaxation.per_triangle:
            raise ValueError(f"membrane_relaxes needs node reference positions; relaxation "
                             f"'{relaxation.name}' keeps one reference per triangle")
        # Most columns of ``jacobian`` move an interior node or a reference: the membrane
        # stays where it was, and its forces keep their last result.
        self._membrane_forces = LastResult(self._membrane_and_wall)
        if self.contact is None:
            self.contact = PaperContact(self.k_repulsive, self.delta_w, SegmentPoints(len(self.loop), 1))
        if self.wall_contact is None:
            def flat(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
                distance, direction = self.wall_distance(points)
                return distance, direction, np.zeros(len(distance))

            self.wall_contact = flat
        self.contact.bind(self.wall_contact)
        self._contact_forces = LastResult(self._contact_at_points)
        self._mobility_at: tuple[np.ndarray, np.ndarray] | None = None
        self._window: tuple[FarFieldExchange, FarFieldExchange] | None = None  # (the far field, its window)
        self.n_windows = 0
        self.n_mobilities = 0
        n = self.rates.kernel.n_nodes
        if self.membrane is None:
            self.membrane = NodeMembrane(self.loop, n)
        self._interior = np.ones(n, dtype=bool)
        self._interior[self.loop] = False
        # The local forces' reach (the network's triangles and the membrane's segments) for
        # the grouped differences of ``jacobian``: forces at the sources (those of the nodes
        # they carry), densities at the nodes, then rates.
        ring = np.column_stack([self.loop, following(self.loop)])
        links = sp.csr_matrix((np.ones(2 * len(ring)), (ring.ravel(), ring[:, ::-1].ravel())),
                                        shape=(n, n))
        reach = state_sparsity(relaxation, links)
        node_reach = reach[: 2 * n]
        carried = sp.kron(self.membrane.source_nodes.astype(float), np.ones((2, 2)), format="csr")
        source_reach = (carried @ node_reach.astype(float)).astype(bool)
        self._differences = GroupedDifferences(
            sp.vstack([source_reach, node_reach, reach[2 * n:]], format="csc"))

    def fluid_forces(self, X: np.ndarray, s: np.ndarray, t: float = 0.0, contact: bool = True
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Forces on the fluid at the membrane strategy's sources (pN/µm; at the nodes for
        ``nodes``), the network's elastic force density and its reference's rate (one kernel
        pass gives both); ``s`` is the reference.  The ``+traction`` closure's pressure is not in
        them (:meth:`evaluate` solves for it); ``contact=False`` leaves out the barrier's point
        forces (:meth:`jacobian` takes their exact derivative)."""
        forces, density, reference_rate = self._nodal_forces(X, s, contact)
        return self.membrane.spread(X, forces), density, reference_rate

    def _contact_at_points(self, boundary: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """The contact's forces at the membrane's points, as a pair ``(forces, None)`` (:meth:`jacobian`
        asks for the stiffness itself), or ``None`` (Eq. 60 acts at the nodes); not finite where a point
        is outside the channel, where the barrier is not defined."""
        result = self.contact.point_forces(boundary, self.wall_contact)
        if result is not None and not np.all(self.contains(self.contact.segment_points.points(boundary))):
            result = (np.full_like(result[0], np.nan), result[1])
        return result

    def _point_forces(self, X: np.ndarray) -> np.ndarray | None:
        result = self._contact_forces(X[self.loop])
        return None if result is None else result[0]

    def _nodal_forces(self, X: np.ndarray, s: np.ndarray, contact: bool = True
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nodal forces on the fluid (network, membrane and wall; ``contact=False`` leaves out the
        barrier's), the network's elastic force density and its reference's rate.

        The barrier's forces at the membrane's points are collected at the nodes with the hat
        weights (their energy's exact nodal gradient) and go to the fluid as every other nodal
        force does, through the membrane's spreading, whose transpose gathers the nodes'
        velocities: the barrier then acts through the symmetric positive mobility the nodes move
        by, and (the closure's projection aside) its energy grows only by the drive's work.  Put
        on the fluid at the points themselves instead, a trial run let a node creep through the
        flat wall of the narrow section at t = 0.57 s of the default transit: there the gathered
        velocity of the node pointed into the wall while the barrier's own flow pointed out."""
        # A trial state of an implicit step (a Newton iterate) may invert a triangle on its
        # way to the solution: its forces are still defined (Eq. 9 divides by J², not log J),
        # so they are returned, and only an accepted state is judged, by ``check``.
        areas = np.empty(len(X))
        density, reference_rate, _ = self.rates(X, s, areas)
        forces = density * areas[:, None]
        forces[self.loop] += self._membrane_forces(X[self.loop], self._reference_lengths(s))
        points = self._point_forces(X) if contact else None
        if points is not None:
            forces[self.loop] += self.contact.nodal_forces(X[self.loop], points)
        return forces, density, reference_rate

    def _reference_lengths(self, s: np.ndarray) -> np.ndarray:
        """The membrane segments' reference lengths: relaxing with ``s``, or fixed (class doc)."""
        return membrane.segment_lengths(s[self.loop]) if self.membrane_relaxes else self.membrane_lengths

    def membrane_fields(self, X: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The membrane's segment tensions (Eq. 59, pN/µm; segment ``j`` joins ``loop[j]`` to
        ``loop[j+1]``) and the wall repulsion on its nodes (Eq. 60, pN/µm), for the frames."""
        boundary, lengths = X[self.loop], self._reference_lengths(s)
        points = self._point_forces(X)
        if points is not None:
            wall_force = self.contact.nodal_forces(boundary, points)
        else:
            distance, direction = self.wall_distance(boundary)
            wall_force = walls.repulsion_forces(distance, direction, membrane.node_lengths(lengths),
                                                self.contact.nodal_stiffness, self.delta_w)
        return membrane.tensions(boundary, lengths, self.gamma, self.k), wall_force

    def _membrane_and_wall(self, boundary: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        """Membrane (Eqs. 58-59) and wall (Eq. 60) forces on the membrane's nodes (the compiled
        kernel with the network's numba backend: numpy's per-call overhead was a tenth of a
        transit; the tests hold the two to round-off)."""
        distance, direction = self.wall_distance(boundary)
        if self.rates.backend == "numba":
            from lagrangian.compiled import membrane_wall_forces

            out = np.empty_like(boundary)
            membrane_wall_forces(np.ascontiguousarray(boundary), np.ascontiguousarray(lengths, dtype=float),
                                 self.gamma, self.k, distance, direction, self.contact.nodal_stiffness,
                                 self.delta_w, out)
            return out
        return membrane.forces(boundary, lengths, self.gamma, self.k) + walls.repulsion_forces(
            distance, direction, membrane.node_lengths(lengths), self.contact.nodal_stiffness, self.delta_w)

    def evaluate(self, t: float, X: np.ndarray, s: np.ndarray) -> Evaluation:
        """Node velocities (Eqs. 62-63), the reference rate (Eq. 35), the nodal forces on the
        fluid and the closure's multiplier (:mod:`lagrangian.spreading`)."""
        forces, density, reference_rate = self._nodal_forces(X, s)
        tile = self.far_field_tile_of(self.membrane.sources(X))
        fluid = self.channel if tile is None else self.channel.through(tile)
        U, pressure, speed = self.membrane.velocity(fluid, self.pressure_drop, X, forces)
        if pressure:
            forces = forces + pressure * self.membrane.pressure_load(X)
        U[self._interior] += density[self._interior] / self.xi
        return Evaluation(U, reference_rate, forces, pressure, speed)

    def sources_and_forces(self, t: float, X: np.ndarray, s: np.ndarray
                           ) -> tuple[np.ndarray, np.ndarray, Evaluation]:
        """The membrane strategy's sources, every force on the fluid there (the ``+traction``
        closure's pressure included) and the state's :meth:`evaluate`: the whole of Eq. 56's forcing, for
        a solve of the flow everywhere."""
        evaluation = self.evaluate(t, X, s)
        return self.membrane.sources(X), self.membrane.spread(X, evaluation.forces), evaluation

    def leak(self, t: float, X: np.ndarray, s: np.ndarray, samples: int = 32) -> tuple[np.ndarray, Evaluation]:
        """The fluid's flux through each membrane segment relative to the segment's motion
        (:func:`lagrangian.spreading.local_leak`, µm²/s) and the state's :meth:`evaluate`, from
        the flow of :meth:`sources_and_forces` everywhere
        (:meth:`~lagrangian.stokeslets.ChannelStokeslets.flow_field`: through the far field, as the
        velocities are, when it covers the cell)."""
        sources, at_sources, evaluation = self.sources_and_forces(t, X, s)
        flow = self.channel.flow_field(self.pressure_drop, sources, at_sources)
        flux = local_leak(flow, X[self.loop], evaluation.velocity[self.loop], samples)
        return flux, evaluation

    def velocities(self, t: float, X: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Node velocities (Eqs. 62-63) and the reference rate (Eq. 35)."""
        evaluation = self.evaluate(t, X, s)
        return evaluation.velocity, evaluation.reference_rate

    def check(self, t: float, y: np.ndarray) -> None:
        """Stop at an accepted state that is not a cell in the channel.

        Raises
        ------
        NumericalFailure
            A non-finite or inverted triangle (J <= 0), a membrane node
            outside the channel, or a wall corner inside the cell, naming the
            time, the place and the likely cause.
        """
        X, reference = self.rates.relaxation.unpack(y)
        self.rates.relaxation.check(t, X, reference, self.likely_cause)
        boundary = X[self.loop]
        distance, _ = self.wall_distance(boundary)
        walls.check_inside(t, boundary, self.contains(boundary), nodes=self.loop, distance=distance,
                           likely_cause=self.likely_cause)
        walls.check_not_pierced(t, boundary, self.wall_vertices, tolerance=self.pierce_tolerance,
                                corner_radius=self.corner_radius, nodes=self.loop, likely_cause=self.pierced_cause)

    def admissible(self, y: np.ndarray, y_from: np.ndarray | None = None) -> bool:
        """Whether the contact is defined at ``y`` and a step from ``y_from`` may reach it
        (:meth:`lagrangian.contact.BarrierContact.admissible`; every state for Eq. 60): the
        integrator's step filter (:mod:`lagrangian.bdf`)."""
        unpack = self.rates.relaxation.unpack
        B_from = None if y_from is None else unpack(y_from)[0][self.loop]
        return self.contact.admissible(unpack(y)[0][self.loop], self.contains, self.wall_vertices, B_from)

    def gap_resolution(self, y: np.ndarray) -> np.ndarray | None:
        """A cap on the error scale of each component of ``y`` (µm; ``inf`` where there is none):
        a membrane node within ``δ_w`` of a wall is resolved to :data:`~lagrangian.contact.GAP_RESOLUTION`
        of its gap along the gap's normal ``n`` (component ``k`` capped at that over ``|n_k|``, so
        a node sliding along a flat wall keeps its scale along it:
        :meth:`lagrangian.contact.BarrierContact.node_gaps`).  Then the Newton iteration and the
        error control of ``bdf`` see a gap of 1e-3 µm, which the scale of positions,
        ``atol + rtol |x|`` (about 0.01 µm), does not.  ``None`` for Eq. 60."""
        X = self.rates.relaxation.unpack(y)[0]
        found = self.contact.node_gaps(X[self.loop])
        if found is None:
            return None
        gaps, normals = found
        cap = np.full(np.shape(y), np.inf)
        near = gaps < self.delta_w
        with np.errstate(divide="ignore"):
            node_cap = GAP_RESOLUTION * gaps[near, None] / np.abs(normals[near])
        self.rates.relaxation.unpack(cap)[0][self.loop[near]] = node_cap
        return cap

    def contact_cause(self, X: np.ndarray) -> str | None:
        """The contact's part in a run that stopped at ``X``, when the barrier holds a membrane node
        within a thousandth of ``δ_w`` of a wall (its stiffness there is 10⁶ times its value at
        ``δ_w/2``), else ``None``."""
        found = self.contact.node_gaps(X[self.loop])
        if found is None:
            return None
        gaps = found[0]
        j = int(np.argmin(gaps))
        if gaps[j] >= 1e-3 * self.delta_w:
            return None
        x, y = X[self.loop[j]]
        return (f"contact: gap {gaps[j]:.2g} µm at membrane node {j} (mesh node {int(self.loop[j])}) near "
                f"({x:.4g}, {y:.4g}) µm, where the barrier's stiffness outgrows the step control")

    def penetration(self, X: np.ndarray) -> float:
        """How deep the membrane is in the walls (µm; :func:`lagrangian.contact.penetration`): minus
        the smallest gap while it is outside them."""
        return penetration(X[self.loop], self.contact.segment_points, self.contains, self.wall_distance,
                           self.wall_vertices)

    def jacobian(self, t: float, y: np.ndarray) -> SplitJacobian:
        r"""An approximate Jacobian of :meth:`__call__` on ``y.ravel()``, for the implicit schemes,
        as a :class:`~lagrangian.block_lu.SplitJacobian`: the positions' rows dense, the
        references' rows sparse (the local differences are kept sparse, so ``M ∂F/∂y`` costs
        ``M``'s size times their stored entries, not a dense product).

        With ``M`` the channel's mobility from the membrane strategy's sources to
        the nodes, ``Eᵀ M_S`` (:meth:`~lagrangian.stokeslets.ChannelStokeslets.mobility`
        with the strategy's gathering, :mod:`lagrangian.spreading`; the nodes'
        own mobility for ``nodes``), ``F`` the forces on the fluid at the
        sources, ``D`` the network's force density and ``R`` the Eq. 35 rate,

        .. math:: J \approx \begin{pmatrix} M\,\partial F/\partial y
                  + P_{int}\,\partial D/\partial y/\xi \\ \partial R/\partial y \end{pmatrix},

        and with a closure the rows of ``M ∂F/∂y`` projected so that
        ``g·dU = 0`` (the closure keeps the area's rate at zero), the
        derivatives of the local forces by forward differences (no
        channel solve), grouped (:class:`lagrangian.rates.GroupedDifferences`):
        every local force at node ``i`` depends only on ``i``'s neighbours in
        the mesh and along the membrane and on the references of their
        triangles, so columns that reach disjoint outputs share one
        evaluation of :meth:`fluid_forces` (a greedy colouring, about 40
        evaluations on the paper's 66-node cell instead of 264), the same
        columns bit for bit; ``M`` asked for in single precision
        (:meth:`~lagrangian.stokeslets.ChannelStokeslets.mobility`: 5e-6 from
        double precision, or the far-field exchange's, which is double
        precision whatever is asked).  It drops the
        change of ``M`` and of the pressure-driven flow with the node
        positions, which vary on the cell's size but also steeply with the
        gap of a membrane node at a wall.  Measured with BDF at rtol 1e-3 on the
        printed membrane (``membrane=nodes``):

        * the whole λ_T = 2 min transit at the paper's resolution: 1246
          steps, 7215 evaluations, 720 Jacobians (transit 0.0850 min),
          against 332 steps and 55 049 evaluations (202 Jacobians, 97 % of
          the evaluations) with the full finite-difference Jacobian
          (transit 0.085 min); the full one cost several times the wall
          time of this one (``pvcell bench --only channel-transit-2min``
          times this one);
        * the first 1.8 s, two runs side by side: 145 steps with the full
          Jacobian, 379 steps in less than half its wall time with this one
          plus each node's own flow gradient, about the rate of steps of
          this one without it over the whole transit (1125 in 5.1 s of the
          cell's time), so the gradient term was left out;
        * with the contact nodes' columns differenced through the solve, the
          steps grew enough to carry a membrane node 0.044 µm through the
          step face at t = 0.31 s: BDF's error estimate does not see a node
          jump across the 0.05 µm repulsion layer, and the smaller steps of
          this Jacobian are, here, what keeps the membrane out of the wall.
        """
        relaxation = self.rates.relaxation
        X, reference = relaxation.unpack(y)
        n = len(X)

        def local(v: np.ndarray) -> np.ndarray:
            parts = self.fluid_forces(*relaxation.unpack(v), t, contact=False)
            return np.concatenate([np.ravel(part) for part in parts])

        columns = self._differences(local, y).tocsr()
        m = 2 * self.membrane.n_sources
        dF, dD, dR = columns[:m], columns[m: m + 2 * n], columns[m + 2 * n:]
        contact = self._contact_derivative(X, y.size)
        if contact is not None:
            dF = dF + contact
        if self.full_jacobian:
            dU, flow_of, gathered = self._flow_jacobian(t, X, reference, dF)
        else:
            mobility = self._mobility(X)
            dU = mobility @ dF  # dense times sparse: the reference columns of dF are mostly zero
            flow_of = mobility.__matmul__
        direction = self.membrane.closure_direction(X, flow_of)
        if direction is not None:
            # The closure's multiplier keeps g·U = 0: dU projected along the closure's direction.
            g = self.membrane.pressure_load(X).ravel()
            dU -= np.outer(direction, g @ dU) / (g @ direction)
            closure = self.membrane.closure_derivative(X, gathered) if self.full_jacobian else None
            if closure is not None:
                dU[:, :2 * n] += closure
        interior = np.flatnonzero(np.repeat(self._interior, 2))
        dU[interior] += dD[interior].toarray() / self.xi
        return SplitJacobian(dU, dR)

    def _contact_derivative(self, X: np.ndarray, size: int) -> sp.csr_matrix | None:
        """The barrier's forces at the sources differentiated in the state: its exact stiffness
        (:func:`lagrangian.contact.barrier_forces`, :func:`~lagrangian.contact.corner_forces`) through the
        points' interpolation, collected at the nodes and spread (the spreading's own change with the
        nodes, second order at contact, is left out), shape ``(2 n_sources, size)``; ``None`` for Eq. 60,
        whose nodal force the differences take."""
        if self._contact_forces(X[self.loop]) is None:
            return None
        coords = (2 * self.loop[:, None] + np.arange(2)).ravel()
        select = sp.csr_matrix((np.ones(len(coords)), (np.arange(len(coords)), coords)), shape=(len(coords), size))
        nodal = select[:, : 2 * len(X)].T @ self.contact.nodal_derivative(X[self.loop], self.wall_contact) @ select
        E = self.membrane.spreading_matrix(X)
        return (nodal if E is None else E @ nodal).tocsr()

    def _flow_jacobian(self, t: float, X: np.ndarray, reference: np.ndarray, dF: sp.csr_matrix
                       ) -> tuple[np.ndarray, Callable[[np.ndarray], np.ndarray], np.ndarray]:
        """``∂U/∂y`` through the fluid with the flow's own change in the positions (:meth:`jacobian`):
        ``(dU, flow_of, U)``, ``flow_of(f)`` the gathered flow of forces ``f`` at the sources and ``U``
        the gathered velocities before the closure.  The channel's parts are multiplied by ``dF``
        and by the sources' motion ``∂S/∂X``, never formed (:class:`lagrangian.stokeslets.FlowJacobian`)."""
        n = len(X)
        sources = self.membrane.sources(X)
        at_sources = self.fluid_forces(X, reference, t)[0]
        E = self.membrane.spreading_matrix(X)
        gather = None if E is None else E.T.tocsr()
        parts = self.channel.flow_jacobian_parts(self.pressure_drop, sources, at_sources, gather,
                                                 self._jacobian_exchange(sources))
        self.n_mobilities += 1
        dU = parts.mobility_times(dF)
        dU[:, :2 * n] += parts.derivative_times(self.membrane.source_matrix())
        u = parts.velocity
        weights = self.membrane.gather_derivative(X, u)
        if weights is not None:
            dU[:, :2 * n] += weights.toarray()
        return dU, parts.mobility_times, self.membrane.gather(X, u)

    def _jacobian_exchange(self, sources: np.ndarray) -> FarFieldExchange | None:
        """The far field's window the flow Jacobian goes through (``jacobian_window``): where a
        window pays for its build, the run's last one while it holds every source, else a new one
        around them; elsewhere the tile of the right-hand side (:meth:`far_field_tile_of`);
        ``None`` (the channel's own choice) without a window or a far field covering the sources."""
        far = self.channel.far_field_for(sources) if self.jacobian_window > 0.0 else None
        if far is None:
            return None
        if not far.window_pays(2 * self.rates.relaxation.n_nodes):
            return self.far_field_tile_of(sources)
        if self._window is None or self._window[0] is not far or not self._window[1].covers(sources):
            self._window = (far, far.window(sources, self.jacobian_window))
            self.n_windows += 1
        return self._window[1]

    def far_field_tile_of(self, sources: np.ndarray) -> FarFieldExchange | None:
        """The far field's tile that holds ``sources`` (``far_field_tile``), or ``None``: the
        channel's own choice."""
        if self.far_field_tile <= 0.0:
            return None
        far = self.channel.far_field_for(sources)
        return None if far is None else far.tile(sources, self.far_field_tile)

    @property
    def newton_blocks(self) -> tuple[int, int]:
        """``(2 n_nodes, 4)`` with a per-triangle reference: each triangle's reference rate depends
        on its own reference and nodes only; ``(2 n_nodes, 2)`` with the node-level one, whose
        rates also couple neighbouring nodes' references, by terms of size ``c/λ_T`` that the
        elimination drops (:class:`lagrangian.block_lu.BlockSchurLU`)."""
        relaxation = self.rates.relaxation
        return 2 * relaxation.n_nodes, 4 if relaxation.per_triangle else 2

    def _mobility(self, X: np.ndarray) -> np.ndarray:
        """The channel's mobility from the sources' forces to the nodes' fluid velocity at ``X``
        (``Eᵀ M`` with the strategy's spreading ``E``, ``M`` for the nodes) for :meth:`jacobian`,
        kept until a node has moved ``mobility_refresh`` from where it was formed (class doc)."""
        if (self._mobility_at is None or self.mobility_refresh <= 0.0
                or np.abs(X - self._mobility_at[0]).max() > self.mobility_refresh):
            E = self.membrane.spreading_matrix(X)
            gather = None if E is None else E.T.tocsr()
            self._mobility_at = (X.copy(), self.channel.mobility(self.membrane.sources(X), single=True,
                                                                  gather=gather))
            self.n_mobilities += 1
        return self._mobility_at[1]

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        relaxation = self.rates.relaxation
        U, reference_rate = self.velocities(t, *relaxation.unpack(y))
        return relaxation.pack(U, reference_rate)
