"""Benchmarks: wall time and error of named scene settings (``pvcell bench``).

Speed targets live here, never in the tests.  Each benchmark is one scene,
method and parameter overrides, with the target the issues set.  A time is
the median of ``repeat`` runs in one process after one untimed warm-up run
(which also loads or compiles the numba kernel and lets the OS cache gmsh);
a speed-up is the ratio of two medians measured in the same invocation.
"""

from __future__ import annotations

import copy
import functools
import math
import statistics
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import scipy.linalg

import comparisons.scenes  # noqa: F401  (registers the scenes)
from comparisons.output import write_run
from comparisons.params import InputError, resolve
from comparisons.registry import SCENES


Run = Callable[[], tuple[float, int]]
"""One timed run: returns the measured value (an error) and the number of steps."""


@dataclass(frozen=True)
class Benchmark:
    """One timed setting.

    Attributes
    ----------
    name : str
        Name on the command line (``pvcell bench --only NAME``).
    make : callable
        Builds, untimed, the :data:`Run` to time.
    error : str
        Name of the value the run returns.
    max_seconds, max_error : float or None
        Targets; ``None`` when the benchmark is a baseline.
    doc : str
        What the setting is.
    replaces : str or None
        The benchmark of the design this one replaces: when both run, they are timed in
        turns (one run of each per repeat) and the row gives the ratio of their medians.
    min_speedup : float or None
        Target of that ratio.
    """

    name: str
    make: Callable[[], Run]
    error: str = "U_r_L2_rel"
    max_seconds: float | None = None
    max_error: float | None = None
    doc: str = ""
    replaces: str | None = None
    min_speedup: float | None = None


def scene_run(scene: str, method: str, overrides: dict[str, Any] | None = None, error: str = "U_r_L2_rel",
              *, vtk: bool = False, shared_walls: bool = False):
    """A :attr:`Benchmark.make` that runs a whole scene (meshing and set-up included); with ``vtk``
    it also makes the frames and writes them, as ``pvcell run`` does, to a temporary folder.

    Every run factorises its channel, as ``pvcell run`` does; with ``shared_walls`` it takes the one
    the run before it made (:func:`comparisons.scenes.channel_flow.shared_stokeslets`), as a transit
    does in the report's pool or a sweep's worker after the first of its walls."""

    def make() -> Run:
        from comparisons.scenes.channel_flow import forget_shared_stokeslets

        spec = SCENES[scene]
        params = resolve(spec.params, method, overrides or {}, scene=scene)

        def run() -> tuple[float, int]:
            if not shared_walls:
                forget_shared_stokeslets()
            result = spec.methods[method](params, frames=vtk)
            if vtk:
                with tempfile.TemporaryDirectory() as folder:
                    write_run(Path(folder) / "run", {"scene": scene}, result, write_vtk=True)
            value = result.errors[error] if error in result.errors else result.extra[error]
            return float(value), result.n_steps

        return run

    return make


def _ring_solves(reuse: bool) -> Run:
    """Solve the default channel (~1,000 wall points) for the ring load, moved on every run so
    that each right-hand side is new; with ``reuse`` the system is assembled and factorised
    once, untimed, else inside every run.  The value is the relative residual of the
    pressure-drop constraint (the timing includes that check, one pressure evaluation on 32
    points)."""
    from comparisons.scenes.channel_flow import ChannelFlowParams

    p = ChannelFlowParams(load="ring")
    built = p.stokeslets() if reuse else None
    points, forces = p.ring()
    shifts = iter(np.linspace(0.0, 10.0, 10_000))

    def run() -> tuple[float, int]:
        system = built if reuse else p.stokeslets()
        shifted = points + np.array([next(shifts), 0.0])
        solution = system.solve(p.pressure_drop, shifted, forces)
        return abs(system.mean_pressure_drop(solution) / p.pressure_drop - 1.0), 1

    return run


def channel_solve() -> Run:
    """A new set of regularized forces after the one-time assembly and factorisation: the
    per-step cost of a cell in the channel."""
    return _ring_solves(reuse=True)


def channel_solve_refactor() -> Run:
    """The simpler design beside :func:`channel_solve`: assemble and factorise the channel
    system again for every new force set (what a solver without factorisation reuse pays
    per step)."""
    return _ring_solves(reuse=False)


def _walls(backend: str) -> Callable[[], Run]:
    """The system of the converged ladder's finest walls (wall spacing and ε 0.1 µm, 8,517 unknowns),
    its rows assembled with ``backend``'s kernel and its mirror halves factorised
    (:class:`lagrangian.stokeslets.ChannelStokeslets`), as a transit of the resolved cell makes it
    before its far field.  The value is the pressure drop's relative residual of the Poiseuille
    solve on it."""
    from comparisons.scenes.channel import CellChannelParams

    p = CellChannelParams(**_RESOLVED)

    def make() -> Run:
        def run() -> tuple[float, int]:
            channel = p.stokeslets(force_epsilon=p.cell_epsilon, backend=backend)
            solution = channel.solve(p.pressure_drop)
            return abs(channel.mean_pressure_drop(solution) / p.pressure_drop - 1.0), 1

        return run

    return make


def _decomposition(which: str) -> Callable[[], Run]:
    """The interpolative decomposition of the converged ladder's finest cell's first window (the
    corridor's far entries' kernel rows seen from the box around the cell at its start, widened by the
    scene's ``jacobian_window``), by :func:`lagrangian.far_field._skeleton` (``which="sketch"``) or by
    scipy's ``interp_decomp`` (``"scipy"``), on one BLAS thread as in a transit.  The value is the
    decomposition's largest error relative to the rows' largest entry."""
    from comparisons.scenes.channel import CellChannelParams, build
    from lagrangian import far_field

    decompose = {"sketch": far_field._skeleton, "scipy": far_field.scipy_skeleton}[which]
    p = CellChannelParams(**_RESOLVED)

    def make() -> Run:
        @functools.cache
        def rows() -> tuple[np.ndarray, float]:
            # On the first call, the bench's untimed warm-up: the finest walls and their corridor.
            setup = build(p)
            model, X = setup.model, setup.model.rates.relaxation.unpack(setup.y0)[0]
            sources = model.membrane.sources(X)
            corridor = model.channel.far_field_for(sources)
            box = corridor.window_box(sources, p.jacobian_window)
            return corridor.far_rows(box, far_field.WINDOW_DISTANCE)[2], corridor.tolerance

        def run() -> tuple[float, int]:
            from threadpoolctl import threadpool_limits

            matrix, tolerance = rows()
            with threadpool_limits(1, user_api="blas"):  # as a transit makes its windows (blas_threads = 1)
                skeleton, interpolation = decompose(matrix, tolerance)
            return float(np.abs(interpolation @ matrix[skeleton] - matrix).max() / np.abs(matrix).max()), 1

        return run

    return make


def _cell(call: str, backend: str = "numba", overrides: dict[str, Any] | None = None) -> Callable[[], Run]:
    """One right-hand side (``call="rhs"``) or Jacobian (``"jacobian"``) of the paper's cell
    (66 nodes, 1,068 wall points) at its start; ``backend`` sums the channel's Stokeslets
    (:class:`lagrangian.stokeslets.ChannelStokeslets`), ``overrides`` set the scene's
    parameters.  The value is the largest entry."""

    def make() -> Run:
        from comparisons.scenes.channel import CellChannelParams, build

        p = CellChannelParams(**(overrides or {}))
        p.validate("lagrangian")

        @functools.cache
        def built() -> tuple[Callable, np.ndarray]:
            # On the first call, the bench's untimed warm-up (the finest cell's walls, their LU and
            # far field, take most of a minute): make() itself only checks the settings.
            setup = build(p)
            model, y = setup.model, setup.y0
            model.channel = copy.copy(model.channel)  # not the shared one: its backend is set here
            model.channel.backend = backend
            model(0.0, y)  # the far field's exchange is built on first use
            return (model.jacobian if call == "jacobian" else model), y

        def run() -> tuple[float, int]:
            function, y = built()
            result = function(0.0, y)
            if call == "jacobian":  # a SplitJacobian: its dense rows and its sparse ones
                return float(max(np.abs(result.dense).max(), abs(result.sparse).max())), 1
            return float(np.abs(result).max()), 1

        return run

    return make


def _cell_part(part: str, overrides: dict[str, Any] | None = None) -> Callable[[], Run]:
    """One part of the paper's cell's right-hand side at its start (the channel of
    :class:`~comparisons.scenes.channel.CellChannelParams` with ``overrides``):

    * ``"local"``: the forces on the fluid (network, membrane, wall repulsion), at a state
      that alternates between two so that no part reuses its last result;
    * ``"sums"``: the Stokeslet sums of the exchange, to the channel's points and back;
      ``"sums-libm-log"`` the same with the pair loop and libm's logarithm
      (:func:`lagrangian.compiled.stokeslet_sum_libm`);
    * ``"solve"``: the wall solve (the product with the far-field exchange's matrix, or the
      LU solve of the exact exchange).

    The value is the largest entry of the part's output."""

    def make() -> Run:
        from comparisons.scenes.channel import CellChannelParams, build
        from lagrangian.compiled import stokeslet_sum, stokeslet_sum_back, stokeslet_sum_libm

        p = CellChannelParams(**(overrides or {}))
        p.validate("lagrangian")
        states = iter(np.resize([0.0, 1e-9], 10**7))

        @functools.cache
        def built() -> tuple:
            # On the first call, the bench's untimed warm-up, as for _cell.
            model, y = (setup := build(p)).model, setup.y0
            nodes, s = y[0], y[1]
            channel = model.channel
            X = model.membrane.sources(nodes)  # where the forces sit (the membrane's segments)
            far = model.far_field_tile_of(X) or channel.far_field_for(X)  # the right-hand side's exchange
            points = far.points if far is not None else channel.points
            n_unknowns = len(far.take) + 1 if far is not None else channel.n_unknowns
            shape = (len(points), len(X))
            buffers = np.empty(shape), np.empty(shape), np.empty((len(points), 2)), np.empty_like(X)
            return (model, nodes, s, channel, model.fluid_forces(nodes, s)[0], X, far, points,
                    np.random.default_rng(0).normal(size=n_unknowns), buffers)

        def run() -> tuple[float, int]:
            model, nodes, s, channel, forces, X, far, points, rhs, (iso, dyad, out, back) = built()
            if part == "local":
                value = model.fluid_forces(nodes + next(states), s)[0]
            elif part in ("sums", "sums-libm-log"):
                kernel = stokeslet_sum if part == "sums" else stokeslet_sum_libm
                kernel(points, X, forces, channel.force_epsilon, iso, dyad, out)
                stokeslet_sum_back(points, X, out, iso, dyad, back)
                value = back
            elif far is not None:
                value = far.T @ rhs
            else:
                value = channel._factor.solve(rhs)
            return float(np.abs(value).max()), 1

        return run

    return make


def reading_transit(name: str, relaxation_time: float, **overrides: Any) -> Callable[[], Run]:
    """A :attr:`Benchmark.make` for one run of the readings study (:mod:`comparisons.studies.readings`):
    the channel scene with the reading's ``--set`` values, λ_T and ``overrides``."""

    def make() -> Run:
        from comparisons.studies.readings import READINGS

        return scene_run("channel", "lagrangian", {**READINGS[name], "relaxation_time": relaxation_time,
                                                   **overrides}, "transit_time_min")()

    return make


def four_transits() -> Run:
    """The four transits of Fig. 9 in a pool of two processes (the report's own runner); the
    value is the longest transit time (min), ``nan`` if a case does not pass."""
    from dataclasses import replace

    from comparisons.studies.channel import CASES, FULL, run_all, transit_time

    points = [replace(FULL, relaxation_time=lam, output_interval=0.25) for lam in CASES]

    def run() -> tuple[float, int]:
        runs = run_all(points, quick=False)
        return max(transit_time(r) for r in runs), sum(r.get("n_steps", 0) for r in runs)

    return run


_BEFORE_INTEGRATOR = {"integrator": "bdf-scipy", "jacobian": "forces"}
"""The Newton test and Jacobian of 9b6ab43 (before lagrangian.bdf's cvode test and the flow's Jacobian); the
contact is today's, so that both rows integrate the same model."""

_BEFORE_MIRROR = {"mirror_solve": False}
"""The walls' system as one LU of the whole, as before lagrangian.mirror's halves."""

_BEFORE_NEWTON_CAP = {"newton_iterations": 4}
"""bdf's Newton iteration capped at scipy's four corrections, as before comparisons.scenes.channel.NEWTON_ITERATIONS."""

_BEFORE_BROYDEN = {"newton_updates": "chord", "newton_iterations": 7}
"""bdf's chord Newton iteration with its cap of 7, the design before Broyden's updates (lagrangian.bdf)."""

_ONE_KERNEL_THREAD = {"kernel_threads": 1}
"""The compiled Stokeslet kernels on one numba thread, as before their prange (lagrangian.compiled, "Threads")."""

_BEFORE_CONTACT = {"contact": "paper", **_BEFORE_INTEGRATOR}
"""The contact, Newton test and Jacobian of 9b6ab43 (before lagrangian.contact and lagrangian.bdf)."""

#: The converged ladder's finest λ_T = 2 min cell (comparisons.studies.converged): mesh 0.8 µm (411 nodes),
#: walls and ε 0.1 µm.
_RESOLVED = {"relaxation_time": 2.0, "mesh_size": 0.8, "wall_spacing": 0.1}
_CREEPING = {"pressure_drop": 30.0, "relaxation_time": 2.0}
"""The speed issue's creeping transit, restated for the frictionless contact: the λ_T = 2 min cell at 30 Pa,
below the poroelastic cell's blocking pressure (the report's blocking-pressure section), held at the entrance
until its network relaxes (about 2.5 min), then through.  The issue's 40 Pa run crept only because the
barrier's friction held it: frictionless, it passes in about half a minute, a change of model and not a
speed-up, so the row times a transit that creeps under today's contact."""

_TRANSIT_896D8CA = {"relaxation_time": 2.0, "far_field_tolerance": 0.0, "mobility_refresh_ratio": 0.0,
                    "blas_threads": 0, "newton_elimination": False, "membrane": "nodes", **_BEFORE_CONTACT,
                    **_BEFORE_MIRROR}
"""The λ_T = 2 min transit with the design choices of 896d8ca (the baseline of the speed issue)."""

BENCHMARKS: dict[str, Benchmark] = {
    b.name: b
    for b in (
        Benchmark("expansion-paper", scene_run("expansion", "lagrangian"), max_seconds=1.0, max_error=1e-3,
                  doc="paper setting: 255 nodes, forward Euler, dt = 1e-5 (10^4 steps), compiled kernel"),
        Benchmark("expansion-paper-element", scene_run("expansion", "lagrangian", {"relaxation": "element"}),
                  max_seconds=1.5, max_error=1e-3,
                  doc="the paper setting with Eq. 22 per triangle (target: 1.5x expansion-paper's time)"),
        Benchmark("expansion-paper-ucm", scene_run("expansion", "lagrangian", {"relaxation": "ucm"}),
                  max_seconds=1.5, max_error=1e-3,
                  doc="the paper setting with the upper-convected Maxwell reference per triangle (target as element)"),
        Benchmark("expansion-paper-numpy", scene_run("expansion", "lagrangian", {"backend": "numpy"}),
                  doc="the same with the vectorised numpy kernel (baseline of the speed-up)"),
        Benchmark("expansion-ros2", scene_run("expansion", "lagrangian", {"integrator": "ros2", "dt": 1e-3}),
                  max_error=1e-3, doc="paper mesh, linearly implicit ROS2, dt = 1e-3 (100 steps)"),
        Benchmark("expansion-fem", scene_run("expansion", "fem"), max_seconds=5.0, max_error=1e-5,
                  doc="curved P2, BDF2, fem_mesh_size 0.07, fem_dt = 1e-3"),
        Benchmark("expansion-fem-coupled", scene_run("expansion", "fem", {"model": "coupled"}), max_error=1e-5,
                  doc="the same with the Darcy-Stokes fluid (Taylor-Hood, grad-div), plus the uncoupled run"),
        Benchmark("channel-fem", scene_run("channel-flow", "fem", error="u_max", overrides=None),
                  error="u_max", max_seconds=10.0,
                  doc="Taylor-Hood reference of the default stepped channel (~1e5 DOFs), build and solve"),
        Benchmark("channel-lodged-30pa",
                  scene_run("channel", "lagrangian", {"pressure_drop": 30.0, "relaxation_time": math.inf,
                                                      "t_end": 60.0}, "rear_x_final"),
                  error="rear_x_final", replaces="channel-transit-2min", min_speedup=1 / 5,
                  doc="the poroelastic cell at 30 Pa, below its blocking pressure, lodged at the entrance for 60 min "
                      "of its time, sampled every output_interval = 0.25 min as pvcell run does (the frictionless "
                      "barrier, bdf with the full Jacobian: lagrangian.contact, lagrangian.bdf); target: at most 5 "
                      "times the default transit timed in turns with it"),
        Benchmark("channel-transit-creeping", scene_run("channel", "lagrangian", _CREEPING, "transit_time_min"),
                  error="transit_time_min", replaces="channel-transit-creeping-baseline", min_speedup=8.0,
                  doc="the lambda_T = 2 min cell at 30 Pa, below the poroelastic cell's blocking pressure: held at the "
                      "entrance until its network relaxes, then through (about 3 min of its time); target: 8 times "
                      "as fast as 9b6ab43's integrator on the same model, timed in turns"),
        Benchmark("channel-transit-creeping-baseline",
                  scene_run("channel", "lagrangian", {**_CREEPING, **_BEFORE_INTEGRATOR, **_BEFORE_MIRROR},
                            "transit_time_min"),
                  error="transit_time_min",
                  doc="the same creeping transit with 9b6ab43's integrator: scipy's Newton test and the Jacobian of "
                      "the forces alone (the flow frozen where it is), and its walls' system as one LU, on today's "
                      "frictionless contact (9b6ab43's Eq. 60 holds the cell by friction: another model, another "
                      "transit)"),
        Benchmark("channel-transit-2min-baseline",
                  scene_run("channel", "lagrangian", _TRANSIT_896D8CA, "transit_time_min"),
                  error="transit_time_min",
                  doc="the same transit with the design of 896d8ca: the exact exchange (every wall point, LU "
                      "solve), the mobility formed at every Jacobian, the BLAS library's own threads, BDF's "
                      "dense LU of the whole state, Eq. 60, scipy's Newton test and the forces' Jacobian "
                      "(today's compiled node areas and wall distance speed it too)"),
        Benchmark("channel-transit-2min-baseline-one-thread",
                  scene_run("channel", "lagrangian", {**_TRANSIT_896D8CA, "blas_threads": 1}, "transit_time_min"),
                  error="transit_time_min", replaces="channel-transit-2min-baseline",
                  doc="the baseline with one BLAS thread: the share of the speed-up that the thread choice "
                      "alone gives (comparisons.scenes.channel, blas_threads)"),
        Benchmark("channel-transit-2min", scene_run("channel", "lagrangian", {"relaxation_time": 2.0},
                                                    "transit_time_min"),
                  error="transit_time_min", max_seconds=10.0, replaces="channel-transit-2min-nodes",
                  min_speedup=0.5,
                  doc="cell, lambda_T = 2 min, paper mesh (66 nodes), the closed membrane (segments+correction, "
                      "lagrangian.spreading: 12 quadrature points a segment), bdf, the whole transit (rear past "
                      "x = 51), far walls compressed (lagrangian.stokeslets.FarFieldExchange), the Jacobian's "
                      "mobility kept while the nodes move less than 2.5 ε (lagrangian.cell.CellModel), one BLAS "
                      "thread; target: at most twice the printed membrane's time"),
        Benchmark("channel-transit-2min-newton-4",
                  scene_run("channel", "lagrangian", {"relaxation_time": 2.0, **_BEFORE_NEWTON_CAP},
                            "transit_time_min"),
                  error="transit_time_min", replaces="channel-transit-2min",
                  doc="the same transit with scipy's cap of four corrections on bdf's Newton iteration (the design "
                      "before comparisons.scenes.channel.NEWTON_ITERATIONS): the ratio, below 1, is what the longer "
                      "cap saves (lagrangian.bdf, 'How many iterations')"),
        Benchmark("channel-transit-creeping-untiled",
                  scene_run("channel", "lagrangian", {**_CREEPING, "far_field_tile": 0.0}, "transit_time_min"),
                  error="transit_time_min", replaces="channel-transit-creeping",
                  doc="the creeping transit with every right-hand side and Jacobian through the corridor's "
                      "exchange, not the far field's tiles (far_field_tile = 0): the ratio, below 1, is what the "
                      "tiles save, their builds included (lagrangian.far_field)"),
        Benchmark("channel-transit-2min-untiled",
                  scene_run("channel", "lagrangian", {"relaxation_time": 2.0, "far_field_tile": 0.0},
                            "transit_time_min"),
                  error="transit_time_min", replaces="channel-transit-2min",
                  doc="the lambda_T = 2 min transit through the corridor's exchange (far_field_tile = 0): what the "
                      "tiles save on a transit that builds its own"),
        Benchmark("channel-transit-2min-resolved-untiled",
                  scene_run("channel", "lagrangian", {**_RESOLVED, "far_field_tile": 0.0}, "transit_time_min"),
                  error="transit_time_min", replaces="channel-transit-2min-resolved",
                  doc="the resolved transit through the corridor's exchange (far_field_tile = 0), its 3,576 entries "
                      "in every right-hand side: what the tiles save on the finest walls, their builds included"),
        Benchmark("channel-transit-2min-resolved-untiled-shared-walls",
                  scene_run("channel", "lagrangian", {**_RESOLVED, "far_field_tile": 0.0}, "transit_time_min",
                            shared_walls=True),
                  error="transit_time_min", replaces="channel-transit-2min-resolved-shared-walls",
                  doc="channel-transit-2min-resolved-shared-walls through the corridor's exchange (far_field_tile = "
                      "0): what the tiles save on the finest walls in the report's pool"),
        Benchmark("channel-transit-2min-untiled-shared-walls",
                  scene_run("channel", "lagrangian", {"relaxation_time": 2.0, "far_field_tile": 0.0},
                            "transit_time_min", shared_walls=True),
                  error="transit_time_min", replaces="channel-transit-2min-shared-walls",
                  doc="channel-transit-2min-shared-walls through the corridor's exchange (far_field_tile = 0): what "
                      "the tiles save in the report's pool, where a run finds them built by the runs before it"),
        Benchmark("channel-transit-creeping-newton-4",
                  scene_run("channel", "lagrangian", {**_CREEPING, **_BEFORE_NEWTON_CAP}, "transit_time_min"),
                  error="transit_time_min", replaces="channel-transit-creeping",
                  doc="the creeping transit with scipy's cap of four Newton corrections: what the longer cap saves"),
        Benchmark("channel-transit-2min-resolved-newton-4",
                  scene_run("channel", "lagrangian", {**_RESOLVED, **_BEFORE_NEWTON_CAP}, "transit_time_min"),
                  error="transit_time_min", replaces="channel-transit-2min-resolved",
                  doc="the resolved transit with scipy's cap of four Newton corrections: what the longer cap saves"),
        Benchmark("channel-transit-2min-resolved-chord",
                  scene_run("channel", "lagrangian", {**_RESOLVED, **_BEFORE_BROYDEN}, "transit_time_min"),
                  error="transit_time_min", replaces="channel-transit-2min-resolved",
                  doc="the resolved transit with bdf's chord Newton iteration and its cap of 7, the design before "
                      "Broyden's updates: the ratio, below 1, is what the updates and their cap of 10 save "
                      "(lagrangian.bdf, \"Broyden's updates\")"),
        Benchmark("channel-transit-creeping-chord",
                  scene_run("channel", "lagrangian", {**_CREEPING, **_BEFORE_BROYDEN}, "transit_time_min"),
                  error="transit_time_min", replaces="channel-transit-creeping",
                  doc="the creeping transit with the chord Newton iteration and its cap of 7: what Broyden's "
                      "updates save there"),
        Benchmark("channel-transit-2min-resolved-one-kernel-thread",
                  scene_run("channel", "lagrangian", {**_RESOLVED, **_ONE_KERNEL_THREAD}, "transit_time_min"),
                  error="transit_time_min", replaces="channel-transit-2min-resolved",
                  doc="the resolved transit with the compiled Stokeslet kernels on one thread: the ratio, below 1, "
                      "is what their threads save (lagrangian.compiled, \"Threads\"); the same bits"),
        Benchmark("channel-transit-creeping-one-kernel-thread",
                  scene_run("channel", "lagrangian", {**_CREEPING, **_ONE_KERNEL_THREAD}, "transit_time_min"),
                  error="transit_time_min", replaces="channel-transit-creeping",
                  doc="the creeping transit with the compiled kernels on one thread: what their threads save"),
        Benchmark("channel-transit-2min-sampled-extremes",
                  scene_run("channel", "lagrangian", {"relaxation_time": 2.0, "step_extremes": False},
                            "transit_time_min"),
                  error="transit_time_min", replaces="channel-transit-2min",
                  doc="the same transit with the leak's and the closure's extremes taken at the output samples "
                      "only (step_extremes = false, as the report's runs that do not read them): the ratio is what "
                      "the default's extremes over every accepted step cost (comparisons.scenes.channel.StepExtremes)"),
        Benchmark("channel-transit-2min-vtk", scene_run("channel", "lagrangian", {"relaxation_time": 2.0},
                                                        "transit_time_min", vtk=True),
                  error="transit_time_min", replaces="channel-transit-2min", min_speedup=1 / 1.1,
                  doc="the same transit as `pvcell run channel` makes it: with its VTK frames (one every 1.5 µm "
                      "of the rear's travel, frame_distance, and at each output_interval) made and written; "
                      "target: at most 10 % over the transit without them"),
        Benchmark("channel-transit-2min-nodes", scene_run("channel", "lagrangian",
                                                          {"relaxation_time": 2.0, "membrane": "nodes"},
                                                          "transit_time_min"),
                  error="transit_time_min", replaces="channel-transit-2min-baseline", min_speedup=5.0,
                  doc="the same transit with the paper's membrane as printed (every force a blob at its node; "
                      "the cell's area changes by 17 %): the design of 93d58d2's channel-transit-2min"),
        Benchmark("channel-transit-2min-fine", scene_run("channel", "lagrangian",
                                                         {"relaxation_time": 2.0, "mesh_size": 1.2},
                                                         "transit_time_min"),
                  error="transit_time_min",
                  doc="the same transit on the finer mesh of the sensitivity study (195 nodes, 780 unknowns; "
                      "BDF's Newton matrix by lagrangian.block_lu.BlockSchurLU over the node references)"),
        Benchmark("channel-transit-2min-resolved",
                  scene_run("channel", "lagrangian", _RESOLVED, "transit_time_min"),
                  error="transit_time_min", max_seconds=600.0, replaces="channel-transit-2min-resolved-baseline",
                  min_speedup=3.0,
                  doc="the same transit with the cell's film resolved: mesh 0.8 µm (411 nodes), walls and ε 0.1 µm, "
                      "the finest level of the converged section's ladder (comparisons.studies.converged); targets: "
                      "10 min, and 3 times as fast as 9b6ab43's integrator on it timed in turns"),
        Benchmark("channel-transit-2min-resolved-corridor",
                  scene_run("channel", "lagrangian", {**_RESOLVED, "jacobian_window": 0.0}, "transit_time_min"),
                  error="transit_time_min", replaces="channel-transit-2min-resolved-baseline",
                  doc="the resolved transit with the flow Jacobian through the far field's corridor, not a window "
                      "around the cell (jacobian_window = 0): what lagrangian.far_field's windows save"),
        Benchmark("channel-transit-2min-resolved-dense-walls",
                  scene_run("channel", "lagrangian", {**_RESOLVED, **_BEFORE_MIRROR}, "transit_time_min"),
                  error="transit_time_min", replaces="channel-transit-2min-resolved-baseline",
                  doc="the resolved transit with its walls' system as one LU of the whole (mirror_solve = false): "
                      "what lagrangian.mirror's halves save on the walls' set-up"),
        Benchmark("channel-transit-2min-resolved-baseline",
                  scene_run("channel", "lagrangian", {**_RESOLVED, **_BEFORE_INTEGRATOR, **_BEFORE_MIRROR},
                            "transit_time_min"),
                  error="transit_time_min",
                  doc="the resolved transit with 9b6ab43's integrator (scipy's Newton test, the forces' Jacobian) and "
                      "its walls' system as one LU, on today's contact and far-field exchange: the speed issue's "
                      "baseline of the converged transit"),
        Benchmark("channel-transit-2min-resolved-shared-walls",
                  scene_run("channel", "lagrangian", _RESOLVED, "transit_time_min", shared_walls=True),
                  error="transit_time_min", replaces="channel-transit-2min-resolved",
                  doc="the same transit on the walls the run before it factorised (their system, LU and far-field "
                      "exchange kept: comparisons.scenes.channel_flow.shared_stokeslets), as the report's pool and a "
                      "sweep's workers run every transit after the first of its walls"),
        Benchmark("channel-transit-2min-shared-walls",
                  scene_run("channel", "lagrangian", {"relaxation_time": 2.0}, "transit_time_min", shared_walls=True),
                  error="transit_time_min", replaces="channel-transit-2min",
                  doc="the paper mesh's transit on the walls the run before it factorised (as the resolved row "
                      "above)"),
        Benchmark("channel-transit-2min-graded",
                  scene_run("channel", "lagrangian", {**_TRANSIT_896D8CA, "wall_grading": 0.25}, "transit_time_min"),
                  error="transit_time_min", replaces="channel-transit-2min-baseline",
                  doc="candidate not kept: graded walls (spacing 0.4 to 2 µm away from the narrow section and the "
                      "inlet and outlet, ε following it), exact exchange; fails the u_max bands (module doc of "
                      "comparisons.scenes.channel_flow)"),
        Benchmark("bretherton-film", scene_run("bretherton", "lagrangian", error="film_thickness"),
                  error="film_thickness", replaces="bretherton-film-nodes", min_speedup=1.25,
                  doc="the film benchmark's default run to its steady state (Ca = 0.02, ε = h_law/4, 148 nodes 2ε "
                      "apart, their forces spread along the segments by points ε/2 apart: 590 sources), bdf; "
                      "target: 1.25 times as fast as the nodes-only membrane of the same force layer (both pay "
                      "the same exchange of 590 force points with the walls; the "
                      "segments save the Newton matrix's size)"),
        Benchmark("bretherton-film-nodes", scene_run("bretherton", "lagrangian",
                                                     {"membrane": "nodes", "membrane_spacing_ratio": 0.5},
                                                     error="film_thickness"),
                  error="film_thickness",
                  doc="the same film with every force a blob at its node, 590 nodes ε/2 apart (d914d85's film "
                      "discretisation, with today's compiled own flows): BDF's dense Newton matrix 4x the size"),
        Benchmark("readings-slowest", reading_transit("Pa·min, standard, ucm", 2.0), error="transit_time_min",
                  doc="the slowest run of the readings study's table: Pa·min, standard, ucm, λ_T = 2 min, the "
                      "whole transit (about 4 min of the cell's time)"),
        Benchmark("converged-pa-min-finest",
                  reading_transit("Pa·min, paper, ucm", 2.0, mesh_size=0.8, wall_spacing=0.1),
                  error="transit_time_min", max_seconds=600.0,
                  doc="the converged section's finest level for the Pa·min, paper, ucm reading, λ_T = 2 min: mesh "
                      "0.8 µm (411 nodes), walls and ε 0.1 µm, about 1.5 min of the cell's time; target: 10 min"),
        Benchmark("channel-transit-four", four_transits, error="transit_time_max", max_seconds=600.0,
                  doc="the four models of Fig. 9 (inf, 17, 5, 2 min), whole transits, two processes at a time"),
        Benchmark("channel-cell-bdf", scene_run("channel", "lagrangian", {"t_end": 0.02, "output_interval": 0.004},
                                                "front_x_final"),
                  error="front_x_final",
                  doc="cell, lambda_T = 2 min, paper mesh: the first 1.2 s (arrival at the entrance), bdf"),
        Benchmark("channel-cell-rkf45",
                  scene_run("channel", "lagrangian", {"t_end": 0.02, "output_interval": 0.004, "integrator": "rkf45"},
                            "front_x_final"),
                  error="front_x_final", doc="the same with the paper's Runge-Kutta-Fehlberg 4(5)"),
        Benchmark("cell-rhs", _cell("rhs"), error="max_abs",
                  doc="one right-hand side of the paper's cell: forces, channel solve, velocities (numba sums)"),
        Benchmark("cell-rhs-untiled", _cell("rhs", overrides={"far_field_tile": 0.0}), error="max_abs",
                  doc="the same through the corridor's exchange, not the far field's tile (far_field_tile = 0)"),
        Benchmark("cell-rhs-numpy", _cell("rhs", "numpy"), error="max_abs",
                  doc="the same with the numpy Stokeslet sums (baseline of the compiled exchange)"),
        Benchmark("cell-rhs-baseline", _cell("rhs", overrides={"far_field_tolerance": 0.0}), error="max_abs",
                  doc="one right-hand side with the exact exchange (every wall point, LU solve): 896d8ca's"),
        Benchmark("cell-rhs-local", _cell_part("local"), error="max_abs",
                  doc="part of cell-rhs: the forces on the fluid (network, membrane, wall repulsion)"),
        Benchmark("cell-rhs-sums", _cell_part("sums"), error="max_abs", replaces="cell-rhs-sums-libm-log",
                  doc="part of cell-rhs: the Stokeslet sums to the near and skeleton points and back (a "
                      "target at a time, the logarithm in vectorised passes: lagrangian.compiled)"),
        Benchmark("cell-rhs-sums-libm-log", _cell_part("sums-libm-log"), error="max_abs",
                  doc="the same sums pair by pair with libm's scalar logarithm (the loop before the passes)"),
        Benchmark("cell-rhs-solve", _cell_part("solve"), error="max_abs",
                  doc="part of cell-rhs: the wall solve (product with the far-field exchange's matrix)"),
        Benchmark("cell-rhs-solve-baseline", _cell_part("solve", {"far_field_tolerance": 0.0}), error="max_abs",
                  doc="the same part of the exact exchange: the LU solve of the whole wall system"),
        Benchmark("cell-rhs-sums-baseline", _cell_part("sums", {"far_field_tolerance": 0.0}), error="max_abs",
                  doc="the same part of the exact exchange: sums over every wall point"),
        Benchmark("cell-jacobian", _cell("jacobian"), error="max_abs",
                  doc="one bdf Jacobian of the paper's cell: grouped differences and the far-field mobility"),
        Benchmark("cell-jacobian-resolved", _cell("jacobian", overrides={"mesh_size": 0.8, "wall_spacing": 0.1}),
                  error="max_abs", replaces="cell-jacobian-resolved-corridor",
                  doc="one bdf Jacobian of the converged ladder's finest cell (411 nodes, 1,356 sources, walls and "
                      "epsilon 0.1 µm): the flow's part through the far field's window around the cell "
                      "(lagrangian.far_field; the window made in the warm-up, as a run keeps it while its sources "
                      "stay inside)"),
        Benchmark("cell-jacobian-resolved-corridor",
                  _cell("jacobian", overrides={"mesh_size": 0.8, "wall_spacing": 0.1, "jacobian_window": 0.0}),
                  error="max_abs",
                  doc="the same through the far field's corridor, its 3,577-row exchange (jacobian_window = 0)"),
        Benchmark("cell-jacobian-baseline", _cell("jacobian", overrides={"far_field_tolerance": 0.0}),
                  error="max_abs",
                  doc="the same with the exact exchange's single-precision mobility (896d8ca)"),
        Benchmark("channel-solve", channel_solve, error="pressure_drop_rel", max_seconds=5e-3, max_error=1e-9,
                  doc="channel, ~1,000 wall points: one new force set after the one-time factorisation"),
        Benchmark("channel-solve-refactor", channel_solve_refactor, error="pressure_drop_rel", max_error=1e-9,
                  doc="the same, assembling and factorising again for each force set (baseline)"),
        Benchmark("far-field-window-decomposition", _decomposition("sketch"), error="max_rel", max_error=1e-8,
                  replaces="far-field-window-decomposition-scipy",
                  doc="the interpolative decomposition of the finest cell's first window (its far entries' kernel "
                      "rows seen from the box around the cell): a Gaussian sketch sized by its singular values, "
                      "then one column-pivoted QR (lagrangian.far_field._skeleton)"),
        Benchmark("far-field-window-decomposition-scipy", _decomposition("scipy"), error="max_rel", max_error=1e-8,
                  doc="the same by scipy's randomized interp_decomp, seeded alike: the design before"),
        Benchmark("channel-walls-resolved", _walls("numba"), error="pressure_drop_rel", max_error=1e-9,
                  replaces="channel-walls-resolved-numpy-assembly",
                  doc="the converged ladder's finest walls' system (8,517 unknowns): its rows by the compiled "
                      "kernel (ChannelStokeslets.kernel_matrix) and its mirror halves' LUs, as the resolved "
                      "transit makes them"),
        Benchmark("channel-walls-resolved-numpy-assembly", _walls("numpy"), error="pressure_drop_rel",
                  max_error=1e-9,
                  doc="the same with the rows by numpy's broadcast kernel (lagrangian.stokeslets.velocity_matrix): "
                      "the design before"),
    )
}

#: Speed-ups reported as the ratio of two benchmarks' medians: (name, slow, fast).
RATIOS = (("compiled kernel speed-up", "expansion-paper-numpy", "expansion-paper"),
          ("ros2 (dt 1e-3) over euler (dt 1e-5) at the same error", "expansion-paper", "expansion-ros2"),
          ("factorisation reuse per force set", "channel-solve-refactor", "channel-solve"),
          ("bdf over rkf45 for the cell", "channel-cell-rkf45", "channel-cell-bdf"),
          ("compiled Stokeslet exchange per cell right-hand side", "cell-rhs-numpy", "cell-rhs"),
          ("cost of the element relaxation over node (target <= 1.5)", "expansion-paper-element", "expansion-paper"),
          ("cost of the ucm relaxation over node (target <= 1.5)", "expansion-paper-ucm", "expansion-paper"),
          ("far-field exchange per cell right-hand side", "cell-rhs-baseline", "cell-rhs"),
          ("far-field tile per cell right-hand side", "cell-rhs-untiled", "cell-rhs"),
          ("far-field exchange per cell Jacobian", "cell-jacobian-baseline", "cell-jacobian"),
          ("far-field wall solve", "cell-rhs-solve-baseline", "cell-rhs-solve"),
          ("far-field Stokeslet sums", "cell-rhs-sums-baseline", "cell-rhs-sums"))


def run_benchmarks(names: list[str] | None = None, repeat: int = 5) -> tuple[list[dict], list[dict]]:
    """Time the named benchmarks (all when ``names`` is None).

    Returns
    -------
    rows : list of dict
        Per benchmark: name, doc, median/min/max seconds, the error, and
        whether each target is met (``None`` when there is none).
    ratios : list of dict
        The :data:`RATIOS` whose two benchmarks both ran.
    """
    names = list(BENCHMARKS) if names is None else names
    unknown = [n for n in names if n not in BENCHMARKS]
    if unknown:
        raise InputError(f"unknown benchmark '{unknown[0]}'; available: {', '.join(BENCHMARKS)}")
    if repeat < 1:
        raise InputError(f"--repeat must be at least 1, got {repeat}")
    runs = {n: BENCHMARKS[n].make() for n in names}  # all input checked before any timing
    # A benchmark and the one it replaces are timed in turns, so that both see the same machine.
    # Whichever of the two is named first (`--only` in either order).
    rounds: list[list[str]] = []
    for name in names:
        partner = BENCHMARKS[name].replaces
        linked = [group for group in rounds
                  if partner in group or any(BENCHMARKS[other].replaces == name for other in group)]
        if linked:
            linked[0].append(name)
        else:
            rounds.append([name])
    rows, medians, measured = [], {}, {}
    for group in rounds:
        times: dict[str, list[float]] = {n: [] for n in group}
        results = {n: runs[n]() for n in group}  # warm-up (numba cache load, gmsh, BLAS), not timed
        for _ in range(repeat):
            for name in group:
                start = time.perf_counter()
                results[name] = runs[name]()
                times[name].append(time.perf_counter() - start)
        for name in group:
            measured[name] = (times[name], *results[name])
    for name in names:
        b = BENCHMARKS[name]
        times, value, n_steps = measured[name]
        medians[name] = statistics.median(times)
        error = float(value)
        rows.append({
            "name": name, "doc": b.doc, "repeat": repeat,
            "median_s": medians[name], "min_s": min(times), "max_s": max(times),
            "error": b.error, "value": error, "n_steps": n_steps,
            "time_ok": None if b.max_seconds is None else medians[name] <= b.max_seconds,
            "error_ok": None if b.max_error is None else error <= b.max_error,
            "max_seconds": b.max_seconds, "max_error": b.max_error,
            "time_ratio": None if b.max_seconds is None else medians[name] / b.max_seconds,
            "error_ratio": None if b.max_error is None else error / b.max_error,
            "replaces": b.replaces, "min_speedup": b.min_speedup,
        })
    for row in rows:
        partner = row["replaces"]
        row["speedup"] = medians[partner] / row["median_s"] if partner in medians else None
        row["replaced_median_s"] = medians.get(partner)
        row["speedup_ok"] = (None if row["speedup"] is None or row["min_speedup"] is None
                             else row["speedup"] >= row["min_speedup"])
    ratios = [
        {"name": label, "slow": slow, "fast": fast, "ratio": medians[slow] / medians[fast]}
        for label, slow, fast in RATIOS if slow in medians and fast in medians
    ]
    return rows, ratios


def format_rows(rows: list[dict], ratios: list[dict]) -> str:
    """A plain-text table of :func:`run_benchmarks`' output."""

    def mark(ok):
        return "" if ok is None else (" ok" if ok else " MISSED")

    lines = [f"{'benchmark':24s} {'median s':>9s} {'(min-max)':>17s} {'steps':>6s}  error"]
    for r in rows:
        target_t = (f" (target <= {r['max_seconds']:g} s, measured/target {r['median_s'] / r['max_seconds']:.2f}"
                    f"{mark(r['time_ok'])})" if r["max_seconds"] else "")
        target_e = (f" (target <= {r['max_error']:g}, measured/target {r['error_ratio']:.2g}{mark(r['error_ok'])})"
                    if r["max_error"] else "")
        speedup = ""
        if r.get("speedup") is not None:
            wanted = f", target >= {r['min_speedup']:g}x{mark(r['speedup_ok'])}" if r["min_speedup"] else ""
            speedup = f" ({r['speedup']:.2f}x faster than {r['replaces']}, run in turns{wanted})"
        lines.append(
            f"{r['name']:24s} {r['median_s']:9.4g} {r['min_s']:8.4g}-{r['max_s']:<8.4g} {r['n_steps']:6d}  "
            f"{r['error']} = {r['value']:.3e}{target_e}{target_t}{speedup}"
        )
    for q in ratios:
        lines.append(f"{q['name']}: {q['ratio']:.1f}x ({q['slow']} / {q['fast']}, medians of this run)")
    return "\n".join(lines)


def format_markdown(rows: list[dict], ratios: list[dict]) -> str:
    """:func:`run_benchmarks`' output as Markdown: one table of settings, one of speed-ups.

    The tables ``docs/benchmarks.md`` is regenerated with (``pvcell bench --markdown``).  They
    name no commit and no date: whoever pastes them says where and when they were measured.
    """
    from comparisons.reporting import markdown_table

    def target(limit, ratio, ok, unit=""):
        if limit is None:
            return ""
        return f"≤ {limit:g}{unit}: {ratio:.2g} ({'met' if ok else 'missed'})"

    table = markdown_table(
        ["benchmark", "setting", "median s (min–max)", "runs", "steps", "value", "time target: measured/target",
         "value target: measured/target"],
        [[r["name"], r["doc"], f"{r['median_s']:.4g} ({r['min_s']:.4g}–{r['max_s']:.4g})", r["repeat"],
          r["n_steps"], f"{r['error']} = {r['value']:.3e}",
          target(r["max_seconds"], r["time_ratio"], r["time_ok"], " s"),
          target(r["max_error"], r["error_ratio"], r["error_ok"])] for r in rows])
    if not ratios:
        return table
    speedups = markdown_table(["speed-up", "slower / faster", "ratio of medians"],
                              [[q["name"], f"`{q['slow']}` / `{q['fast']}`", f"{q['ratio']:.1f}×"] for q in ratios])
    return table + "\n" + speedups
