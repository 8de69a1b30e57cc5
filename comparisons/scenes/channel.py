r"""A cell pushed through the stepped channel by a pressure drop (paper Section 4, Fig. 9).

The model (Section 4.1; defaults from Table 1):

* cytoskeleton: a gmsh triangle mesh of the disk of radius ``R0``, the
  compressible neo-Hookean law of Eq. 9 with forces from Eqs. 11-13, drag
  :math:`\xi = \mu/\kappa`, reference positions relaxing by Eq. 35 with
  ``relaxation_time`` :math:`\lambda_T` (``inf``: the poroelastic cell,
  no relaxation);
* membrane-cortex: the mesh's boundary nodes, tension
  :math:`T = \gamma + k(|\partial_s X| - 1)` (Eq. 59) and force density
  :math:`\partial_s(T\hat\tau)` (Eq. 58) by finite differences;
* wall repulsion :math:`-k_{rep}(\delta_w - d)\hat n` within
  :math:`\delta_w` of a wall (Eq. 60);
* fluid: Eqs. 56-57 with all these forces as regularized Stokeslets in the
  channel of the ``channel-flow`` scene (Eqs. 64-67), the network's drag on
  the fluid equal to its elastic force (Eqs. 37, 61); the membrane's forces
  as a line density along its segments, closed (``membrane``, below);
* motion: membrane nodes with the fluid (Eq. 62), interior nodes with
  :math:`\mathbf u + \mathbf F_{elastic}/\xi` (Eq. 63), references by Eq. 35.

The right-hand side is :class:`lagrangian.cell.CellModel`; the time
integration is adaptive (:mod:`lagrangian.adaptive`: ``rkf45`` is the
paper's Fehlberg pair, ``bdf`` the stiff scheme chosen by measurement).
``bdf`` is the default: at the paper's resolution ``rkf45`` takes about as
long on the λ_T = 2 min transit (``pvcell bench --only channel-cell-bdf
--only channel-cell-rkf45``; the report's integration-cost table), but at the
tests' coarse resolution (43 nodes, wall points 1.6 µm apart) ``rkf45`` and
``dopri54`` carry a membrane node through the wall by t = 0.24 s and ``bdf``
does not; ``ros34pw2`` did so at t = 0.5 s on the paper's mesh.

There is no exact solution.  The transit time is the time at which the rear
of the cell (smallest ``x`` on the membrane nodes) passes the end of the
narrow section, ``x = narrow_length``.  It is the root of ``rear -
narrow_length`` on the dense output of the step that crosses it
(:mod:`lagrangian.adaptive`), so its error is the interpolant's position
error, about the step's local error (held near ``rtol`` times the state),
over the rear's speed, and it does not depend on the output times.  (The
end of the first step past the line, taken before, overshot by up to 1e-4
min, the size of the differences between the models.)  With ``transit_at =
entrance`` the line is the end of the entrance's corner arcs, ``x =
corner_radius``: a cell whose rear is past it is in the uniform narrow
section, where nothing is left that could hold it, so whether it gets
there decides whether it passes at a fraction of the whole transit's cost
(the blocking pressure's bisections, :mod:`comparisons.studies.blocking`).  The paper reports
about 30 min for the poroelastic cell and about a tenth of it for
:math:`\lambda_T` = 2 min.

Choices the paper leaves open
-----------------------------
``membrane = segments+correction``: a membrane the fluid cannot pass
    Section 4.1 makes the membrane impermeable and the cytosol
    incompressible, so the area inside the membrane is constant.  As printed
    (``membrane=nodes``) every force is a blob of ε = 0.4 µm at a node about
    2 µm from the next, the fluid passes between them, and the cell's area
    drifts by tens of per cent in a transit: the paper law's prestress swells
    it, the walls squeeze it.  The default spreads every boundary node's
    force as a cubic line density along the membrane's segments, sampled
    every ``membrane_spacing_ratio`` ε (12 points a segment), and gathers the
    nodes' velocities with the same weights (:mod:`lagrangian.spreading`);
    what it still leaks, in the film between the membrane and a wall that ε
    does not resolve, a uniform normal velocity returns (``+correction``,
    a few tenths of a µm/s against the cell's tens).  The report's section
    "The closed membrane" measures every strategy on the same transit (area,
    local leak, cost, transit) and in the ``cell-relaxation`` scene against
    the exact rate; the spacing ratio 0.5 is where the transit stopped
    changing (0.75 moved it by 2 %, 0.35 by 0.1 %: ``--set
    membrane_spacing_ratio=...``).  The closed cell passes in well under half
    the printed one's time: fluid that went through the cell now goes round
    it, through the film.

``corner_radius = 2`` µm: the entrance decides whether the cell passes
    The paper gives the narrow section's width and length, not the shape of
    its entrance.  Eq. 60 acts on membrane *nodes*, about 2.2 µm apart, so a
    sharp corner passes between two of them and the cell is impaled on it
    (:meth:`lagrangian.cell.CellModel.check` stops such a run).  Radii of 0
    to 1 µm stop the cell at the entrance; 2 µm, the membrane's spacing, is
    the smallest radius measured that the discrete membrane can wrap.  The
    corner study, radius by radius with the command that reproduces each
    line, is in ``docs/channel-entrance.md``; the report's failures section
    regenerates it.

``mesh_size = 2.3`` µm
    The paper's "62 points, average spacing 2.0 µm": gmsh gives 66 nodes and
    a mean edge of 2.08 µm at 2.3 (60 nodes, 2.20 µm at 2.4).  It does not
    resolve the film between the cell and the walls: under Table 1's network
    the membrane, its nodes 2.08 µm apart, is pressed to within a few δ_w of
    the wall whatever ε is, while on meshes of 1.2 µm and finer the same load
    rides on a film about ten δ_w thick that changes little with the mesh or
    ε, and the transit is shorter (the report's film section; its converged
    section refines ``mesh_size`` 1.6 → 0.8 µm with ``wall_spacing`` 0.4 →
    0.1 µm and extrapolates).  The default stays the paper's.
``k_repulsive``
    Table 1's "19 kPa" is read as 19 000 pN/µm³: Eq. 60 is a force per unit
    membrane length, so ``k_rep (δ_w - d)`` must be in pN/µm² and ``k_rep``
    in pN/µm³ (19 kPa taken literally, 0.019 pN/µm², could not stop a
    membrane moving at µm/s).
``contact = frictionless``
    How the walls push the membrane (:mod:`lagrangian.contact`, whose
    docstring has the equations and the measurements behind each choice).
    ``paper`` is Eq. 60 at the nodes as printed.  It has a ceiling (its force
    per length is at most ``k_rep δ_w`` = 950 Pa, so a larger contact load
    presses the membrane through: the moduli ×10 at 190 Pa, and the test's
    cell at ten times Table 1's load), a kink at ``d = δ_w``, and it acts at
    the nodes only, so a wall corner can pass between two of them.
    ``barrier`` is Incremental Potential Contact's C² log-barrier with its
    activation distance at ``δ_w``, along the segments and at the walls'
    corners, unbounded as a gap closes, with its exact Hessian in the
    Jacobian and a step filter that rejects a step before it crosses a wall
    (:mod:`lagrangian.bdf`).  ``frictionless`` is that barrier with its
    nodal forces' part along the membrane removed: the barrier's exact
    gradient slides the membrane at the edges of a contact, which changes
    the tension across a node as a friction would, and a body held at the
    entrance carries the difference (the membrane-only body a third more
    drive than Laplace's law allows, on every mesh, where the frictionless
    one converges to it: the report's blocking-pressure section).
    ``docs/channel-entrance.md`` compares them on the transits.
``jacobian = full``
    BDF's Jacobian (:meth:`lagrangian.cell.CellModel.jacobian`): with
    ``full`` the derivative of the velocities goes through the flow's own
    change as the forces' points move (the channel's
    :meth:`~lagrangian.stokeslets.ChannelStokeslets.flow_jacobian`) and the
    spreading's; ``forces`` keeps the flow where it is, the design before.
    On the lodged cell the Newton iteration with ``forces`` diverges for
    steps past about 0.2 s (:mod:`lagrangian.bdf` has the measurements).
``newton_iterations = 10``
    The most corrections a ``bdf`` step's Newton iteration takes before it
    fails and forms a new Jacobian (:mod:`lagrangian.bdf`, "How many
    iterations").  scipy's 4 gave up on iterations that were still
    contracting, each failure a Jacobian of about twenty right-hand sides'
    cost; under the chord iteration 7 formed a quarter to a half fewer
    Jacobians for a tenth to a sixth more right-hand sides on the channel's
    cells (``docs/benchmarks.md``, "The Newton iteration's cap", with its
    bench commands).  Broyden's updates (below) keep an iteration
    converging past 7 corrections, and 10 formed fewer Jacobians than 7 for
    as many right-hand sides; 13 no fewer (``docs/benchmarks.md``,
    "Broyden's updates").  ``bdf-scipy`` keeps scipy's 4, its design.
``newton_updates = broyden``
    ``bdf``'s Newton iteration corrects its factorised matrix by Broyden's
    rank-one updates between corrections (:mod:`lagrangian.bdf`, "Broyden's
    updates"): the cell's flow near a wall changes between the predictor
    and the corrector, and over the steps a Jacobian serves, faster than a
    Jacobian kept from the step's start can follow.  ``chord`` is the
    iteration before (scipy's).
``kernel_threads = 0``
    The compiled Stokeslet kernels (:mod:`lagrangian.compiled`, "Threads")
    split their targets over numba's threads: every core for one run, one
    in each worker of the report's pool (which runs a transit per core).
    Unlike BLAS's threads on the cell's small products (``blas_threads``),
    each call is thousands of independent rows.  The thread count changes
    no bit of the results.
``cell_epsilon_ratio = 1``
    One blob size for every force, the walls' and the cell's.
``membrane_relaxes = false``
    The membrane keeps its initial segment lengths; with ``true`` its
    reference lengths are those of the relaxing reference positions of its
    nodes (Eq. 35 applied to the membrane's nodes as to every other node).
``blas_threads = 1``
    The cell's dense algebra is small (the BDF Newton matrix of 264 to 532
    unknowns, the far-field exchange's 1,155-square product): two BLAS
    threads on two cores made the λ_T = 2 min transit about three times
    slower than one, the second thread spinning between the short calls
    (``pvcell bench --only channel-transit-2min-baseline --only
    channel-transit-2min-baseline-one-thread`` measures both).  ``0`` leaves the choice to
    the library (``threadpoolctl``).
``newton_elimination = true``
    BDF's Newton matrix is factorised by eliminating the references' blocks
    from the Jacobian's two parts (:class:`lagrangian.block_lu.BlockSchurLU`,
    whose docstring has the reasons and what it drops for the node-level
    reference); ``false`` is scipy's dense LU of the whole state, the design
    of 896d8ca, kept for the ``channel-transit-2min-baseline`` rows and for
    checking that a result does not depend on the choice.
``frame_distance = 1.5`` µm
    The VTK frames come at every ``output_interval`` and wherever the cell's
    rear (its smallest x) first reaches another multiple of
    ``frame_distance`` past its start, located on the integrator's dense
    output (:class:`lagrangian.adaptive.Crossings`), so they change no step.
    Time alone does not make a movie: the transit lasts from seconds to
    minutes between the readings and the membranes, and the cell's speed
    changes between the wide section, the entrance and the narrow one, so
    no one ``output_interval`` fits them all.  Over the default travel
    (:attr:`CellChannelParams.travel`, 69 µm) 1.5 µm gives 46 frames, about
    one per membrane node spacing (2.1 µm).  Each costs a right-hand side
    (its velocities and forces, about 6 ms) and two files (about 1.6 ms
    each).  The target is at most 10 % over the transit without frames
    (``pvcell bench --only channel-transit-2min --only
    channel-transit-2min-vtk``, timed in turns): 0.5 µm missed it (with
    zlib-compressed files, 23 %), and so did 1 µm (15 %).
    ``max_frames`` refuses a distance that would ask for more than it
    allows.  The trajectory keeps its samples at ``output_interval`` only.
``atol = 1e-4`` µm
    The error control's absolute tolerance on positions: at ``1e-3`` (a
    fiftieth of ``δ_w``) a BDF step carried a membrane node 0.058 µm through
    the step face of the poroelastic cell at t = 0.2 s (sharp corners).

What the model gives (and the paper's Fig. 9 does not)
------------------------------------------------------
With the defaults the cell passes in seconds for every λ_T, where the paper
reports about 30 min for the poroelastic cell and a tenth of that for
λ_T = 2 min: once in, it slides through the narrow section on a thin film,
in a small fraction of the shortest relaxation time, so the network has no
time to relax and the four models pass alike.  The report's cell section
(``make report``) gives the transit times, the sensitivity table and the
verdicts of the Fig. 9 claims; ``docs/channel-entrance.md`` explains them.

Method ``fem``
--------------
A continuum model of the moving cell (a free boundary with a porous,
relaxing solid inside, in contact with walls at 0.05 µm) is out of scope:
it would be a second project.  The ``fem`` method checks the fluid solve
instead: it runs the same particle transit and, at ``fem_snapshots``
accepted states spread over it and at its closest approach to a wall,
solves the Taylor-Hood Stokes reference (:mod:`pvfem.channel`) with exactly
the regularized forces of that instant and compares the fluid velocity at
the cell's nodes.  The two solve the same problem only while the blobs lie
inside the channel: the FEM applies the part of each blob inside the
domain, the Stokeslets the whole blob.  Each check states that share
(``force_outside_rel``), and the run's errors are taken where it is at most
:data:`SAME_PROBLEM_FORCE_OUTSIDE`; at contact it is not, and the check
there measures the difference of the problems as much as of the solvers.
"""

from __future__ import annotations

import functools
import math
import os
import time
from dataclasses import dataclass, replace

import numpy as np
from threadpoolctl import threadpool_limits

from comparisons import meshing
from comparisons.frames import CELL_FIELDS, MEMBRANE_FIELDS, cell_frames
from comparisons.params import InputError, param
from comparisons.registry import Frame, NumericalFailure, RunResult, Scene, register
from comparisons.scenes.channel_flow import FEM_GRADING_DISTANCE, ChannelParams, shared_stokeslets
from lagrangian import membrane
from lagrangian.adaptive import ADAPTIVE, Crossings, Scheme, integrate_adaptive
from lagrangian.bdf import NEWTON_UPDATES
from lagrangian.cell import CellModel, boundary_loop
from lagrangian.compiled import kernel_threads
from lagrangian.contact import CONTACT_DOC, CONTACTS, SegmentPoints, make_contact
from lagrangian.elasticity import CompressibleNeoHookean, ForceKernel, StandardNeoHookean, jacobians
from lagrangian.rates import NetworkRates
from lagrangian.relaxation import RELAXATION_DOC, RELAXATIONS
from lagrangian.spreading import (MEMBRANE_DOC, MEMBRANES, AreaRange, make_membrane, points_per_segment,
                                  polygon_area)

INTEGRATORS = ("bdf", "bdf-scipy", "rkf45", "dopri54", "ros34pw2")
#: The ``bdf`` Newton iteration's cap on the cell (``newton_iterations``, module doc): with Broyden's updates,
#: measured at 7, 10 and 13 on the paper's default, the 30 Pa creeping and the converged ladder's finest
#: transits and against 7 on the 40 Pa lodged and 5x stiffer cells (docs/benchmarks.md, "Broyden's updates");
#: 7 was the chord iteration's (docs/benchmarks.md, "The Newton iteration's cap").
NEWTON_ITERATIONS = 10
SECONDS_PER_MINUTE = 60.0


#: Where a transit may end (:attr:`CellChannelParams.transit_at`).
TRANSIT_POSITIONS = ("exit", "entrance")


@dataclass(frozen=True)
class CellChannelParams(ChannelParams):
    """Parameters of the cell-in-channel scene: Table 1 where the paper gives a value (module doc)."""

    corner_radius: float = param(2.0, unit="µm", doc="radius of the re-entrant corners (module doc: sharp ones "
                                                      "pierce the membrane)")
    # The fem check reruns the Stokeslet transit, so these apply to both methods.
    wall_spacing: float = param(0.4, unit="µm", doc="largest distance between wall points (~1,000 points)",
                                positive=True)
    wall_offset_ratio: float = param(0.3, doc="wall points moved this many ε outside the wall (channel-flow doc)")
    pressure_inset: float = param(11.0, unit="µm", doc="mean pressures evaluated this far inside the inlet/outlet",
                                  positive=True)
    radius: float = param(8.0, unit="µm", doc="resting radius R0 (Table 1)", positive=True)
    mesh_size: float = param(2.3, unit="µm", doc="gmsh target edge: 66 nodes, mean edge 2.08 (module doc)",
                             positive=True)
    x_start: float = param(-10.0, unit="µm", doc="initial x of the cell's centre (on the axis)")
    shear_modulus: float = param(142.5, unit="Pa", doc="cytoskeletal shear modulus G (Table 1)", positive=True)
    bulk_modulus: float = param(285.0, unit="Pa", doc="cytoskeletal bulk modulus K (Table 1)", positive=True)
    relaxation_time: float = param(2.0, unit="min", doc="λ_T (Table 1: 2-17); inf: poroelastic, no relaxation",
                                   positive=True, finite=False)
    permeability: float = param(0.0067, unit="µm²", doc="cytoplasmic permeability κ; ξ = μ/κ (Table 1)",
                                positive=True)
    gamma: float = param(400.0, unit="pN/µm", doc="membrane resting tension γ (Table 1)")
    membrane_stiffness: float = param(1600.0, unit="pN/µm", doc="membrane stiffness k (Table 1)")
    membrane_relaxes: bool = param(False, doc="membrane reference lengths relax with their nodes (module doc; "
                                              "relaxation=node only)")
    membrane: str = param("segments+correction", doc=MEMBRANE_DOC + " (module doc; nodes: the paper as printed)",
                          choices=tuple(MEMBRANES))
    membrane_spacing_ratio: float = param(0.5, doc="segments: quadrature points at most this many of the cell's "
                                                   "ε apart (module doc)", positive=True)
    relaxation: str = param("node", doc=RELAXATION_DOC, choices=tuple(RELAXATIONS))
    law: str = param("paper", choices=("paper", "standard"),
                     doc="paper: Eq. 9 as printed (tr C/J², prestressed P(I) = -G I); standard: tr C/J, "
                         "stress-free at rest (lagrangian.elasticity)")
    contact: str = param("frictionless", doc=CONTACT_DOC + " (module doc)", choices=tuple(CONTACTS))
    k_repulsive: float = param(19e3, unit="pN/µm³", doc="wall repulsion stiffness (Table 1, module doc)")
    delta_w: float = param(0.05, unit="µm", doc="wall repulsion range δ_w (Table 1)", positive=True)
    cell_epsilon_ratio: float = param(1.0, doc="blob size of the cell's forces over the walls' ε", positive=True)
    t_end: float = param(60.0, unit="min", doc="longest simulated time (the run stops at the transit)",
                         positive=True)
    transit_at: str = param("exit", choices=TRANSIT_POSITIONS,
                            doc="where the rear's passage is the transit: exit (x = narrow_length, the narrow "
                                "section's end) or entrance (x = corner_radius, past the entrance's corner arcs, "
                                "where nothing is left that could hold the cell: the blocking pressure's runs)")
    output_interval: float = param(0.25, unit="min", doc="time between trajectory samples and VTK frames",
                                   positive=True)
    frame_distance: float = param(1.5, unit="µm", doc="a VTK frame also each time the cell's rear has travelled "
                                                      "this far (module doc); 0: at output_interval only")
    max_frames: int = param(400, doc="most frames frame_distance may ask for: a smaller distance is refused",
                            positive=True)
    mobility_refresh_ratio: float = param(2.5, doc="the bdf Jacobian's channel mobility is formed again once a "
                                                   "node has moved this many ε; 0: at every Jacobian "
                                                   "(lagrangian.cell.CellModel)")
    jacobian_window: float = param(2.0, unit="µm", doc="the full Jacobian's flow part through a window of the "
                                                       "far field around the cell, this much wider than it on "
                                                       "every side, where one pays for its build (else through "
                                                       "the far field's tile, far_field_tile; "
                                                       "lagrangian.far_field); 0: through the corridor's exchange")
    far_field_tile: float = param(28.0, unit="µm", doc="the flow of the right-hand side (and of the Jacobian "
                                                    "on walls where a window of its own does not pay) through "
                                                    "the far field's tile that holds the cell, this long "
                                                    "(lagrangian.far_field.FarFieldExchange.tile); 0: through "
                                                    "the corridor's exchange")
    blas_threads: int = param(1, doc="BLAS threads during the integration; 0: the BLAS library's own "
                                     "choice (module doc)")
    newton_elimination: bool = param(True, doc="bdf factorises its Newton matrix by eliminating the "
                                               "references (lagrangian.block_lu.BlockSchurLU); false: "
                                               "scipy's dense LU of the whole state, 896d8ca's")
    step_extremes: bool = param(True, doc="take leak_speed_max and correction_speed_peak over every accepted "
                                "step (a full evaluation of the flow each: about a third more on the default "
                                "transit); false: over the output samples only, as extremes_over says (min_gap "
                                "is over every step either way)")
    jacobian: str = param("full", choices=("full", "forces"),
                          doc="the bdf Jacobian: full, the forces' derivative through the mobility and the flow's "
                              "own change as the points move; forces, the first alone (the flow frozen where it "
                              "is: the design before, lagrangian.cell.CellModel.jacobian)")
    integrator: str = param("bdf", doc="adaptive scheme (lagrangian.adaptive; bdf-scipy: scipy's Newton test, the "
                                       "design before, lagrangian.bdf)", choices=INTEGRATORS)
    newton_iterations: int = param(NEWTON_ITERATIONS, doc="the most corrections a bdf step's Newton iteration takes "
                                   "before it fails and asks for a new Jacobian (lagrangian.bdf; 4: scipy's, the "
                                   "design before; bdf-scipy keeps scipy's 4)", positive=True)
    newton_updates: str = param("broyden", choices=NEWTON_UPDATES,
                                doc="bdf's Newton iteration: broyden, Broyden's rank-one updates of the factorised "
                                    "matrix between corrections; chord, that matrix for every correction (the "
                                    "design before; bdf-scipy keeps it) (lagrangian.bdf, module doc)")
    kernel_threads: int = param(0, doc="numba threads of the compiled Stokeslet kernels during the integration; "
                                       "0: the caller's, every core unless NUMBA_NUM_THREADS says fewer (one in "
                                       "the report's pool) (module doc)")
    rtol: float = param(1e-3, doc="relative tolerance of the error control (Section 4.3)", positive=True)
    atol: float = param(1e-4, unit="µm", doc="absolute tolerance on positions (module doc)", positive=True)
    dt_min: float = param(1e-7, unit="s", doc="step floor: a smaller step stops the run", positive=True)
    fem_snapshots: int = param(3, doc="accepted states checked against the FEM, spread over the transit (and "
                               "its closest approach to a wall)", positive=True,
                               methods=("fem",))

    @property
    def xi(self) -> float:
        """Drag coefficient ``ξ = μ/κ`` (pN·s/µm⁴)."""
        return self.mu / self.permeability

    @property
    def cell_epsilon(self) -> float:
        return self.cell_epsilon_ratio * self.epsilon

    @property
    def transit_x(self) -> float:
        """Where the rear's passage is the transit (µm): the narrow section's end, or with
        ``transit_at = entrance`` the end of the entrance's corner arcs (``x = corner_radius``)."""
        return self.narrow_length if self.transit_at == "exit" else self.corner_radius

    @property
    def travel(self) -> float:
        """How far the cell's rear travels from its start to the transit (µm)."""
        return self.transit_x - (self.x_start - self.radius)

    @property
    def distance_frames(self) -> int:
        """The frames ``frame_distance`` writes over a whole transit (0 when it is 0)."""
        return math.floor(self.travel / self.frame_distance) if self.frame_distance > 0.0 else 0

    def validate(self, method: str) -> None:
        super().validate("lagrangian")
        super().validate(method)
        g = self.geometry
        if 2.0 * self.radius >= self.height:
            raise InputError(f"the cell (radius {self.radius} µm) does not fit in the channel height {self.height}")
        if self.x_start - self.radius <= g.x_inlet or self.x_start + self.radius > 0.0:
            raise InputError(
                f"the cell (x_start = {self.x_start} µm, radius {self.radius} µm) must start in the upstream "
                f"wide section, between x = {g.x_inlet} and 0 µm"
            )
        if self.mesh_size > self.radius:
            raise InputError(f"mesh_size = {self.mesh_size} µm is larger than the cell radius {self.radius} µm")
        if self.output_interval > self.t_end:
            raise InputError(f"output_interval = {self.output_interval} min is longer than t_end = {self.t_end}")
        if self.frame_distance < 0.0:
            raise InputError(f"frame_distance = {self.frame_distance} µm must be 0 (frames at output_interval "
                             f"only) or more")
        if self.frame_distance > 0.0 and self.distance_frames > self.max_frames:
            raise InputError(f"frame_distance = {self.frame_distance} µm asks for {self.distance_frames} frames "
                             f"over the rear's {self.travel:g} µm, more than max_frames = {self.max_frames}")
        if self.mobility_refresh_ratio < 0.0:
            raise InputError(f"mobility_refresh_ratio = {self.mobility_refresh_ratio} must be 0 (every Jacobian) "
                             f"or more")
        if self.newton_updates != "broyden" and self.integrator != "bdf":
            raise InputError(f"newton_updates = {self.newton_updates} sets the Newton iteration of integrator=bdf; "
                             f"integrator={self.integrator} has "
                             + ("scipy's chord iteration" if self.integrator == "bdf-scipy" else "no Newton iteration"))
        if self.newton_iterations != NEWTON_ITERATIONS and self.integrator != "bdf":
            raise InputError(f"newton_iterations = {self.newton_iterations} sets the Newton iteration of "
                             f"integrator=bdf; integrator={self.integrator} has "
                             + ("scipy's own cap of 4" if self.integrator == "bdf-scipy" else "no Newton iteration"))
        if not self.jacobian_window >= 0.0:
            raise InputError(f"jacobian_window = {self.jacobian_window} µm must be 0 (the corridor's exchange) "
                             f"or more")
        if not self.far_field_tile >= 0.0:
            raise InputError(f"far_field_tile = {self.far_field_tile} µm must be 0 (the corridor's exchange) or more")
        if CONTACTS[self.contact].has_admissible_set and not self.k_repulsive > 0.0:
            raise InputError(f"contact={self.contact} needs k_repulsive > 0 (got {self.k_repulsive}): without it "
                             f"nothing holds the membrane off the walls; contact=paper runs with no repulsion")
        if self.blas_threads < 0:
            raise InputError(f"blas_threads = {self.blas_threads} must be 0 (the library's choice) or more")
        cores = os.cpu_count() or 1
        if self.blas_threads > cores:  # more only slows BLAS down; 1e300 overflowed threadpoolctl's C call
            raise InputError(f"blas_threads = {self.blas_threads:g} is more than this machine's {cores} cores")
        if not 0 <= self.kernel_threads <= cores:
            raise InputError(f"kernel_threads = {self.kernel_threads:g} must be 0 (the caller's count) to this "
                             f"machine's {cores} cores")
        if self.membrane_relaxes and RELAXATIONS[self.relaxation].per_triangle:
            raise InputError(f"membrane_relaxes needs node reference positions: use relaxation=node, not "
                             f"'{self.relaxation}' (one reference per triangle)")

    def material(self) -> CompressibleNeoHookean | StandardNeoHookean:
        """The cytoskeleton's law: ``law=paper`` (Eq. 9 as printed) or ``standard`` (field doc)."""
        cls = StandardNeoHookean if self.law == "standard" else CompressibleNeoHookean
        return cls(self.shear_modulus, self.bulk_modulus)


@dataclass
class CellSetup:
    """The cell model of a parameter set, its initial state and its mesh."""

    model: CellModel
    y0: np.ndarray
    triangles: np.ndarray
    law: CompressibleNeoHookean | StandardNeoHookean

    @property
    def n_nodes(self) -> int:
        return self.model.rates.kernel.n_nodes


def build(p: CellChannelParams) -> CellSetup:
    """Mesh the cell, factorise the channel and wire the right-hand side (module doc)."""
    mesh = meshing.disk(p.radius, p.mesh_size)
    points = mesh.points + np.array([p.x_start, 0.0])
    loop = boundary_loop(points, mesh.boundary)
    law = p.material()
    relaxation_time = p.relaxation_time * SECONDS_PER_MINUTE  # inf stays inf
    g = p.geometry
    rates = NetworkRates(ForceKernel(mesh.triangles, mesh.n_nodes), law, relaxation_time, relaxation=p.relaxation)
    lengths = membrane.segment_lengths(points[loop])
    q = points_per_segment(lengths, p.cell_epsilon, p.membrane_spacing_ratio)
    strategy = make_membrane(p.membrane, loop, mesh.n_nodes, q)
    contact = make_contact(p.contact, p.k_repulsive, p.delta_w, SegmentPoints(len(loop), q), lengths,
                           g.protruding_vertices())
    model = CellModel(
        rates=rates, membrane=strategy, contact=contact, wall_contact=g.wall_contact,
        full_jacobian=p.jacobian == "full",
        loop=loop, membrane_lengths=lengths, xi=p.xi,
        gamma=p.gamma, k=p.membrane_stiffness, k_repulsive=p.k_repulsive, delta_w=p.delta_w,
        channel=shared_stokeslets(p, force_epsilon=p.cell_epsilon), pressure_drop=p.pressure_drop,
        wall_distance=g.wall_distance, contains=g.contains, membrane_relaxes=p.membrane_relaxes,
        wall_vertices=np.unique(g.wall_segments().reshape(-1, 2), axis=0),
        pierce_tolerance=p.delta_w, corner_radius=p.corner_radius,
        mobility_refresh=p.mobility_refresh_ratio * p.epsilon, jacobian_window=p.jacobian_window,
        far_field_tile=p.far_field_tile,
    )
    return CellSetup(model, rates.relaxation.initial_state(points), mesh.triangles, law)


def membrane_only_threshold(p: CellChannelParams, gap: float = 0.0):
    """The exact blocking pressure of this cell's membrane alone (:mod:`comparisons.menisci`).

    The body is the mesh's membrane polygon as :func:`build` makes it: its area (which the closed
    membrane keeps) and its perimeter (the segments' rest lengths, so Eq. 59's stretch is
    ``L / L_0``), with Eq. 59's ``γ`` and ``k`` and the entrance's half-width and corner radius;
    ``gap`` offsets the walls by a film.  The polygon, not the disk of radius ``R_0``: on the
    paper's mesh (22 membrane nodes) its area is 1.4 % smaller, which moves the threshold by 5 %,
    since :math:`\\Delta P_c` is a small difference of the two menisci's Laplace pressures.

    Returns
    -------
    comparisons.menisci.Shape
        The shape at the threshold; its ``pressure`` is :math:`\\Delta P_c` (Pa).
    """
    from comparisons import menisci

    area, rest_length = _membrane_polygon(p.radius, p.mesh_size)[:2]
    g = p.geometry
    entrance = menisci.Entrance(half_width=0.5 * g.narrow_width, corner_radius=g.corner_radius,
                                half_height=g.half_height, gap=gap)
    return menisci.blocking_pressure(entrance, area, rest_length, p.gamma, p.membrane_stiffness)


@functools.lru_cache(maxsize=8)
def _membrane_polygon(radius: float, mesh_size: float) -> tuple[float, float, int]:
    """The area the closed membrane keeps (:class:`AreaRange`'s), the rest length of the mesh's
    membrane polygon and its number of nodes, meshed once per resolution (:func:`barrier_film` asks
    several times)."""
    mesh = meshing.disk(radius, mesh_size)
    polygon = mesh.points[boundary_loop(mesh.points, mesh.boundary)]
    return abs(polygon_area(polygon)), float(np.sum(membrane.segment_lengths(polygon))), len(polygon)


def membrane_spacing(p: CellChannelParams) -> float:
    """The mean rest length of the mesh's membrane segments (µm): the resolution a contact at the
    membrane sees."""
    _, rest_length, n = _membrane_polygon(p.radius, p.mesh_size)
    return rest_length / n


def barrier_film(p: CellChannelParams, iterations: int = 3) -> float:
    """The film the barrier leaves under the membrane-only body at its threshold (µm).

    The membrane lies on the narrow section's walls pressed by the front's Laplace pressure
    :math:`T/R_f = T/b`; the barrier holds that load at :func:`lagrangian.contact.equilibrium_gap`.
    The gap narrows ``b``, which raises the load a little: a few fixed-point passes settle it
    (each moves it by about ``gap/b`` of the last, under 1 %).  The corners are pressed harder (by
    ``T/r`` more) and sit closer, so this is the larger of the body's films.
    """
    from lagrangian.contact import equilibrium_gap

    gap = 0.0
    for _ in range(iterations):
        shape = membrane_only_threshold(p, gap)
        gap = equilibrium_gap(shape.tension / shape.front_radius, p.k_repulsive, p.delta_w)
    return gap


def aspect_ratios(X: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Aspect ratio of each triangle, ``L_max · perimeter / (4√3 · area)``: 1 when equilateral,
    growing without bound as the triangle flattens."""
    p0, p1, p2 = (X[triangles[:, k]] for k in range(3))
    edges = np.stack([np.linalg.norm(p1 - p0, axis=1), np.linalg.norm(p2 - p1, axis=1),
                      np.linalg.norm(p0 - p2, axis=1)])
    e1, e2 = p1 - p0, p2 - p0
    area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    return edges.max(axis=0) * edges.sum(axis=0) / (4.0 * math.sqrt(3.0) * area)


#: A reference triangle this many times smaller than the median has collapsed (module doc).
COLLAPSED_REFERENCE = 1e-3


def collapsed_reference(relaxation, X: np.ndarray, reference: np.ndarray) -> str | None:
    """The cause to name when a run stops with a reference triangle collapsed, else ``None``.

    A step size that collapses has many possible causes; one the report's
    readings meet is the node-level Eq. 35's reference degenerating as the
    cell travels (a reference triangle :data:`COLLAPSED_REFERENCE` times
    smaller than the median, still positive, so the orientation check does not
    fire first): the deformation gradient ``A = E S⁻¹`` of that triangle then
    grows without bound and so does its stiffness.
    """
    areas = relaxation.reference_areas(reference)
    k = int(np.argmin(areas))
    typical = float(np.median(np.abs(areas)))
    if not areas[k] < COLLAPSED_REFERENCE * typical:
        return None
    x, y = X[relaxation.triangles[k]].mean(axis=0)
    return (f"the reference of triangle {k} near ({x:.3g}, {y:.3g}) µm has collapsed (area {areas[k]:.2g} µm² "
            f"against a median {typical:.2g}): relaxation '{relaxation.name}' degenerates as the network "
            f"travels (lagrangian.relaxation; element and ucm do not)")


class StepExtremes:
    """The membrane's extremes over every accepted step of a run, not only its output samples.

    The samples come every ``output_interval``, which may be longer than the
    transit itself (two samples: t = 0 and the transit), so an extreme read off
    them says more than it shows.  The scene counts the initial state and each
    accepted step (the integrator's ``check``), as
    :class:`lagrangian.spreading.AreaRange` is, so none depends on the output
    times.  The gap costs nothing (:meth:`add_gap`); the leak and the closure's
    speed cost a full evaluation of the flow at the step
    (:meth:`lagrangian.cell.CellModel.leak`, :meth:`add_flow`), which
    ``step_extremes = false`` moves to the output samples (:meth:`add_values`).

    Attributes
    ----------
    min_gap : float
        The smallest membrane-node-to-wall distance (µm).
    leak_speed_max : float
        The largest ``Σ_j |q_j|`` over the perimeter (µm/s, :func:`lagrangian.spreading.local_leak`).
    correction_speed_peak : float
        The ``+correction`` closure's normal speed of largest magnitude, with its sign (µm/s; 0 for the
        other membranes).
    """

    def __init__(self) -> None:
        self.min_gap, self.leak_speed_max, self.correction_speed_peak = math.inf, 0.0, 0.0

    def add_gap(self, gap: float) -> None:
        """Count the membrane's smallest node-to-wall gap at one state (µm)."""
        self.min_gap = min(self.min_gap, gap)

    def add_values(self, leak_speed: float, correction_speed: float) -> None:
        """Count a leak speed (µm/s) and a closure speed (µm/s) already evaluated."""
        self.leak_speed_max = max(self.leak_speed_max, float(leak_speed))
        if abs(correction_speed) > abs(self.correction_speed_peak):
            self.correction_speed_peak = float(correction_speed)

    def add_flow(self, model: CellModel, t: float, X: np.ndarray, s: np.ndarray) -> None:
        """Evaluate the flow at the state ``(X, s)`` at time ``t`` (s) and count its leak and closure speed."""
        flux, evaluation = model.leak(t, X, s)
        self.add_values(leak_speed(flux, X[model.loop]), evaluation.correction_speed)


def _scheme(p: CellChannelParams) -> Scheme:
    """The integrator ``p`` names, ``bdf`` with its Newton iteration's cap ``p.newton_iterations`` and its
    updates ``p.newton_updates``."""
    scheme = ADAPTIVE[p.integrator]
    return replace(scheme, iterations=p.newton_iterations, updates=p.newton_updates) if p.integrator == "bdf" \
        else scheme


def leak_speed(flux: np.ndarray, boundary: np.ndarray) -> float:
    """``Σ_j |q_j|`` over the perimeter of ``boundary`` (µm/s): the trajectory's and the result's leak speed."""
    return float(np.abs(flux).sum() / membrane.segment_lengths(boundary).sum())


@dataclass
class Transit:
    """What :func:`transit` gives: the trajectory (dict of lists, one entry per output), the
    network's and the membrane's frames in time order, the adaptive statistics, the wall time,
    the accepted states ``(t, X, reference)`` picked for the FEM check (:class:`StateSamples`),
    the largest ``|A/A0 - 1|`` of the area inside the membrane over every accepted step, the
    membrane's deepest penetration into the walls over every accepted step
    (:meth:`lagrangian.cell.CellModel.penetration`: minus the smallest gap while it stays
    outside), the rear's x-velocity at the last accepted state (µm/min) and the other extremes
    over every accepted step (:class:`StepExtremes`)."""

    setup: CellSetup
    trajectory: dict
    frames: list
    membrane_frames: list
    stats: object
    wall: float
    snapshots: list
    area_drift: float
    penetration_max: float
    rear_speed_final: float
    extremes: StepExtremes
    menisci: object = None  # comparisons.menisci.Menisci of a lodged cell's last state, or None


class StateSamples:
    """At most ``n`` of a run's accepted states spread evenly over its steps, and the closest to a wall.

    The transit's length is not known in advance, so every ``stride``-th
    accepted step is kept and, when ``2 n`` are kept, every other one is
    dropped and the stride doubled: deterministic, and at most ``2 n``
    states in memory whatever the number of steps.  :meth:`picked` gives
    ``n`` of them evenly spaced in step number, and the state of the
    smallest membrane-wall gap (the contact) if it is not one of them.
    """

    def __init__(self, n: int) -> None:
        self.n, self.stride, self.count = n, 1, 0
        self.kept: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.closest: tuple[float, tuple[float, np.ndarray, np.ndarray]] | None = None

    def add(self, t: float, X: np.ndarray, s: np.ndarray, gap: float) -> None:
        kept, closest = self.count % self.stride == 0, self.closest is None or gap < self.closest[0]
        state = (t, X.copy(), s.copy()) if kept or closest else None  # copies only of what is kept
        if kept:
            self.kept.append(state)
            if len(self.kept) >= 2 * self.n:
                self.kept, self.stride = self.kept[::2], 2 * self.stride
        self.count += 1
        if closest:
            self.closest = (gap, state)

    def picked(self) -> list[tuple[float, np.ndarray, np.ndarray]]:
        """``(t, X, s)`` in time order: ``n`` spread states and the contact."""
        if not self.kept:
            return []
        index = np.unique(np.round(np.linspace(0, len(self.kept) - 1, self.n)).astype(int))
        states = [self.kept[i] for i in index]
        if self.closest is not None and all(t != self.closest[1][0] for t, _, _ in states):
            states.append(self.closest[1])
        return sorted(states, key=lambda state: state[0])


def transit(p: CellChannelParams, *, frames: bool = False, progress=None, snapshots: int = 0) -> Transit:
    """Run the cell until its rear passes ``transit_x`` or ``t_end`` (:class:`Transit`).

    ``snapshots`` > 0 keeps that many accepted states spread over the run and
    the one closest to a wall (:class:`StateSamples`), for the FEM check.
    """
    setup = build(p)
    model, triangles, law = setup.model, setup.triangles, setup.law
    relaxation = model.rates.relaxation
    loop = model.loop
    t_out = np.arange(0.0, p.t_end + 0.5 * p.output_interval, p.output_interval) * SECONDS_PER_MINUTE
    keys = ("t_min", "rear_x", "front_x", "min_gap", "max_strain_energy", "min_J", "max_aspect_ratio",
            "min_reference_area", "area", "leak_speed", "pressure", "correction_speed")
    trajectory: dict[str, list[float]] = {key: [] for key in keys}
    out_frames: list[Frame] = []
    membrane_frames: list[Frame] = []
    X_start = relaxation.unpack(setup.y0)[0].copy()
    areas = AreaRange(loop, X_start)
    samples = StateSamples(snapshots) if snapshots else None
    deepest = [-math.inf]
    last: list[tuple[float, np.ndarray]] = [(0.0, setup.y0)]
    extremes = StepExtremes()
    extremes.add_gap(float(model.wall_distance(X_start[loop])[0].min()))
    if p.step_extremes:
        extremes.add_flow(model, 0.0, X_start, relaxation.unpack(setup.y0)[1])

    def add_frames(t: float, X: np.ndarray, s: np.ndarray, evaluation) -> None:
        network, boundary = cell_frames(t / SECONDS_PER_MINUTE, X, X_start, s, model, law, evaluation)
        out_frames.append(network)
        membrane_frames.append(boundary)

    def record(t: float, y: np.ndarray) -> None:
        X, s = relaxation.unpack(y)
        A = relaxation.deformation_gradient(X, s)
        W, J = law.energy_density(A), jacobians(A)
        gap, _ = model.wall_distance(X[loop])
        flux, evaluation = model.leak(t, X, s)
        leak = leak_speed(flux, X[loop])
        if not p.step_extremes:
            extremes.add_values(leak, evaluation.correction_speed)
        row = (t / SECONDS_PER_MINUTE, X[loop, 0].min(), X[loop, 0].max(), gap.min(), W.max(), J.min(),
               aspect_ratios(X, triangles).max(), relaxation.reference_areas(s).min(), areas.area(X),
               leak, evaluation.pressure, evaluation.correction_speed)
        for key, value in zip(keys, row):
            trajectory[key].append(float(value))
        if frames:
            add_frames(t, X, s, evaluation)
        report(t, X)

    rear_start = float(X_start[loop, 0].min())

    def report(t: float, X: np.ndarray) -> None:
        """The run's share done, for ``progress``: the larger of the rear's way to the transit line
        and the simulated time's share of ``t_end`` (a lodged cell's)."""
        if progress is not None:
            way = (float(X[loop, 0].min()) - rear_start) / (p.transit_x - rear_start)
            t_min = t / SECONDS_PER_MINUTE
            progress(t_min, max(way, t_min / p.t_end))

    def rear_past_the_line(t: float, y: np.ndarray) -> float:
        return float(relaxation.unpack(y)[0][loop, 0].min() - p.transit_x)

    crossings = None
    if frames and p.frame_distance > 0.0:

        def travelled(t: float, y: np.ndarray) -> float:
            return (float(relaxation.unpack(y)[0][loop, 0].min()) - rear_start) / p.frame_distance

        def frame_at(t: float, y: np.ndarray) -> None:
            X, s = relaxation.unpack(y)
            add_frames(t, X, s, model.evaluate(t, X, s))

        crossings = Crossings(travelled, frame_at)

    def check(t: float, y: np.ndarray) -> None:
        model.check(t, y)
        X, s = relaxation.unpack(y)
        areas(X)
        gap = float(model.wall_distance(X[loop])[0].min())
        extremes.add_gap(gap)
        if p.step_extremes:
            extremes.add_flow(model, t, X, s)
        deepest[0] = max(deepest[0], model.penetration(X))
        last[0] = (t, y.copy())
        if samples is not None:
            samples.add(t, X, s, gap)
        report(t, X)

    start = time.perf_counter()
    try:
        with threadpool_limits(p.blas_threads or None, user_api="blas"), kernel_threads(p.kernel_threads):
            stats = integrate_adaptive(
                model, setup.y0, t_out, scheme=_scheme(p), rtol=p.rtol, atol=p.atol, dt_min=p.dt_min,
                on_output=record, check=check, event=rear_past_the_line, crossings=crossings,
                likely_cause=model.likely_cause,
                jacobian=model.jacobian if ADAPTIVE[p.integrator].needs_jacobian else None,
                newton_blocks=model.newton_blocks if p.newton_elimination else None,
                admissible=model.admissible if model.contact.has_admissible_set else None,
                resolution=model.gap_resolution if model.contact.has_admissible_set else None,
            )
    except NumericalFailure as failure:
        # The integrator's last accepted step (not the last output sample), for the CLI to save.
        X, s = relaxation.unpack(failure.y_last)
        failure.times = {"t_s": failure.t_last, "t_min": failure.t_last / SECONDS_PER_MINUTE}
        failure.last_state = Frame(t=failure.times["t_min"], points=X, cells=triangles,
                                   cell_data={"J": jacobians(relaxation.deformation_gradient(X, s)),
                                              "reference_area": relaxation.reference_areas(s)})
        cause = collapsed_reference(relaxation, X, s) or model.contact_cause(X)
        if cause is not None and "likely cause:" in str(failure):
            failure.args = (str(failure).split("; likely cause:")[0] + f"; likely cause: {cause}",)
        raise
    wall = time.perf_counter() - start
    t_last, y_last = last[0]
    rear = loop[int(np.argmin(relaxation.unpack(y_last)[0][loop, 0]))]
    rear_speed = float(relaxation.unpack(model(t_last, y_last))[0][rear, 0]) * SECONDS_PER_MINUTE
    held = _held_menisci(p, model, *relaxation.unpack(y_last)) if stats.t_event is None else None
    return Transit(setup, trajectory, in_time_order(out_frames), in_time_order(membrane_frames),
                   stats, wall, samples.picked() if samples else [], areas.drift,
                   max(deepest[0], model.penetration(relaxation.unpack(setup.y0)[0])), rear_speed, extremes,
                   held)


def _held_menisci(p: CellChannelParams, model: CellModel, X: np.ndarray, s: np.ndarray):
    """The Laplace balance of a cell that did not pass, at its last accepted state
    (:func:`comparisons.menisci.fitted_menisci`: the front beyond the corner's arc, the rear before
    the step's face)."""
    from comparisons.menisci import fitted_menisci

    tensions, wall_force = model.membrane_fields(X, s)
    touching = np.hypot(wall_force[:, 0], wall_force[:, 1]) > 0.0
    return fitted_menisci(X[model.loop], tensions, touching, front_from=p.corner_radius, rear_to=0.0)


def in_time_order(frames: list[Frame]) -> list[Frame]:
    """``frames`` sorted by time, each time once.

    Each step reports its output times' frames, then its crossings'.  A
    crossing may fall on an output time: the last ``frame_distance`` often
    ends on the transit line itself, whose event adds the last sample.  The
    two roots agree to Brent's tolerance, not to the bit, and the ``.pvd``
    writes 12 digits, where ParaView would see one time twice: the first
    frame within 1e-9 of a time (relative) is kept.
    """
    ordered = sorted(frames, key=lambda frame: frame.t)
    kept = ordered[:1]
    for frame in ordered[1:]:
        if frame.t - kept[-1].t > 1e-9 * abs(frame.t):
            kept.append(frame)
    return kept


def _contract(p: CellChannelParams, run: Transit) -> dict:
    trajectory, stats, wall = run.trajectory, run.stats, run.wall
    t, rear = trajectory["t_min"], trajectory["rear_x"]
    if stats.t_event is not None:
        # The crossing of the line, located on the dense output of the step that made it.
        transit_time, reason, status = stats.t_event / SECONDS_PER_MINUTE, None, "passed"
    else:
        transit_time, status = None, "did_not_pass"
        reason = (f"the rear reached x = {max(rear):.3g} µm, short of {p.transit_x:g} µm, by t_end = "
                  f"{p.t_end:g} min")
    summary = stats.summary()
    return {
        "status": status,
        "transit_time_min": transit_time,
        "transit_reason": reason,
        "trajectory": trajectory,
        "dt_mean": summary["dt_mean"], "dt_min": summary["dt_min"], "dt_max": summary["dt_max"],
        "n_rejected": summary["n_rejected"], "n_rhs": summary["n_rhs"], "n_jacobian": summary["n_jacobian"],
        "n_newton_failures": summary["n_newton_failures"], "n_damped_corrections": summary["n_damped_corrections"],
        "integrator": p.integrator, "simulated_min": t[-1], "integration_wall_s": wall,
        "rear_x_final": rear[-1], "front_x_final": trajectory["front_x"][-1],
        "rear_speed_final": run.rear_speed_final, "wall_penetration_max": run.penetration_max,
        "area_drift": run.area_drift, "leak_speed_max": run.extremes.leak_speed_max,
        "min_gap": run.extremes.min_gap, "correction_speed_peak": run.extremes.correction_speed_peak,
        "extremes_over": "steps" if p.step_extremes else "samples",
        "membrane_points": getattr(run.setup.model.membrane, "q", 1),
        **_menisci_fields(run.menisci),
    }


def _menisci_fields(held) -> dict:
    """The result's ``menisci_*`` fields (``docs/result-contract.md``): None for a cell that passed."""
    names = ("front_radius", "rear_radius", "front_tension", "rear_tension", "pressure",
             "single_tension_pressure")
    return {f"menisci_{name}": None if held is None else float(getattr(held, name)) for name in names}


def _walls(p: CellChannelParams) -> dict[str, np.ndarray]:
    return {"walls": p.geometry.wall_segments()}


def run_lagrangian(p: CellChannelParams, *, frames: bool = False, progress=None) -> RunResult:
    """The particle transit (module doc)."""
    run = transit(p, frames=frames, progress=progress)
    return RunResult(
        series=_series(run.trajectory), errors={}, n_steps=run.stats.n_accepted,
        size={"n_nodes": run.setup.n_nodes}, frames=run.frames,
        companion_frames={"membrane": run.membrane_frames} if frames else {},
        extra=_contract(p, run), polylines=_walls(p) if frames else {},
    )


def _series(trajectory: dict) -> dict[str, np.ndarray]:
    """The result's series: time (min), the rear's position and the area inside the membrane."""
    return {"t": np.array(trajectory["t_min"]), "rear_x": np.array(trajectory["rear_x"]),
            "area": np.array(trajectory["area"])}


def fem_check(p: CellChannelParams, model: CellModel, X: np.ndarray, s: np.ndarray) -> dict[str, float]:
    """Fluid velocity at the cell's nodes: Stokeslets against Taylor-Hood with the same forces."""
    from pvfem.channel import ChannelStokes, channel_mesh

    sources, forces, _ = model.sources_and_forces(0.0, X, s)
    solution = model.channel.solve(p.pressure_drop, sources, forces)
    u_stokeslets = model.channel.velocity(solution, X)
    g = p.geometry
    vertices, kinds = g.outline()
    mesh = channel_mesh(vertices, kinds, p.fem_mesh_size, corner_points=g.reentrant_corners(),
                        corner_size=p.fem_corner_size, corner_distance=FEM_GRADING_DISTANCE, refine_points=X,
                        refine_size=max(p.fem_corner_size, 0.5 * p.cell_epsilon),
                        refine_distance=FEM_GRADING_DISTANCE)
    flow = ChannelStokes(mesh, p.mu).solve(p.pressure_drop, sources, forces, p.cell_epsilon)
    u_fem = flow.evaluate(X)[0]
    difference = np.linalg.norm(u_stokeslets - u_fem, axis=1)
    scale = np.linalg.norm(u_fem, axis=1).max()
    gap, _ = g.wall_distance(X[model.loop])
    interior = np.ones(len(X), dtype=bool)
    interior[model.loop] = False
    # The FEM applies only the part of each blob inside the channel (pvfem.channel): at a
    # wall, that part of the membrane's force is missing from the reference.
    from pvfem.channel import blob_mass

    inside = np.array([blob_mass(vertices, x, p.cell_epsilon) for x in sources])
    magnitude = np.linalg.norm(forces, axis=1)
    return {
        "force_outside_rel": float(magnitude @ (1.0 - inside) / magnitude.sum()),
        "u_nodes_max_rel": float(difference.max() / scale),
        "u_nodes_l2_rel": float(np.linalg.norm(difference) / np.linalg.norm(np.linalg.norm(u_fem, axis=1))),
        "u_interior_max_rel": float(difference[interior].max() / scale),
        "worst_node_gap": float(g.wall_distance(X[[int(np.argmax(difference))]])[0][0]),
        "min_gap": float(gap.min()),
        "u_max_stokeslets": solution.u_max, "u_max_fem": flow.u_max, "n_dofs": flow.n_dofs,
    }


SAME_PROBLEM_FORCE_OUTSIDE = 1e-3
"""Largest share of the cell's force beyond a wall at which the FEM and the Stokeslets are held to
solve the same problem: the FEM drops that share, the Stokeslets keep it, and a dropped 0.1 % moves
the velocities by about as much, below the two solvers' agreement away from the walls."""


def fem_checks(p: CellChannelParams, run: Transit) -> list[dict]:
    """:func:`fem_check` at each of ``run``'s snapshots, with its time and whether the two solve the
    same problem there (``same_problem``: :data:`SAME_PROBLEM_FORCE_OUTSIDE`)."""
    checks = []
    for t, X, s in run.snapshots:
        check = fem_check(p, run.setup.model, X, s)
        checks.append({"t_min": t / SECONDS_PER_MINUTE, **check,
                       "same_problem": check["force_outside_rel"] <= SAME_PROBLEM_FORCE_OUTSIDE})
    return checks


def run_fem(p: CellChannelParams, *, frames: bool = False, progress=None) -> RunResult:
    """The particle transit with the fluid solve checked by the FEM at ``fem_snapshots`` accepted
    states spread over the transit and at its closest approach to a wall.

    The errors are the largest over the snapshots where both solve the same problem (the share of
    the force beyond a wall at most :data:`SAME_PROBLEM_FORCE_OUTSIDE`); every snapshot's check,
    contact included, is in ``fem_checks`` with ``same_problem`` saying which it is.
    """
    run = transit(p, frames=frames, progress=progress, snapshots=p.fem_snapshots)
    checks = fem_checks(p, run)
    same = [c for c in checks if c["same_problem"]]
    errors = ({"u_nodes_max_rel": max(c["u_nodes_max_rel"] for c in same),
               "u_nodes_l2_rel": max(c["u_nodes_l2_rel"] for c in same)} if same else {})
    return RunResult(
        series=_series(run.trajectory), errors=errors, n_steps=run.stats.n_accepted,
        size={"n_nodes": run.setup.n_nodes}, frames=run.frames,
        companion_frames={"membrane": run.membrane_frames} if frames else {},
        extra={**_contract(p, run), "fem_checks": checks,
               "fem_same_problem_snapshots": len(same),
               "fem_u_nodes_max_rel_all": max(c["u_nodes_max_rel"] for c in checks)},
        polylines=_walls(p) if frames else {},
    )


SCENE = register(
    Scene(
        name="channel",
        summary=("a cell pushed through the stepped channel, transit time against λ_T (Section 4, Fig. 9); "
                 "fem checks the fluid solve at snapshots (a continuum moving cell is out of scope). "
                 "Defaults: the paper as printed (mu in Pa·s, law=paper, relaxation=node); the report's "
                 "readings section runs the other eleven readings (mu=30: Table 1's 0.5 in Pa·min; "
                 "law=standard; relaxation=element|ucm), and none reproduces Fig. 9, so the defaults stay "
                 "as printed"),
        params=CellChannelParams,
        methods={"lagrangian": run_lagrangian, "fem": run_fem},
        vtk={method: {"channel": CELL_FIELDS, "membrane": MEMBRANE_FIELDS, "walls": ()}
             for method in ("lagrangian", "fem")},
    )
)
