r"""Stokes flow in the stepped microfluidic channel (paper Section 4.2, Eqs. 64-67).

The fluid alone, before any cell goes through it: no-slip top and bottom
walls and step faces, a Poiseuille profile :math:`\mathbf u = u_{max}(1 -
y^2/R^2, 0)` of unknown amplitude at the inlet and outlet (Eq. 64), and the
mean pressure drop :math:`\Delta P = \bar p_{inlet} - \bar p_{outlet}` over
those lines (Eq. 67, read with the sign that drives the flow toward the
outlet), in

.. math:: \mu\Delta\mathbf u - \nabla p + \mathbf f = 0, \qquad \nabla\cdot\mathbf u = 0,

where :math:`\mathbf f = \sum_k \mathbf f_k\phi_\varepsilon(\mathbf x - \mathbf x_k)` is
either zero (``load=none``) or a ring of regularized forces standing in for
a cell (``load=ring``).  The geometry is :class:`comparisons.geometry.ChannelGeometry`.

Exact solution: with ``narrow_width = height`` the channel is straight and
the flow is plane Poiseuille, :math:`u_{max} = \Delta P R^2/(2\mu L)` with
``L`` the inlet-to-outlet length; then ``errors`` holds ``u_max_rel``.

Units: lengths in µm, pressure in Pa (= pN/µm²), viscosity in Pa·s, time in
s (so velocities in µm/s); the model is two-dimensional, so the regularized
forces are per unit depth, in pN/µm.

Methods
-------
``lagrangian``
    Regularized Stokeslets (:mod:`lagrangian.stokeslets`): wall points every
    ``wall_spacing``, blob size ``ε = epsilon_ratio × wall_spacing``, the wall
    points moved ``wall_offset_ratio × ε`` outward, the mean pressures on
    Gauss lines ``pressure_inset`` inside the inlet and outlet.  Choices and
    their measurements:

    * ``epsilon_ratio = 1``: between points a regularized wall leaks, the
      more the smaller ``ε/h``.  In the stepped channel at ``h = 0.4`` the
      flux lost through the upstream walls is 6.2 %, 0.42 % and < 0.01 % for
      ``ε/h`` = 0.5, 1 and 2; at ``h = 0.2``, 3.2 %, 0.22 %, < 0.01 %.
    * ``wall_offset_ratio = 0.3``: a regularized wall acts a fraction of ``ε``
      inside its points, which narrows the channel (flow ~ width³ in the
      narrow section): in the straight channel (``ε = h``) ``u_max`` is
      2.4 %, 1.2 %, 0.69 % low at ``h`` = 0.8, 0.4, 0.2 with the points on the
      wall, and +0.06 %, +0.02 %, -0.03 % with them 0.3 ε outside it (0.35 ε:
      +0.49 %, +0.23 %, +0.08 %).
    * ``pressure_inset = R/2``: on the inlet line itself the pressure is the
      mean of the two sides of the force layer that imposes the profile
      (outside the channel it is not the inlet pressure), which more than
      doubles ``u_max`` (+130 % in the straight channel).  Inside, the
      pressure is that of fully developed Poiseuille flow, whose gradient
      ``-2 μ u_max / R²`` carries it back to the line
      (:class:`lagrangian.stokeslets.PressureLine`).  In the stepped channel
      ``u_max`` moves by 0.1 % over insets of R/8 to R (against the FEM:
      -0.15 %, -0.20 %, -0.20 %, -0.25 % at 2.75, 5.5, 11, 22 µm); without
      the gradient correction an inset of R/2 would add +8.4 % (the FEM's own
      lines moved 11 µm inward).
    * The kernels stay numpy: for a new force set the velocity sums at the
      system points cost less than the LU solve, so a compiled kernel could
      save at most about a third of a solve (``pvcell bench --only
      channel-solve`` times the whole solve).
    * ``mirror_solve = true``: the channel is symmetric about its axis, and
      its system splits into a symmetric and an antisymmetric half of half
      the unknowns each, factorised apart (:mod:`lagrangian.mirror`): a
      quarter of the whole LU's work, half of each solve's, and a quarter of
      the far field's solve with its corridor's near points (a pair of
      mirror points' columns come from the same two half solves).  Exact to
      round-off: the points are snapped to exact mirror images (they were
      to 1e-14 µm), and a solve agrees with the whole LU's to 1e-11 of its
      size (``tests/lagrangian/test_mirror.py``).  On the converged ladder's
      finest walls (8,517 unknowns) the walls' set-up was half of a
      transit (``docs/benchmarks.md``); ``pvcell bench --only
      channel-transit-2min-resolved-dense-walls --only
      channel-transit-2min-resolved`` measures what the halves save.
      ``false``: one LU of the whole, the design before.
    * ``far_field_tolerance = 1e-10``, ``far_field_distance = 8``: the
      exchange with immersed forces (the cell's right-hand side and its
      Jacobian's mobility, :meth:`ChannelStokeslets.velocity_at_forces` and
      :meth:`~ChannelStokeslets.mobility`) compresses the channel points at
      least 8 µm from the corridor ``x_inlet + 8 ≤ x ≤ x_outlet - 8``,
      ``|y| ≤ R - 8`` (the wide sections' walls and the inlet and outlet
      lines, 666 of 1,078 points of the cell's channel): their coupling to any
      force in the corridor has rank 349 to 1e-10
      (:class:`lagrangian.stokeslets.FarFieldExchange`, the far walls'
      Schur complement eliminated once).  A right-hand side then sums the
      Stokeslets over 576 points instead of 1,078 and multiplies by a
      1,154-square matrix instead of solving with 2,157 unknowns (a sixth of
      the memory the solve streams); a Jacobian's mobility is one product of
      that matrix with 132 columns instead of a 132-column triangular solve
      (a third of the operations, in double precision).  The velocities
      differ from the exact exchange's by 1e-10 to 2e-9 of their size; forces
      outside the corridor take the exact exchange.  ``solve`` stays exact,
      so this scene's ``u_max``, flow rate and probes, and the cell's FEM
      snapshot check, are the exact exchange's.  ``far_field_tolerance = 0``
      is the exact exchange everywhere (the ``-baseline`` benchmarks).
    * Measured and not kept (issue 18's candidates):

      - graded walls (``wall_grading > 0``: spacing growing from
        ``wall_spacing`` at ``wall_fine_distance`` from the narrow section
        and the inlet and outlet lines to ``wall_spacing_max``, ε following
        it): fewer points (2,157 unknowns to 905-1,393), but the wall's leak
        and offset change with ε/h where the spacing changes, and ``u_max``
        leaves its band.  Stepped ``u_max`` against the FEM (load none, ring),
        flow rate, straight-channel ``u_max`` error, with ε = h: +6.1 %,
        +6.4 %, -0.21 %, 0.38 % (g = 0.25 to 2 µm, lines graded too); lines
        kept fine and ε growing twice as fast as h beyond the fine spacing
        (the defaults of ``far_epsilon_ratio`` and the line distance):
        +0.35 %, +0.46 %, -0.78 %, 0.20 %; ε three times as fast: -1.9 %,
        -1.8 %, -2.6 %, 1.1 %.  Today's: -0.20 %, -0.12 %, -1.05 %, 0.018 %.
      - single-precision LU factors with one step of refinement: the
        residual needs the double-precision matrix, whose product streams
        the same memory as the double solve, so the pair cannot beat it; the
        compressed exchange removes most of that matrix instead.
      - the compressed matrix rounded to single precision for the Jacobian:
        1.7e-4 from the exact mobility (the single-precision LU's is 2e-6),
        the cancellation near a wall that ruled out the explicit inverse.
      - a coarser channel (wall spacing 0.8 µm) for the Jacobian's mobility
        only, the right-hand side exact: the λ_T = 2 min membrane crossed the
        narrow section's wall at t = 5.0 s.
      - batching the stages' solves: BDF's Newton iterations are sequential,
        one new state each.

``fem``
    Taylor–Hood P2/P1 on a gmsh mesh graded toward the four re-entrant
    corners (size ``fem_corner_size`` there, growing to ``fem_mesh_size`` over
    5 µm), ``u_max`` from the pressure-drop condition (:mod:`pvfem.channel`).
    The corner singularity limits uniform meshes to order 1.09; with corner
    size 1e-3 µm the u_max order is 3.5-4 and the default mesh (~1e5 DOFs) is
    within 5e-7 relative of the converged u_max = 34.73372 µm/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from comparisons.geometry import ChannelGeometry
from comparisons.params import InputError, param
from comparisons.registry import Frame, RunResult, Scene, register
from lagrangian.stokeslets import ChannelStokeslets

LOADS = ("none", "ring")
#: Distance (µm) over which the FEM mesh grows from its corner (or blob) size to fem_mesh_size.
FEM_GRADING_DISTANCE = 5.0


@dataclass(frozen=True)
class ChannelParams:
    """The channel, its fluid and both methods' discretisations: shared by every scene in it.

    The paper's Table 1 where it gives a value; the rest are the choices of
    the module docstring.
    """

    height: float = param(44.0, unit="µm", doc="height 2R of the wide sections (Table 1)", positive=True)
    narrow_width: float = param(12.6, unit="µm", doc="width w of the narrow section (Table 1)", positive=True)
    narrow_length: float = param(51.0, unit="µm", doc="length of the narrow section (Section 4.4)", positive=True)
    inlet_length: float = param(44.0, unit="µm", doc="length of the upstream wide section", positive=True)
    outlet_length: float = param(44.0, unit="µm", doc="length of the downstream wide section", positive=True)
    corner_radius: float = param(0.0, unit="µm", doc="radius of the four re-entrant corners (0: sharp)")
    mu: float = param(0.5, unit="Pa·s", doc="fluid viscosity μ (Table 1)", positive=True)
    pressure_drop: float = param(190.0, unit="Pa", doc="mean pressure drop p_inlet - p_outlet (Table 1)")
    epsilon_ratio: float = param(
        1.0, doc="blob size ε over the wall spacing (module doc: wall leak against ε/h)", positive=True
    )
    wall_spacing: float = param(0.4, unit="µm", doc="largest distance between wall points (~1,000 points)",
                                positive=True, methods=("lagrangian",))
    wall_offset_ratio: float = param(0.3, doc="wall points moved this many ε outside the wall (module doc)",
                                     methods=("lagrangian",))
    pressure_inset: float = param(11.0, unit="µm", doc="mean pressures evaluated this far inside the inlet/outlet",
                                  positive=True, methods=("lagrangian",))
    wall_grading: float = param(0.0, doc="growth of the wall spacing per µm from the narrow section (0: uniform; "
                                         "module doc)", methods=("lagrangian",))
    wall_fine_distance: float = param(2.0, unit="µm", doc="the spacing stays wall_spacing this close to the "
                                                          "narrow section", methods=("lagrangian",))
    wall_spacing_max: float = param(2.0, unit="µm", doc="largest wall spacing of graded walls",
                                    positive=True, methods=("lagrangian",))
    # Both methods: the cell scene's fem check reruns the Stokeslet transit (channel-flow's
    # fem ignores them, as it has no moving forces).
    far_field_tolerance: float = param(1e-10, doc="relative accuracy of the compressed far walls in the exchange "
                                                  "with moving forces (0: exact; module doc)")
    mirror_solve: bool = param(True, doc="factorise the walls' system as its halves symmetric and antisymmetric "
                                         "about the axis (lagrangian.mirror); false: one LU of the whole system",
                               methods=("lagrangian",))
    far_field_distance: float = param(8.0, unit="µm", doc="a channel point is far when this far from the "
                                                          "corridor of the forces (module doc)", positive=True)
    far_epsilon_ratio: float = param(2.0, doc="graded walls: ε grows this much per µm of spacing beyond "
                                              "wall_spacing (module doc: leak)", positive=True,
                                     methods=("lagrangian",))
    fem_mesh_size: float = param(1.0, unit="µm", doc="element size away from the corners", positive=True,
                                 methods=("fem",))
    fem_corner_size: float = param(
        1e-3, unit="µm", positive=True, methods=("fem",),
        doc="element size at the re-entrant corners (fixed, not a ratio: it sets the error floor, pvfem.channel)",
    )

    @property
    def geometry(self) -> ChannelGeometry:
        return ChannelGeometry(self.height, self.narrow_width, self.narrow_length,
                               self.inlet_length, self.outlet_length, self.corner_radius)

    @property
    def epsilon(self) -> float:
        """Blob size ε of every regularized force (µm)."""
        return self.epsilon_ratio * self.wall_spacing

    def validate(self, method: str) -> None:
        try:
            self.geometry
        except ValueError as error:
            raise InputError(str(error)) from None
        if method == "lagrangian" and self.wall_spacing >= self.narrow_width:
            raise InputError(
                f"wall_spacing = {self.wall_spacing} µm must be smaller than narrow_width = {self.narrow_width} µm"
            )
        if method == "fem" and self.fem_corner_size > self.fem_mesh_size:
            raise InputError(f"fem_corner_size = {self.fem_corner_size} is larger than fem_mesh_size = "
                             f"{self.fem_mesh_size}")

    def wall_spacing_at(self, points: np.ndarray) -> np.ndarray:
        """The wall spacing field ``h(x) = min(h_max, h + g max(0, d(x) - d_fine))``, with ``d``
        the distance from the narrow section or the inlet or outlet line, whichever is nearer
        (module doc)."""
        g = self.geometry
        d = np.minimum(g.narrow_distance(points),
                       np.minimum(np.abs(points[:, 0] - g.x_inlet), np.abs(points[:, 0] - g.x_outlet)))
        return np.minimum(max(self.wall_spacing_max, self.wall_spacing),
                          self.wall_spacing + self.wall_grading * np.maximum(d - self.wall_fine_distance, 0.0))

    def walls_key(self) -> tuple:
        """What decides :meth:`stokeslets`' system: every field but :data:`NOT_WALLS`'."""
        return tuple((f.name, getattr(self, f.name)) for f in fields(ChannelParams) if f.name not in NOT_WALLS)

    def stokeslets(self, force_epsilon: float | None = None, backend: str = "numba") -> ChannelStokeslets:
        """The factorised regularized-Stokeslet channel of these parameters (module doc);
        external forces get ``force_epsilon`` (by default the walls' ``ε``), and its kernels are
        ``backend``'s (:class:`lagrangian.stokeslets.ChannelStokeslets`).  A new one at every
        call: :func:`shared_stokeslets` keeps one for the runs that follow."""
        g = self.geometry
        channel = self._stokeslets(force_epsilon, backend)
        if self.far_field_tolerance > 0.0:
            R, D = g.half_height, self.far_field_distance
            channel.compress_far_field((g.x_inlet + D, g.x_outlet - D, -R + D, R - D), D, self.far_field_tolerance)
        return channel

    def _stokeslets(self, force_epsilon: float | None, backend: str) -> ChannelStokeslets:
        g = self.geometry
        if self.wall_grading > 0.0:
            return ChannelStokeslets.from_graded_walls(
                g.wall_segments(), g.x_inlet, g.x_outlet, g.half_height, spacing=self.wall_spacing_at,
                fine_spacing=self.wall_spacing, epsilon_ratio=self.epsilon_ratio, mu=self.mu, pressure_inset=self.pressure_inset,
                offset_ratio=self.wall_offset_ratio, epsilon_slope=self.far_epsilon_ratio,
                force_epsilon=self.epsilon if force_epsilon is None else force_epsilon, backend=backend,
                mirror=self.mirror_solve,
            )
        return ChannelStokeslets.from_walls(
            g.wall_segments(), g.x_inlet, g.x_outlet, g.half_height, wall_spacing=self.wall_spacing,
            epsilon=self.epsilon, mu=self.mu, pressure_inset=self.pressure_inset,
            wall_offset=self.wall_offset_ratio * self.epsilon, force_epsilon=force_epsilon, backend=backend,
            mirror=self.mirror_solve,
        )


#: The fields of :class:`ChannelParams` that its walls' system does not depend on: the drive is a
#: right-hand side, the two ``fem_`` sizes the other method's mesh.
NOT_WALLS = ("pressure_drop", "fem_mesh_size", "fem_corner_size")

#: How many channels :func:`shared_stokeslets` keeps, the last asked for.
SHARED_CHANNELS = 3
#: The channels :func:`shared_stokeslets` keeps, under their keys, the last asked for last.
_SHARED: dict[tuple, ChannelStokeslets] = {}


def shared_stokeslets(p: ChannelParams, force_epsilon: float | None = None) -> ChannelStokeslets:
    """``p.stokeslets(force_epsilon)``, kept in this process for the next run with the same walls.

    The system of Eqs. 65-67 and its far-field exchange depend on the walls
    (:meth:`ChannelParams.walls_key`) and the forces' ``ε``, not on the drive,
    the cell or its model; building them is most of a transit's set-up, and
    at the finest walls of the converged ladder (ε = 0.1 µm, 8,517 unknowns)
    about a fifth of the transit (``pvcell bench --only
    channel-transit-2min-resolved --only channel-transit-2min-resolved-shared-walls``
    measures what it saves).  The report's pool and a sweep's workers run
    transits of the same walls one after another, and each takes the
    factors the last one made.

    A run does not change its channel: the far field and the single-precision
    factors are made on first use, and made the same way every time (the
    decomposition's seed is fixed: :class:`lagrangian.stokeslets.FarFieldExchange`).
    So a run on a kept channel gives the same numbers, to the bit, as one on
    a new channel (``tests/comparisons/test_channel.py``).  The tiles of the far
    field (:meth:`lagrangian.far_field.FarFieldExchange.tile`) are kept with it.

    :data:`SHARED_CHANNELS` channels are kept, the last asked for: the report's
    queue goes walls by walls, but its sections' runs on the converged ladder's
    three finest walls come back to each, and a worker that let the finest go
    made it again (its factors, corridor and tiles, about half a minute).  At
    the finest walls a channel takes about 0.3 GB of factors (0.6 GB as one LU of
    the whole, ``mirror_solve = false``), its corridor's ``T`` 0.1 GB and its
    tiles about as much again; the others a fraction of that.
    """
    key = (p.walls_key(), force_epsilon)
    if key in _SHARED:
        _SHARED[key] = _SHARED.pop(key)  # the last asked for, last
    else:
        while len(_SHARED) >= SHARED_CHANNELS:  # before the new one is made: at most that many in memory
            del _SHARED[next(iter(_SHARED))]
        _SHARED[key] = p.stokeslets(force_epsilon)
    return _SHARED[key]


def forget_shared_stokeslets() -> None:
    """Drop the channels :func:`shared_stokeslets` keeps (the next run builds its own)."""
    _SHARED.clear()


@dataclass(frozen=True)
class ChannelFlowParams(ChannelParams):
    """Parameters of the channel-flow scene: the channel and an optional ring load standing in for a cell."""

    load: str = param("none", doc="regularized forces in the channel: none, or a ring standing in for a cell",
                      choices=LOADS)
    ring_x: float = param(-22.0, unit="µm", doc="ring centre x (default: middle of the upstream section)")
    ring_y: float = param(0.0, unit="µm", doc="ring centre y")
    ring_radius: float = param(8.0, unit="µm", doc="ring radius (the cell's R0, Table 1)", positive=True)
    ring_points: int = param(32, doc="number of forces on the ring", positive=True)
    ring_tension: float = param(
        400.0, unit="pN/µm", doc="inward force per unit length γ/R0 · ds of a membrane at tension γ (Table 1)"
    )
    ring_net_force: float = param(-200.0, unit="pN/µm", doc="net force along x, shared equally by the ring points")

    def validate(self, method: str) -> None:
        super().validate(method)
        geometry = self.geometry
        if self.load == "ring":
            points, _ = self.ring()
            # The blob must sit well inside: a few ε from every wall and from the inlet and outlet.
            outside = ~geometry.contains(points, margin=3.0 * self.epsilon)
            if outside.any() or points[:, 0].min() < geometry.x_inlet + 3 * self.epsilon or \
                    points[:, 0].max() > geometry.x_outlet - 3 * self.epsilon:
                k = int(np.flatnonzero(outside)[0]) if outside.any() else 0
                raise InputError(
                    f"ring force {k} at ({points[k, 0]:.3g}, {points[k, 1]:.3g}) µm is outside the channel or "
                    f"within 3 ε = {3 * self.epsilon:.3g} µm of a wall; move or shrink the ring"
                )

    def ring(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions and forces (pN/µm) of the ring load."""
        theta = 2.0 * math.pi * np.arange(self.ring_points) / self.ring_points
        radial = np.column_stack([np.cos(theta), np.sin(theta)])
        points = np.array([self.ring_x, self.ring_y]) + self.ring_radius * radial
        ds = 2.0 * math.pi * self.ring_radius / self.ring_points
        forces = -self.ring_tension * ds / self.ring_radius * radial
        forces[:, 0] += self.ring_net_force / self.ring_points
        return points, forces

    def load_forces(self) -> tuple[np.ndarray, np.ndarray]:
        return self.ring() if self.load == "ring" else (np.zeros((0, 2)), np.zeros((0, 2)))

    def probes(self) -> np.ndarray:
        """The centreline (inlet to outlet, 139 points) and a cross-section at the middle of the
        narrow section (20 points off the axis; the centreline has the one on it)."""
        g = self.geometry
        x = np.linspace(g.x_inlet, g.x_outlet, 141)[1:-1]
        centre = np.column_stack([x, np.zeros_like(x)])
        half = 0.5 * self.narrow_width
        y = np.linspace(-half, half, 22)[1:-1]  # even count: y = 0 is the centreline's point
        section = np.column_stack([np.full_like(y, 0.5 * self.narrow_length), y])
        return np.concatenate([centre, section])

    def poiseuille_u_max(self) -> float:
        """Plane Poiseuille amplitude ``ΔP R² / (2 μ L)`` (exact for the straight channel)."""
        g = self.geometry
        return self.pressure_drop * g.half_height**2 / (2.0 * self.mu * g.length)


def _flow_rate(evaluate, x: float, half_width: float, n: int = 64) -> float:
    """``∫ u_x dy`` across the channel at ``x`` by Gauss-Legendre quadrature."""
    nodes, weights = np.polynomial.legendre.leggauss(n)
    y = half_width * nodes
    u = evaluate(np.column_stack([np.full(n, x), y]))[0]
    return float(half_width * weights @ u[:, 0])


def _result(p: ChannelFlowParams, evaluate, u_max: float, size: dict, extra: dict) -> RunResult:
    probes = p.probes()
    u, pressure = evaluate(probes)
    errors = {}
    if p.geometry.straight:
        errors["u_max_rel"] = abs(u_max / p.poiseuille_u_max() - 1.0)
    extra = {
        "u_max": u_max,
        "flow_rate": _flow_rate(evaluate, 0.5 * p.narrow_length, 0.5 * p.narrow_width),
        "probes": {"x": probes[:, 0], "y": probes[:, 1], "u": u[:, 0], "v": u[:, 1], "p": pressure},
        **extra,
    }
    return RunResult(series={}, errors=errors, n_steps=0, size=size, extra=extra)


def run_lagrangian(p: ChannelFlowParams, *, frames: bool = False, progress=None) -> RunResult:
    """Regularized Stokeslets in the channel (Eqs. 64-67)."""
    system = p.stokeslets()
    force_points, forces = p.load_forces()
    solution = system.solve(p.pressure_drop, force_points, forces)
    gauge = system.outlet_pressure(solution)  # both methods report p with zero outlet mean

    def evaluate(points):
        return system.velocity(solution, points), system.pressure(solution, points) - gauge

    wall = system.points[: system.n_wall]
    gaps = np.linalg.norm(np.diff(wall, axis=0), axis=1)
    midpoints = 0.5 * (wall[1:] + wall[:-1])[gaps <= 1.000001 * p.wall_spacing]
    slip = float(np.linalg.norm(evaluate(midpoints)[0], axis=1).max() / abs(solution.u_max))
    return _result(
        p, evaluate, solution.u_max, {"n_points": len(system.points), "n_unknowns": system.n_unknowns},
        {"wall_slip_max": slip, "pressure_drop_check": system.mean_pressure_drop(solution),
         "timings_s": {"assembly": system.assembly_s, "factorisation": system.factorisation_s,
                       "solve": solution.solve_s}},
    )


def run_fem(p: ChannelFlowParams, *, frames: bool = False, progress=None) -> RunResult:
    """Taylor–Hood Stokes in the same channel with the same regularized forces (:mod:`pvfem.channel`)."""
    from pvfem.channel import ChannelStokes, channel_mesh

    g = p.geometry
    vertices, kinds = g.outline()
    force_points, forces = p.load_forces()
    mesh = channel_mesh(
        vertices, kinds, p.fem_mesh_size, corner_points=g.reentrant_corners(), corner_size=p.fem_corner_size,
        corner_distance=FEM_GRADING_DISTANCE, refine_points=force_points,
        refine_size=max(p.fem_corner_size, p.epsilon) if len(force_points) else None,
        refine_distance=FEM_GRADING_DISTANCE if len(force_points) else None,
    )
    solver = ChannelStokes(mesh, p.mu)
    flow = solver.solve(p.pressure_drop, *((force_points, forces, p.epsilon) if len(force_points) else ()))
    result = _result(
        p, flow.evaluate, flow.u_max, {"n_dofs": flow.n_dofs},
        {"pressure_drop_check": flow.mean_pressure_inlet - flow.mean_pressure_outlet,
         "timings_s": {"assembly": flow.assembly_s, "factorisation": flow.factorisation_s,
                       "load": flow.load_s, "solve": flow.solve_s}},
    )
    if frames:
        # Vertex values are DOFs already (P2 velocity, P1 pressure): no point location needed.
        u = np.column_stack([flow.velocity[flow.basis.nodal_dofs[c]] for c in range(2)])
        result.frames.append(Frame(t=0.0, points=mesh.p.T, cells=mesh.t.T,
                                   point_data={"velocity": u, "pressure": flow.pressure}))
    return result


SCENE = register(
    Scene(
        name="channel-flow",
        summary="Stokes flow in the stepped channel: regularized Stokeslets against Taylor-Hood (Section 4.2)",
        params=ChannelFlowParams,
        methods={"lagrangian": run_lagrangian, "fem": run_fem},
        vtk={"lagrangian": {}, "fem": {"channel-flow": ("velocity", "pressure")}},
    )
)
