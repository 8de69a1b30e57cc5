r"""A membrane-only body in a straight planar channel, computed in the frame that moves with it.

The ``bretherton`` scene (:mod:`comparisons.scenes.bretherton`) asks for the
steady shape and speed of a closed membrane (Eqs. 58-59, no network) pushed
by a pressure drop through a straight channel of half-width ``b``, and for
the film of fluid between it and the walls.  Its state is the membrane's
node positions ``X`` (counter-clockwise).

Why the moving frame
--------------------
The straight channel is invariant under translations along it, so the shape
evolves the same wherever the body is; only the inlet and outlet break the
invariance, and they are kept far away (several ``b``).  The nodes here move
with

.. math:: \dot{\mathbf X}_j = \mathbf u(\mathbf X_j) - V\,\mathbf e_x, \qquad
          V = \frac{\sum_j \Delta s_j\, u_x(\mathbf X_j)}{\sum_j \Delta s_j},

the fluid's velocity (Eq. 62) less the membrane's length-weighted mean
velocity along the channel, with ``Δs_j`` the current length of membrane at
node ``j``.  The body then stays where it started, and so do the walls'
finely spaced points that resolve the film under it: one channel is
factorised once.  At the steady state every node moves with the same
velocity ``V e_x``: the membrane translates rigidly (it does not tank-tread,
since its stiffness ``k`` would store the energy), and ``V`` is the body's
speed ``U``.  The frame changes neither the forces nor the flow (the lab
frame's walls are at rest, and they are the walls here), only the bookkeeping
of where the nodes are.

Driven at a given speed
-----------------------
The Stokes flow is linear in the pressure drop at fixed forces: at the nodes
``u = u_0 + ΔP u_1``, with ``u_0`` the membrane's own flow at ``ΔP = 0`` and
``u_1`` the flow of a unit pressure drop without forces.  With
``speed_target`` given, every evaluation takes the ``ΔP`` that moves the membrane's weighted
mean at that speed, ``ΔP = (U - V_0)/V_1``: the body moves at a known
capillary number from the start, as a bubble pushed at a set speed does
(``pressure_drop`` is then the last one solved for).  Two force sets share
one exchange (:meth:`~lagrangian.stokeslets.ChannelStokeslets.velocity_at_force_sets`).

Forces on the fluid at the nodes: the membrane's (Eqs. 58-59,
:mod:`lagrangian.membrane`) and the walls' repulsion (Eq. 60,
:mod:`lagrangian.walls`) from the flat walls ``y = ±b``, as regularized
Stokeslets of size ``force_epsilon`` in :class:`~lagrangian.stokeslets.ChannelStokeslets`,
at the nodes, or spread along the segments by one of the cell's membrane
strategies (:mod:`lagrangian.spreading`, with its closure), so that the
benchmark can run the cell scene's own discretisation.

The Jacobian
------------
For BDF, ``J = P M K`` plus the weights' own change: ``K = ∂F/∂X`` the
forces' exact stiffness (:func:`lagrangian.membrane.stiffness` plus the
repulsion's), ``M`` the channel's mobility at the nodes (``Eᵀ M_S E`` through
a strategy's spreading ``E``, projected by its closure as the cell's is; its
change with ``X`` dropped, as the cell's is:
:meth:`lagrangian.cell.CellModel.jacobian`) and ``P`` the subtraction of the
weighted mean.  The mean ``V = w(X)·u_x`` changes with the weights too,

.. math:: \frac{\partial (w\cdot v)}{\partial \mathbf X} = \sum_j
          \frac{\tfrac12 (v_j + v_{j+1}) - w\cdot v}{L}\,
          \frac{\partial L_j}{\partial \mathbf X}, \qquad
          \frac{\partial L_j}{\partial \mathbf X_{j+1}} = -\frac{\partial L_j}{\partial \mathbf X_j} = \mathbf t_j,

(``L_j`` the length of segment ``j → j+1``, ``t_j`` its unit tangent, ``L``
the perimeter) at fixed ``v = u_x``, and this term is not small: the fluid's
velocity is far from uniform over a deforming body, so stretching it moves
its weighted mean by more than it moves the velocities (for a uniform
stretch along the channel of the body in ``tests/lagrangian/test_comoving.py``,
the solved ``ΔP`` moved 280 times more through the weights than through the
flow; without the term the Jacobian's speed part was 98 % off there).  When the speed is given, ``ΔP``
follows, ``∂ΔP/∂X = -(w·∂u_{0,x}/∂X + ∂(w·u_x)/∂X)/V_1`` with ``V_1 = w·u_{1,x}``,
and the mean is then the target at every ``X``, so ``P`` subtracts nothing more.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from lagrangian import membrane, walls
from lagrangian.cell import LastResult
from lagrangian.ring import following, preceding
from lagrangian.spreading import NodeMembrane, polygon_area, polygon_centroid
from lagrangian.stokeslets import ChannelStokeslets

__all__ = ["ComovingMembrane", "film_gaps", "stadium", "straight_channel"]


def stadium(flat_length: float, radius: float, spacing: float, centre: float = 0.0) -> np.ndarray:
    """Nodes, counter-clockwise and evenly spaced by arc length (at most ``spacing`` apart), on the
    stadium of two half-disks of ``radius`` joined by flat sides of ``flat_length``, centred on
    ``(centre, 0)``."""
    half = 0.5 * flat_length
    perimeter = 2.0 * flat_length + 2.0 * np.pi * radius
    n = max(8, int(np.ceil(perimeter / spacing)))
    s = np.arange(n) * (perimeter / n)
    # Arc length from the bottom side's rear end (-half, -radius), counter-clockwise.
    pieces = np.cumsum([0.0, flat_length, np.pi * radius, flat_length])
    X = np.empty((n, 2))
    for i, si in enumerate(s):
        if si < pieces[1]:  # bottom, toward +x
            X[i] = (-half + si, -radius)
        elif si < pieces[2]:  # front half-disk
            a = -0.5 * np.pi + (si - pieces[1]) / radius
            X[i] = (half + radius * np.cos(a), radius * np.sin(a))
        elif si < pieces[3]:  # top, toward -x
            X[i] = (half - (si - pieces[2]), radius)
        else:  # rear half-disk
            a = 0.5 * np.pi + (si - pieces[3]) / radius
            X[i] = (-half + radius * np.cos(a), radius * np.sin(a))
    X[:, 0] += centre
    return X


def film_gaps(X: np.ndarray, half_width: float, x: float | None = None) -> tuple[float, float]:
    """The gaps between the closed polygon ``X`` and the walls ``y = ±half_width`` at the
    abscissa ``x`` (the polygon's area centroid by default): ``half_width`` less the highest
    crossing of the vertical line, and ``half_width`` plus the lowest."""
    if x is None:
        x = polygon_centroid(X)[0]
    a, b = X, following(X)
    crosses = (a[:, 0] - x) * (b[:, 0] - x) <= 0.0
    crosses &= a[:, 0] != b[:, 0]
    if not crosses.any():
        raise ValueError(f"the membrane does not cross x = {x}")
    t = (x - a[crosses, 0]) / (b[crosses, 0] - a[crosses, 0])
    y = a[crosses, 1] + t * (b[crosses, 1] - a[crosses, 1])
    return half_width - float(y.max()), half_width + float(y.min())


@dataclass
class ComovingMembrane:
    """Right-hand side ``dX/dt`` of the membrane-only body in the frame of its mean velocity (module doc).

    Parameters
    ----------
    reference_lengths : ndarray, shape (N,)
        Reference length of each segment ``j -> j+1`` (µm, Eq. 59).
    gamma, k : float
        Resting tension and stiffness (pN/µm, Eq. 59).
    k_repulsive, delta_w : float
        Wall repulsion (Eq. 60; pN/µm³ and µm); ``k_repulsive = 0`` turns it off.
    half_width : float
        ``b``: the walls are ``y = ±b`` (µm).
    channel : ChannelStokeslets
        The factorised straight channel; its ``force_epsilon`` is the membrane's blob size.
    pressure_drop : float
        ``ΔP`` between the inlet and the outlet (Pa); with ``speed_target``, the last one solved for.
    speed_target : float, optional
        Drive the body at this speed (µm/s, module doc) instead of at ``pressure_drop``.
    mobility_refresh : float
        :meth:`jacobian` forms the channel's mobility again once a node has moved more than
        this (µm, any component) since it was last formed; 0 forms it every time.  The body
        stays in place in this frame, so near the steady state the mobility hardly changes,
        and forming it (a triangular solve with two right-hand sides per node) is most of a
        Jacobian's cost.
    spreading : NodeMembrane, optional
        A membrane strategy of :mod:`lagrangian.spreading` over the nodes (its loop
        ``0 .. N-1``), without a closure or with ``+correction``; ``None``: every force a blob at
        its node, no closure.  (``+traction``'s Jacobian direction is the load's flow through the
        sources' mobility, which :meth:`jacobian` does not form.)
    """

    reference_lengths: np.ndarray
    gamma: float
    k: float
    k_repulsive: float
    delta_w: float
    half_width: float
    channel: ChannelStokeslets
    pressure_drop: float
    speed_target: float | None = None
    mobility_refresh: float = 0.0
    spreading: NodeMembrane | None = None
    n_evaluations: int = field(default=0, init=False)
    n_mobilities: int = field(default=0, init=False)
    _mobility_at: tuple | None = field(default=None, init=False, repr=False)
    _flows: LastResult = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.spreading is not None and self.spreading.closure == "traction":
            raise ValueError("the comoving body takes a membrane strategy without a closure or with +correction")
        # The speed drive's right-hand side and its Jacobian both need u_1 at the same state (BDF forms
        # J at the Newton iteration's first point, then evaluates the right-hand side there).
        self._flows = LastResult(self._both_flows)

    def wall_distance(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distance of each node to the nearer wall and the unit vector from that wall to it."""
        distance = self.half_width - np.abs(X[:, 1])
        direction = np.zeros_like(X)
        direction[:, 1] = -np.sign(X[:, 1])
        return distance, direction

    def forces(self, X: np.ndarray) -> np.ndarray:
        """Nodal forces on the fluid (pN/µm): membrane (Eqs. 58-59) and wall repulsion (Eq. 60)."""
        F = membrane.forces(X, self.reference_lengths, self.gamma, self.k)
        if self.k_repulsive:
            distance, direction = self.wall_distance(X)
            F += walls.repulsion_forces(distance, direction, membrane.node_lengths(self.reference_lengths),
                                        self.k_repulsive, self.delta_w)
        return F

    def weights(self, X: np.ndarray) -> np.ndarray:
        """The frame's weights: each node's current membrane length over the whole length."""
        w = membrane.node_lengths(membrane.segment_lengths(X))
        return w / w.sum()

    def _both_flows(self, X: np.ndarray) -> np.ndarray:
        """``u_0`` and ``u_1`` at the nodes, stacked (module doc): the forces' flow at ``ΔP = 0`` and a unit
        pressure drop's without forces, each gathered by the strategy with its closure."""
        F = self.forces(X)
        drops = np.array([0.0, 1.0])
        if self.spreading is None:
            return self.channel.velocity_at_force_sets(drops, X, np.stack([F, np.zeros_like(F)]))
        # Both flows in one exchange: the kernel's coefficients between the sources and the walls
        # and among the sources are then formed once a right-hand side, not twice.
        s = self.spreading
        at_sources = s.spread(X, F)
        u = self.channel.velocity_at_force_sets(drops, s.sources(X), np.stack([at_sources, np.zeros_like(at_sources)]))
        return np.stack([s.corrected(X, s.gather(X, flow))[0] for flow in u])

    def lab_velocity(self, X: np.ndarray) -> np.ndarray:
        """The nodes' velocity (µm/s, the walls' frame): the fluid's there, or gathered from the
        strategy's sources with its closure; with ``speed_target``, at the pressure drop that
        moves the membrane at that speed (module doc)."""
        self.n_evaluations += 1
        if self.speed_target is not None:
            u0, u1 = self._flows(X)
            w = self.weights(X)
            self.pressure_drop = float((self.speed_target - w @ u0[:, 0]) / (w @ u1[:, 0]))
            return u0 + self.pressure_drop * u1
        if self.spreading is None:
            return self.channel.velocity_at_forces(self.pressure_drop, X, self.forces(X))[0]
        return self.spreading.velocity(self.channel, self.pressure_drop, X, self.forces(X))[0]

    def sources_and_forces(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where the forces sit as regularized Stokeslets, and the forces there (for a full solve)."""
        F = self.forces(X)
        if self.spreading is None:
            return X, F
        return self.spreading.sources(X), self.spreading.spread(X, F)

    def speed(self, X: np.ndarray, u: np.ndarray) -> float:
        """``V``, the membrane's weighted mean velocity along the channel (module doc)."""
        return float(self.weights(X) @ u[:, 0])

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        X = np.reshape(y, (-1, 2))
        u = self.lab_velocity(X)
        u[:, 0] -= self.speed(X, u)
        return u.reshape(np.shape(y))

    def jacobian(self, t: float, y: np.ndarray) -> np.ndarray:
        """``P M K`` on ``y.ravel()`` (module doc)."""
        X = np.reshape(y, (-1, 2))
        K = membrane.stiffness(X, self.reference_lengths, self.gamma, self.k)
        if self.k_repulsive:
            distance, direction = self.wall_distance(X)
            # repulsion_stiffness gives -∂F_j/∂X_j per node.
            K = K - sp.block_diag(walls.repulsion_stiffness(distance, direction,
                                                            membrane.node_lengths(self.reference_lengths),
                                                            self.k_repulsive, self.delta_w), format="csr")
        J = np.asarray((K.T @ self._mobility(X).T).T)
        direction = (None if self.spreading is None
                     else self.spreading.closure_direction(X, self._mobility(X).__matmul__))
        if direction is not None:
            # The closure keeps g·U = 0 (lagrangian.cell.CellModel.jacobian): its change with X dropped.
            g = self.spreading.pressure_load(X).ravel()
            J -= np.outer(direction, g @ J) / (g @ direction)
        w = self.weights(X)
        if self.speed_target is not None:
            # ΔP follows the forces' flow and the weights so that the mean stays at the target
            # (module doc); the mean's change is then zero, and so is what P subtracts.
            u0, u1 = self._flows(X)
            u = u0 + self.pressure_drop * u1
            J -= np.outer(u1.ravel(), w @ J[0::2] + self.mean_gradient(X, u[:, 0])) / (w @ u1[:, 0])
            return J
        u = self.channel.velocity_at_forces(self.pressure_drop, X, self.forces(X))[0] if self.spreading is None \
            else self.spreading.velocity(self.channel, self.pressure_drop, X, self.forces(X))[0]
        J[0::2] -= w @ J[0::2] + self.mean_gradient(X, u[:, 0])
        return J

    @staticmethod
    def mean_gradient(X: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``∂(w(X)·v)/∂X`` at fixed ``v`` (one value per node), flattened as ``X.ravel()``: the
        length-weighted mean's change with the nodes through its weights alone (module doc)."""
        e = following(X) - X
        L = np.linalg.norm(e, axis=1)
        w = membrane.node_lengths(L) / L.sum()
        per_segment = ((0.5 * (v + following(v)) - w @ v) / L.sum())[:, None] * (e / L[:, None])
        # Segment j pulls node j back along its tangent and node j + 1 forward.
        return (preceding(per_segment) - per_segment).ravel()

    def _mobility(self, X: np.ndarray) -> np.ndarray:
        """The channel's mobility from the nodes' forces to their velocities (``Eᵀ M_S E`` through a
        strategy's spreading ``E``), kept until a node has moved ``mobility_refresh``."""
        if (self._mobility_at is None or self.mobility_refresh <= 0.0
                or np.abs(X - self._mobility_at[0]).max() > self.mobility_refresh):
            E = None if self.spreading is None else self.spreading.spreading_matrix(X)
            if E is None:
                mobility = self.channel.mobility(X, single=True)
            else:
                mobility = np.asarray((E.T @ self.channel.mobility(self.spreading.sources(X), single=True,
                                                                    gather=E.T.tocsr()).T).T)
            self._mobility_at = (X.copy(), mobility)
            self.n_mobilities += 1
        return self._mobility_at[1]

    def area(self, X: np.ndarray) -> float:
        """The area inside the membrane (µm²)."""
        return polygon_area(X)


def straight_channel(half_width: float, length: float, *, fine_half_length: float, fine_spacing: float,
                     max_spacing: float, grading: float, mu: float, force_epsilon: float,
                     offset_ratio: float) -> ChannelStokeslets:
    """The straight channel ``|y| < half_width``, ``|x| < length/2``, factorised.

    Wall points are ``fine_spacing`` apart for ``|x| <= fine_half_length`` (under the body and
    its menisci) and the spacing grows by ``grading`` per µm beyond, up to ``max_spacing``;
    each point's blob is its local spacing (``ε = h``, the channel-flow scene's ratio) and it
    sits ``offset_ratio ε`` outside the wall (:meth:`ChannelStokeslets.from_graded_walls`).
    The mean pressures are taken ``half_width`` inside the inlet and outlet, where the
    flow is Poiseuille again.
    """
    b, x = half_width, 0.5 * length

    def spacing(points: np.ndarray) -> np.ndarray:
        beyond = np.maximum(np.abs(np.atleast_2d(points)[:, 0]) - fine_half_length, 0.0)
        return np.minimum(fine_spacing + grading * beyond, max(max_spacing, fine_spacing))

    walls_ccw = np.array([[[-x, -b], [x, -b]], [[x, b], [-x, b]]])
    return ChannelStokeslets.from_graded_walls(
        walls_ccw, -x, x, b, spacing=spacing, fine_spacing=fine_spacing, epsilon_ratio=1.0, epsilon_slope=1.0,
        mu=mu, pressure_inset=b, offset_ratio=offset_ratio, force_epsilon=force_epsilon)
