r"""How the cell's forces reach the fluid and the fluid's velocity reaches the cell (Eqs. 56, 62).

Eq. 56 puts the network's drag, the membrane-cortex force (Eqs. 58-59) and
the wall repulsion (Eq. 60) into one Stokes fluid; Eq. 62 moves the membrane
with that fluid.  A *membrane* strategy (:data:`MEMBRANES`, the scenes'
``membrane`` parameter) says where those forces sit as regularized Stokeslets
(its *sources*), how the nodal forces are spread onto them, and how the
fluid's velocity at the sources is gathered back to the nodes; a *closure*
may hold the enclosed area on top.  The interior nodes of the network are
sources of their own drag in every strategy; the strategies differ on the
membrane, the boundary loop.

The leak
--------
The regularized Stokeslet flow is divergence-free (Cortez 2001), so the
fluid's flux through any closed curve is zero.  The membrane is the polygon
of its nodes ``B_j`` (counter-clockwise), and its area changes at

.. math:: \frac{dA}{dt} = \sum_j \mathbf g_j\cdot\mathbf U_j, \qquad
          \mathbf g_j = \frac{\partial A}{\partial \mathbf B_j}
          = \tfrac12\,(y_{j+1} - y_{j-1},\; x_{j-1} - x_{j+1})
          = \oint \varphi_j\,\hat{\mathbf n}\,ds

(:func:`area_gradient`; ``φ_j`` the hat function of node ``j`` on the
polygon): the flux through the polygon of the node velocities interpolated
linearly along each segment.  Its difference from the fluid's own (zero) flux
is fluid that passes through the membrane: the leak, whose net part changes
the area and whose local part (:func:`local_leak`: in through one segment,
out through another) does not.  With every force a blob of size ε at a node
(``nodes``, the paper as printed), ε = 0.4 µm against a node spacing of about
2 µm, the fluid's velocity along a segment is far from linear, and the
cell's area changes by tens of per cent in a transit.

Discretisations
---------------
``nodes``
    The paper as printed: the sources are the nodes, every force is a blob
    at its node, every node moves with the fluid's velocity there (the
    spreading is the identity).
``segments``
    The membrane as a curve that carries a force density.  The boundary
    nodes' forces on the fluid ``F_j`` (the network's share, Eq. 58 times
    ``Δs_j`` and Eq. 60 at the node) are spread as a line density
    interpolated between the nodes, whose integral is ``Σ_j F_j`` (the total
    force and the network's interior are unchanged).  The regularized
    Stokeslet integrated along each segment (the regularized Stokeslet
    segment of Cortez, J. Comput. Phys. 375, 2018, for curves in 3D) is taken
    by the composite trapezoidal rule with ``q`` steps
    (:class:`SegmentMembrane`), converged once the points are closer than ε
    (:func:`points_per_segment`).  Node ``j`` moves with the weighted mean of
    the fluid's velocity over the segments around it, with the same weights:
    the gathering matrix is the transpose of the spreading one,
    ``U = Eᵀ u(E F)``, so the map from nodal forces to nodal velocities,
    ``Eᵀ M E``, is symmetric as the continuum's is.  The velocity along the
    curve is then smooth on the scale of a segment, so the interpolation
    between the nodes follows it, and ε no longer has to match the node
    spacing.

    Eq. 60 acts at the nodes, as in ``nodes``, and its force joins the line
    density.  Evaluated at every quadrature point instead (each carrying its
    share of the membrane's length), it let a node through the wall at
    t = 0.37 s of the λ_T = 2 min transit: the polygon meets a flat wall
    with a corner, so only the chord's first few tenths of a µm on either
    side of the node lie within δ_w, and ``k_rep δ_w`` over them (about
    700 pN/µm at full penetration) is what the network pushes out with;
    Table 1's ``k_rep`` and ``δ_w`` hold a node with its whole ``Δs``.
    The barrier contacts (``contact=barrier``, ``frictionless``:
    :mod:`lagrangian.contact`) act at points along the segments, but their
    forces are collected at the nodes (the hat weights, the barrier's energy's
    nodal gradient, without its part along the membrane for
    ``frictionless``) and spread from
    there with every other nodal force, so that the mobility they act
    through is the one the nodes' gathered velocities see
    (:meth:`lagrangian.cell.CellModel._nodal_forces` has the reason).

Closures (``+traction``, ``+correction``)
----------------------------------------
The cytosol is incompressible and the membrane impermeable (Section 4.1), so
the area is an invariant of the continuum.  A discretisation that leaks can
hold it in two ways, each one scalar per right-hand side solved so that
``dA/dt = Σ_j g_j·U_j = 0``:

``+traction``
    A uniform pressure ``p_c`` inside the cell, the nodal load ``p_c g_j`` of
    a uniform normal traction (``g_j = ∮φ_j n ds``).  The Stokes solve is
    linear, so the flow is ``u = u_0 + p_c u_g`` with ``u_g`` the flow of the
    load alone, and ``p_c = -Σ g·U_0 / Σ g·U_g``: one more right-hand side
    of the same solve
    (:meth:`lagrangian.stokeslets.ChannelStokeslets.velocity_at_force_sets`).
    In the continuum that load drives no flow at all; in the discretisation
    its flow is the discretisation's error, and ``p_c`` multiplies it: at the
    paper's 22 membrane nodes it moved the membrane-only rate of mode 3 by
    more than 2 % (the report's section "The closed membrane").
``+correction``
    A uniform normal velocity ``c n_j`` of the membrane's nodes on top of
    the fluid's, ``c = -Σ g·U / Σ g·n``: the net leak put back where it came
    through, without a force.  Eq. 62 then holds to within ``c``, which is
    the net leak's size: a few tenths of a µm/s for ``segments`` against the
    cell's tens of µm/s in the channel, where the film between the membrane
    and a wall is thinner than ε, and far less for a free cell.
    ``segments+correction`` is the scenes' default.

Either removes the leak's net flux, not its local part, which the runs
measure beside the area (:func:`local_leak`).

Interface (each strategy): ``sources(X)``, ``spread(X, forces)``,
``gather(X, u)``, ``spreading_matrix(X)`` (``None`` for the identity),
``source_nodes`` (which nodes' forces each source depends on, for the
Jacobian's sparsity), ``velocity(fluid, ΔP, X, forces)`` (the gathered
velocities with the closure applied) and ``closure_direction`` (for the
Jacobian's projection).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import scipy.sparse as sp

from lagrangian.ring import following, preceding

__all__ = ["AreaRange", "CLOSURES", "MEMBRANES", "MEMBRANE_DOC", "NodeMembrane", "SegmentMembrane", "area_gradient",
           "interpolation_weights", "local_leak", "make_membrane", "points_per_segment", "polygon_area",
           "polygon_centroid"]


def polygon_area(boundary: np.ndarray) -> float:
    """Area of the closed polygon ``boundary`` (counter-clockwise: positive), µm²."""
    x, y = boundary[:, 0], boundary[:, 1]
    return float(0.5 * np.sum(x * following(y) - following(x) * y))


def polygon_centroid(boundary: np.ndarray) -> np.ndarray:
    """Area centroid of the closed polygon ``boundary`` (counter-clockwise), µm."""
    x, y = boundary[:, 0], boundary[:, 1]
    xn, yn = following(x), following(y)
    cross = x * yn - xn * y
    area = 0.5 * cross.sum()
    return np.array([((x + xn) * cross).sum(), ((y + yn) * cross).sum()]) / (6.0 * area)


class AreaRange:
    """The area inside a membrane over the states it is shown, and its largest ``|A/A0 - 1|``.

    A scene shows it every accepted step (the integrator's ``check``), so
    :attr:`drift` is not limited to the output samples; the samples, which
    are interpolated between the steps, read :meth:`area` and are not
    counted, so the drift does not depend on the output times.
    """

    def __init__(self, loop: np.ndarray, X0: np.ndarray) -> None:
        self.loop = np.asarray(loop)
        self.area0 = self.low = self.high = polygon_area(X0[self.loop])

    def __call__(self, X: np.ndarray) -> float:
        """The area inside the membrane of the node positions ``X`` (µm²), counted in the range."""
        area = polygon_area(X[self.loop])
        self.low, self.high = min(self.low, area), max(self.high, area)
        return area

    def area(self, X: np.ndarray) -> float:
        """The area inside the membrane of ``X`` (µm²), not counted in the range."""
        return polygon_area(X[self.loop])

    @property
    def drift(self) -> float:
        return max(self.high / self.area0 - 1.0, 1.0 - self.low / self.area0)


def area_gradient(boundary: np.ndarray) -> np.ndarray:
    """``g_j = ∂A/∂B_j = ½ (y_{j+1} - y_{j-1}, x_{j-1} - x_{j+1})`` of :func:`polygon_area` (module doc)."""
    after, before = following(boundary), preceding(boundary)
    return 0.5 * np.column_stack([after[:, 1] - before[:, 1], before[:, 0] - after[:, 0]])


def points_per_segment(reference_lengths: np.ndarray, epsilon: float, spacing_ratio: float) -> int:
    """Quadrature points per segment so that none are further apart than ``spacing_ratio`` ε on the
    longest reference segment (at least 1)."""
    return max(1, math.ceil(float(np.max(reference_lengths)) / (spacing_ratio * epsilon) * (1.0 - 1e-12)))


#: The ways to hold the enclosed area (module doc): none, a uniform traction, a normal velocity.
CLOSURES = ("", "traction", "correction")


class NodeMembrane:
    """``nodes``: every force a blob at its node, every node with the fluid there (module doc).

    Parameters
    ----------
    loop : ndarray of int
        The membrane's nodes, counter-clockwise.
    n_nodes : int
        Nodes of the whole network.
    closure : {"", "traction", "correction"}
        How the enclosed area is held, if at all (module doc).
    """

    name = "nodes"

    def __init__(self, loop: np.ndarray, n_nodes: int, closure: str = "") -> None:
        if closure not in CLOSURES:
            raise ValueError(f"unknown closure '{closure}'; expected one of {', '.join(filter(None, CLOSURES))}")
        self.loop = np.asarray(loop)
        self.n_nodes = int(n_nodes)
        self.closure = closure
        self.n_sources = self.n_nodes
        self.source_nodes = sp.identity(self.n_nodes, format="csr", dtype=bool)

    def sources(self, X: np.ndarray) -> np.ndarray:
        return X

    def spread(self, X: np.ndarray, forces: np.ndarray) -> np.ndarray:
        """The forces at the sources: the nodal ones."""
        return forces

    def gather(self, X: np.ndarray, u: np.ndarray) -> np.ndarray:
        return u

    def spreading_matrix(self, X: np.ndarray) -> None:
        """``None``: the spreading is the identity."""
        return None

    def source_matrix(self) -> sp.csr_matrix:
        """``∂S/∂X``, shape ``(2 n_sources, 2 n_nodes)``: how the sources move with the nodes (constant:
        the sources are nodes, or points at fixed fractions of the segments)."""
        return sp.identity(2 * self.n_nodes, format="csr")

    def gather_derivative(self, X: np.ndarray, u: np.ndarray) -> sp.csr_matrix | None:
        """``∂(gather(X, u))/∂X`` at fixed ``u``, or ``None`` where the gathering does not depend on
        ``X`` (here: it is the identity)."""
        return None

    def closure_derivative(self, X: np.ndarray, U: np.ndarray) -> np.ndarray | None:
        r"""``∂U_c/∂X`` at fixed gathered velocities ``U`` of the ``correction`` closure's
        ``U_c = U + c\,\mathbf n``, ``c = -\sum g·U / \sum g·n`` (module doc), shape
        ``(2 n_nodes, 2 n_nodes)``; ``None`` for the other closures (the traction's is left out
        of the Jacobian).  With ``g_i = ½ R (B_{i+1} - B_{i-1})``, ``R`` the quarter turn
        ``(x, y) → (y, -x)``: ``∂(Σ g·U)/∂B_j = ½ Rᵀ (U_{j-1} - U_{j+1})``, ``∂(Σ|g|)/∂B_j =
        ½ Rᵀ (n_{j-1} - n_{j+1})`` and ``∂n_i/∂B_{i±1} = ±(I - n_i n_iᵀ) R / (2|g_i|)``."""
        if self.closure != "correction":
            return None
        B, V = X[self.loop], U[self.loop]
        g = area_gradient(B)
        size = np.hypot(g[:, 0], g[:, 1])
        n = g / size[:, None]
        R = np.array([[0.0, 1.0], [-1.0, 0.0]])
        flux, length = float(np.sum(g * V)), float(size.sum())
        c = -flux / length
        d_flux = 0.5 * (preceding(V) - following(V)) @ R  # rows: Rᵀ v = v R
        d_length = 0.5 * (preceding(n) - following(n)) @ R
        dc = (-d_flux / length + flux * d_length / length**2).ravel()  # over the loop's coordinates
        nb = len(self.loop)
        J = np.zeros((2 * nb, 2 * nb))
        J += np.outer(n.ravel(), dc)
        projector = (np.eye(2)[None] - n[:, :, None] * n[:, None, :]) / size[:, None, None] @ (0.5 * R)
        for i in range(nb):
            for j, sign in (((i + 1) % nb, 1.0), ((i - 1) % nb, -1.0)):
                J[2 * i:2 * i + 2, 2 * j:2 * j + 2] += sign * c * projector[i]
        out = np.zeros((2 * self.n_nodes, 2 * self.n_nodes))
        coords = (2 * self.loop[:, None] + np.arange(2)).ravel()
        out[np.ix_(coords, coords)] = J
        return out

    def pressure_load(self, X: np.ndarray) -> np.ndarray:
        """The nodal load of a unit pressure inside the membrane, ``g_j`` at its nodes
        (:func:`area_gradient`), zero inside, shape ``(n_nodes, 2)``."""
        load = np.zeros((self.n_nodes, 2))
        load[self.loop] = area_gradient(X[self.loop])
        return load

    def normals(self, X: np.ndarray) -> np.ndarray:
        """The unit outward normal ``g_j/|g_j|`` at the membrane's nodes, zero inside."""
        load = self.pressure_load(X)
        load[self.loop] /= np.hypot(load[self.loop, 0], load[self.loop, 1])[:, None]
        return load

    def velocity(self, fluid, pressure_drop: float, X: np.ndarray, forces: np.ndarray
                 ) -> tuple[np.ndarray, float, float]:
        """The fluid's velocity gathered to the nodes under the nodal ``forces`` spread to the
        sources, with the closure's pressure ``p_c`` (Pa) and normal speed ``c`` (µm/s), each 0
        unless it is the closure (module doc).

        ``fluid`` is a :class:`~lagrangian.stokeslets.ChannelStokeslets` or a
        :class:`~lagrangian.free_space.FreeSpaceStokeslets`; ``forces`` has shape ``(n_nodes, 2)``
        and does not include ``p_c``'s load (``p_c`` times :meth:`pressure_load`).
        """
        sources = self.sources(X)
        at_sources = self.spread(X, forces)
        if not self.closure:
            u, _ = fluid.velocity_at_forces(pressure_drop, sources, at_sources)
            return self.gather(X, u), 0.0, 0.0
        load = self.pressure_load(X)
        if self.closure == "traction":
            u, u_load = fluid.velocity_at_force_sets([pressure_drop, 0.0], sources,
                                                     np.stack([at_sources, self.spread(X, load)]))
            U, U_load = self.gather(X, u), self.gather(X, u_load)
            pressure = -float(np.sum(load * U)) / float(np.sum(load * U_load))
            return U + pressure * U_load, pressure, 0.0
        u, _ = fluid.velocity_at_forces(pressure_drop, sources, at_sources)
        U, speed = self.corrected(X, self.gather(X, u))
        return U, 0.0, speed

    def corrected(self, X: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, float]:
        """The gathered velocities ``U`` with the ``correction`` closure's normal speed ``c`` added
        (``U`` itself and 0 without a closure), and ``c``: linear in ``U``, so the closed flow of a
        sum of loads is the sum of their closed flows (:mod:`lagrangian.comoving` takes two at once)."""
        if self.closure == "traction":
            raise ValueError("the traction closure's pressure is solved from the whole flow, not load by load")
        if not self.closure:
            return U, 0.0
        load, normals = self.pressure_load(X), self.normals(X)
        speed = -float(np.sum(load * U)) / float(np.sum(load * normals))
        return U + speed * normals, speed

    def closure_direction(self, X: np.ndarray, flow_of: Callable[[np.ndarray], np.ndarray]) -> np.ndarray | None:
        """How the closure changes the nodes' velocities per unit multiplier, flat ``(2 n_nodes,)``:
        the load's flow ``flow_of(spread(load))`` for ``traction`` (``flow_of`` the gathered mobility's
        product with the sources' forces), the normals for ``correction``, ``None`` without a closure
        (the Jacobian's projection, :mod:`lagrangian.cell`)."""
        if self.closure == "traction":
            return flow_of(self.spread(X, self.pressure_load(X)).ravel())
        if self.closure == "correction":
            return self.normals(X).ravel()
        return None


def interpolation_weights(t: np.ndarray, interpolation: str) -> np.ndarray:
    """Weights of nodes ``j-1, j, j+1, j+2`` at the parameters ``t`` of segment ``j``, shape ``(len(t), 4)``.

    ``linear``: the hat functions, ``(0, 1 - t, t, 0)``.  ``cubic``: the
    Catmull-Rom spline (the cubic Hermite interpolant with central-difference
    slopes, Keys 1981), which passes through the nodes, is exact for
    quadratics on equal spacing and damps a mode of ``m`` nodes per
    wavelength by ``O((2π/m)^4)`` where the hats damp it by ``sinc²(π/m)``.
    Both sum to one at every ``t``.
    """
    t = np.asarray(t, dtype=float)
    if interpolation == "linear":
        return np.column_stack([np.zeros_like(t), 1.0 - t, t, np.zeros_like(t)])
    if interpolation == "cubic":
        t2, t3 = t * t, t * t * t
        return 0.5 * np.column_stack([-t + 2.0 * t2 - t3, 2.0 - 5.0 * t2 + 3.0 * t3, t + 4.0 * t2 - 3.0 * t3,
                                      t3 - t2])
    raise ValueError(f"unknown interpolation '{interpolation}'; expected linear or cubic")


class SegmentMembrane(NodeMembrane):
    r"""``segments``: the membrane's forces as a line density along its segments (module doc).

    The quadrature is the composite trapezoidal rule with ``q`` equal steps
    on each segment: segment ``j`` carries the points ``t_k = k/q``,
    ``k = 0 … q-1``, of which ``k = 0`` is node ``j`` itself; their weights
    are ``w = L_j/q`` between the nodes and ``(L_{j-1} + L_j)/(2q)`` at
    node ``j`` (current lengths).  The density at a point is interpolated
    from the nodal densities ``f_i = F_i/D_i`` of the nodes around it with
    the weights ``W`` of :func:`interpolation_weights`, and

    .. math:: D_i = \sum_q w_q W_{qi}

    is the length the rule gives node ``i`` (``Δs_i`` for the hats), so that
    the points' forces ``F_q = w_q Σ_i W_{qi} F_i/D_i`` sum to ``Σ_i F_i``
    exactly.  Node ``i`` then moves with ``(1/D_i) Σ_q w_q W_{qi} u_q``, the
    same weights transposed.  The sources lie on the chords, which the
    interpolating curve leaves by at most the sagitta ``h²/(8R)`` (0.08 µm at
    the paper's spacing, a fifth of the channel's ε).  With ``q = 1`` the sources are the nodes, each
    carrying its own force, and the strategy is ``nodes``.

    ``interpolation = "cubic"`` is what the scenes use: at the paper's 22
    membrane nodes the hats lose ``sinc²(nπ/N)`` of a mode-``n`` force in the
    spreading and as much again in the gathering (the tests measure both
    against that figure); the cubic loses a fifth as much.

    Parameters
    ----------
    loop : ndarray of int
        The membrane's nodes, counter-clockwise.
    n_nodes : int
        Nodes of the whole network.
    points : int
        Quadrature points per segment, its start node included (:func:`points_per_segment`).
    closure : {"", "traction", "correction"}
        How the enclosed area is held (:class:`NodeMembrane`).
    interpolation : {"cubic", "linear"}
        The density between the nodes (:func:`interpolation_weights`).
    """

    name = "segments"

    def __init__(self, loop: np.ndarray, n_nodes: int, points: int, closure: str = "",
                 interpolation: str = "cubic") -> None:
        super().__init__(loop, n_nodes, closure)
        if points < 1:
            raise ValueError(f"a segment needs at least one quadrature point, got {points}")
        self.q = int(points)
        self.interpolation = interpolation
        self.t = np.arange(self.q) / self.q
        interior = np.ones(self.n_nodes, dtype=bool)
        interior[self.loop] = False
        self.interior = np.flatnonzero(interior)
        nb = len(self.loop)
        n_points = nb * self.q
        self.n_sources = len(self.interior) + n_points
        # Point (j, k) takes nodes j-1 .. j+2 of the loop (positions in the loop), weights W.
        segment = np.repeat(np.arange(nb), self.q)
        self._around = (segment[:, None] + np.arange(-1, 3)[None, :]) % nb
        self._W = np.tile(interpolation_weights(self.t, interpolation), (nb, 1))
        self._at_node = np.arange(nb) * self.q
        # Source -> the nodes whose forces it carries: an interior node its own; a point of
        # segment j the four nodes of its weights, whose lengths D reach two nodes further
        # (the nodes' own reach adds their membrane neighbours).
        wide = (segment[:, None] + np.arange(-2, 4)[None, :]) % nb
        rows = np.concatenate([np.arange(len(self.interior)),
                               np.repeat(len(self.interior) + np.arange(n_points), wide.shape[1])])
        cols = np.concatenate([self.interior, self.loop[wide].ravel()])
        self.source_nodes = sp.csr_matrix((np.ones(len(rows), dtype=bool), (rows, cols)),
                                          shape=(self.n_sources, self.n_nodes))

    def _weights(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The points' quadrature weights ``w`` (shape ``(n_points,)``) and the nodes' lengths
        ``D`` (shape ``(n_loop,)``) at ``X`` (class doc)."""
        B = X[self.loop]
        e = following(B) - B
        L = np.hypot(e[:, 0], e[:, 1])
        w = np.repeat(L / self.q, self.q)
        w[self._at_node] = 0.5 * (L + preceding(L)) / self.q
        D = np.bincount(self._around.ravel(), weights=(w[:, None] * self._W).ravel(), minlength=len(B))
        return w, D

    def sources(self, X: np.ndarray) -> np.ndarray:
        """The interior nodes, then ``q`` points on each segment (segment by segment, its start
        node first)."""
        B = X[self.loop]
        e = following(B) - B
        on_segments = B[:, None, :] + self.t[None, :, None] * e[:, None, :]
        return np.concatenate([X[self.interior], on_segments.reshape(-1, 2)])

    def spread(self, X: np.ndarray, forces: np.ndarray) -> np.ndarray:
        """The interior nodes' forces, then each quadrature point's share of the line density
        (class doc)."""
        w, D = self._weights(X)
        f = forces[self.loop] / D[:, None]
        on_segments = w[:, None] * np.einsum("qa,qad->qd", self._W, f[self._around])
        return np.concatenate([forces[self.interior], on_segments])

    def gather(self, X: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Interior nodes: their own velocity; membrane node ``i``: the weighted mean
        ``(1/D_i) Σ_q w_q W_qi u_q`` (the transpose of :meth:`spread`)."""
        w, D = self._weights(X)
        n_interior = len(self.interior)
        weighted = (w[:, None] * self._W)[:, :, None] * u[n_interior:, None, :]
        U = np.empty((self.n_nodes, 2))
        U[self.interior] = u[:n_interior]
        for d in range(2):
            U[self.loop, d] = np.bincount(self._around.ravel(), weights=weighted[..., d].ravel(),
                                          minlength=len(D)) / D
        return U

    def spreading_matrix(self, X: np.ndarray) -> sp.csr_matrix:
        """``E``, shape ``(2 n_sources, 2 n_nodes)``, with ``spread(X, F).ravel() = E F.ravel()``;
        ``gather(X, u).ravel() = Eᵀ u.ravel()``."""
        w, D = self._weights(X)
        n_interior = len(self.interior)
        point_rows = n_interior + np.repeat(np.arange(len(w)), 4)
        rows = np.concatenate([np.arange(n_interior), point_rows])
        cols = np.concatenate([self.interior, self.loop[self._around].ravel()])
        values = np.concatenate([np.ones(n_interior), (w[:, None] * self._W / D[self._around]).ravel()])
        E = sp.csr_matrix((values, (rows, cols)), shape=(self.n_sources, self.n_nodes))
        return sp.kron(E, sp.identity(2), format="csr")

    def source_matrix(self) -> sp.csr_matrix:
        """``∂S/∂X`` (:meth:`NodeMembrane.source_matrix`): the interior nodes, then each point
        ``(1 - t) B_j + t B_{j+1}``."""
        nb, n_interior = len(self.loop), len(self.interior)
        segment = np.repeat(np.arange(nb), self.q)
        t = np.tile(self.t, nb)
        rows = np.concatenate([np.arange(n_interior), np.repeat(n_interior + np.arange(nb * self.q), 2)])
        cols = np.concatenate([self.interior, np.column_stack([self.loop[segment],
                                                               self.loop[(segment + 1) % nb]]).ravel()])
        values = np.concatenate([np.ones(n_interior), np.column_stack([1.0 - t, t]).ravel()])
        S = sp.csr_matrix((values, (rows, cols)), shape=(self.n_sources, self.n_nodes))
        return sp.kron(S, sp.identity(2), format="csr")

    def gather_derivative(self, X: np.ndarray, u: np.ndarray) -> sp.csr_matrix:
        """``∂(gather(X, u))/∂X`` at fixed ``u`` (:meth:`NodeMembrane.gather_derivative`): the weights
        change with the segments' lengths.  A node's weights reach the lengths of the segments three
        nodes around it, so grouped forward differences give it (:class:`lagrangian.rates.GroupedDifferences`)."""
        from lagrangian.rates import GroupedDifferences

        if getattr(self, "_gather_differences", None) is None:
            nb = len(self.loop)
            offsets = np.arange(-3, 4)
            rows = np.repeat(self.loop, len(offsets))
            cols = self.loop[(np.arange(nb)[:, None] + offsets[None, :]) % nb].ravel()
            links = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(self.n_nodes, self.n_nodes))
            self._gather_differences = GroupedDifferences(sp.kron(links, np.ones((2, 2)), format="csc"))
        shape = X.shape
        return self._gather_differences(lambda v: self.gather(v.reshape(shape), u).ravel(), X.ravel()).tocsr()


#: Every membrane strategy, ``discretisation[+closure]``: ``nodes`` is the paper as printed.
MEMBRANES = {f"{name}{'+' + closure if closure else ''}": (cls, closure)
             for name, cls in (("nodes", NodeMembrane), ("segments", SegmentMembrane)) for closure in CLOSURES}

MEMBRANE_DOC = ("how the membrane's forces reach the fluid (lagrangian.spreading): nodes (the paper: a blob at "
                "each node; the fluid passes between them) or segments (a line density along the segments); "
                "+traction holds the enclosed area by a uniform pressure, +correction by a uniform normal "
                "velocity that returns the net leak")


def make_membrane(name: str, loop: np.ndarray, n_nodes: int, points: int = 1) -> NodeMembrane:
    """The strategy ``name`` of :data:`MEMBRANES`; ``points`` per segment for ``segments``."""
    if name not in MEMBRANES:
        raise ValueError(f"unknown membrane '{name}'; expected one of {', '.join(MEMBRANES)}")
    cls, closure = MEMBRANES[name]
    if cls is SegmentMembrane:
        return SegmentMembrane(loop, n_nodes, points, closure)
    return NodeMembrane(loop, n_nodes, closure)


def local_leak(velocity, boundary: np.ndarray, node_velocity: np.ndarray, samples: int = 32) -> np.ndarray:
    r"""The fluid's flux through each segment of the membrane relative to the segment's own motion.

    For segment ``j`` (from node ``j`` to ``j + 1``, outward normal ``n_j``,
    length ``L_j``), :math:`q_j = \int (\mathbf u - \mathbf U_{lin})\cdot\mathbf n_j\,ds`
    by the ``samples``-point midpoint rule, with ``u`` the fluid's velocity
    (``velocity(points)``) and ``U_lin`` the node velocities interpolated
    linearly: fluid that crosses the membrane (µm²/s).  ``Σ_j q_j = -dA/dt``
    (the fluid's flux through the closed polygon is zero); ``Σ_j |q_j|`` also
    counts fluid that enters through one side and leaves through another,
    which an area constraint does not remove.
    """
    e = following(boundary) - boundary
    normal = np.column_stack([e[:, 1], -e[:, 0]])  # outward, times L_j, for a counter-clockwise loop
    t = (np.arange(samples) + 0.5) / samples
    points = boundary[:, None, :] + t[None, :, None] * e[:, None, :]
    u = np.asarray(velocity(points.reshape(-1, 2))).reshape(len(boundary), samples, 2)
    U = (1.0 - t)[None, :, None] * node_velocity[:, None, :] + t[None, :, None] * following(node_velocity)[:, None, :]
    return np.einsum("jkd,jd->j", u - U, normal) / samples
