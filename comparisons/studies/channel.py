"""Report section for the cell in the channel (paper Section 4, Fig. 9).

Every number comes from the ``channel`` scene (:mod:`comparisons.scenes.channel`):
the transit of the four cytoskeleton models of Fig. 9, the entrance corner's
radius that decides whether the cell passes at all, the transit's
sensitivity to the discretisation, mesh quality over time, the cost of each
integrator and the FEM check of the fluid solves.  Full runs go one per
core in the sweep's process pool (one BLAS thread each).

The sensitivity study varies one choice at a time (the discretisation,
with two finer meshes of 123 and 195 nodes, and the details the paper
leaves open) for the two extreme models, the poroelastic and the
λ_T = 2 min cell, whose order is the paper's claim; a transit at the
paper's resolution is the report's most expensive computation (its cost is
the ``channel-transit-2min`` row of ``pvcell bench``).
"""

from __future__ import annotations

import math
import threading
from concurrent.futures import Future, as_completed
from contextlib import contextmanager
from typing import Callable, Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np

from comparisons import cache
from comparisons.cache import memo
from comparisons.reporting import claim, markdown_table, ordering_verdict, publish, save_table, section
from comparisons.speed import speed_chart
from comparisons.scenes.channel import CellChannelParams, run_lagrangian, transit
from comparisons.scenes.channel import fem_checks as scene_fem_checks
from lagrangian.diagnostics import NumericalFailure
from lagrangian.contact import CONTACTS

#: The cytoskeleton models of Fig. 9: λ_T in minutes, inf = poroelastic.
CASES = (math.inf, 17.0, 5.0, 2.0)
#: The paper's transit times (Section 4.4): about 30 min poroelastic, "an order of magnitude"
#: less for λ_T = 2 min; 5 and 17 min are shown between them without numbers.
PAPER_TRANSIT_MIN = {math.inf: "≈ 30", 17.0: "between", 5.0: "between", 2.0: "≈ 3 (a tenth)"}

#: The report's runs read their trajectories, their transits and their area drift, not the leak's or the
#: closure's extremes over every step, which cost a flow evaluation per step (``step_extremes``; the closed
#: membrane's section, which reports the leak, turns them on): the same steps, the same numbers.
FULL = CellChannelParams(output_interval=0.005, step_extremes=False)
QUICK = CellChannelParams(mesh_size=3.0, wall_spacing=1.6, t_end=0.004, output_interval=0.002, step_extremes=False)
#: Quick mode (inside the test suite) runs the two extremes only.
QUICK_CASES = (math.inf, 2.0)
#: Entrance corner radii (µm) of the study that shows which open detail decides the transit.
#: (The default radius, 2 µm, is the Fig. 9 run itself.)
CORNER_RADII = (0.0, 0.5, 1.0)
QUICK_CORNER_RADII = (0.0,)
CORNER_T_END = 0.5  # min: a cell that passes does so in about 0.09 min, a lodged one stays
#: The models of the corner study: the two extremes.
CORNER_CASES = (math.inf, 2.0)
QUICK_CORNER_CASES = (2.0,)
#: Sensitivity of the transits: (parameter, value) away from the default, one at a time: the
#: discretisation (two finer meshes, the cell's ε, the wall spacing, δ_w, the tolerance), the
#: membrane's reference, and the details the paper leaves open (the cell's start, the inlet's
#: length, where the mean pressures are taken).
SENSITIVITY = (("mesh_size", 1.6), ("mesh_size", 1.2), ("cell_epsilon_ratio", 2.0), ("wall_spacing", 0.8),
               ("delta_w", 0.1), ("rtol", 1e-4), ("membrane_relaxes", True), ("x_start", -20.0),
               ("inlet_length", 88.0), ("pressure_inset", 5.5))
QUICK_SENSITIVITY = (("mesh_size", 2.5),)
#: The models of the sensitivity study: the two extremes of Fig. 9, whose order is the claim.
SENSITIVITY_CASES = (math.inf, 2.0)
#: The sensitivity settings that change the resolution, not the model: how much the extremes'
#: ratio moves over them is the uncertainty that the ordering claims carry (:func:`resolution_spread`).
RESOLUTION = ("mesh_size", "cell_epsilon_ratio", "wall_spacing", "rtol")
#: Where the strain energy of Fig. 9 a-c is compared: the rear at the narrow section's middle (µm).
W_POSITION = 25.5
#: Integrators of the cost study, over the first simulated seconds of the λ_T = 2 min case.
COST_INTEGRATORS = ("bdf", "rkf45", "dopri54", "ros34pw2")
QUICK_COST_INTEGRATORS = ("bdf", "rkf45")
COST_T_END = 0.02  # min
#: The cost runs' output samples over COST_T_END (none of them read but the last).  The readings'
#: RKF45 windows (:mod:`comparisons.studies.readings`) take the same, so that the printed reading's
#: window is this study's RKF45 run at the default rtol, run once for both: a run's numbers do not
#: depend on its output interval (the steps are the same), its cache key does.
COST_SAMPLES = 5
#: The cost study's accuracy reference: bdf at this tolerance (its front position at COST_T_END).
COST_REFERENCE_RTOL = 1e-5
#: Tighter tolerances of the speed-against-accuracy chart, beside each scheme at the default rtol.
COST_TIGHT = (("bdf", 1e-4), ("rkf45", 1e-4))
#: The cases of the transit GIFs.
GIF_CASES = (math.inf, 2.0)
#: The contact comparison's loads beside Fig. 9's: the 40 Pa cell (lodged by the barrier's friction, passing
#: without it) and the moduli x10 at 190 Pa (lodged by the network).
CONTACT_LOADS = (("ΔP = 40 Pa", {"pressure_drop": 40.0}),
                 ("moduli ×10", {"shear_modulus": 1425.0, "bulk_modulus": 2850.0}))
CACHE_NAME = "channel-transit"


def _label(relaxation_time: float) -> str:
    return "poroelastic" if math.isinf(relaxation_time) else f"λ_T = {relaxation_time:g} min"


def _run(p: CellChannelParams, frames: bool = False) -> dict:
    """One transit as plain data (picklable for the pool); a numerical failure is a result too."""
    try:
        result = run_lagrangian(p, frames=frames)
    except NumericalFailure as failure:
        # The last accepted state, for the failures section to save beside the message.
        return {"params": p, "failure": str(failure), "last_state": getattr(failure, "last_state", None),
                "failure_times": getattr(failure, "times", {})}
    return {"params": p, "extra": result.extra, "frames": result.frames, "n_steps": result.n_steps}


class TransitPool:
    """The report's transits on every core, started before the sections that need them.

    A full report's cost is its transits, and the sections before the cell's
    (shear, expansion, the channel's flow; later the cell relaxing in free
    fluid) run serially in the report's own process.  :meth:`prefetch` queues
    the transits that are known up front, longest first, and runs them one at
    a time while those sections hold the other core; the first section to ask
    for transits (:func:`run_all`) calls :meth:`boost`, and from then on every
    core runs them.  A transit is computed once: :func:`run_all` waits for a
    queued or running one rather than starting it again, and stores each
    result in the cache as it collects it (so the progress bars count it in
    the section that uses it).

    Parameters
    ----------
    executor : concurrent.futures.Executor
        Its workers (the sweep's spawned pool, one BLAS thread each).
    jobs : int
        How many transits run at once after :meth:`boost` (one before).
    """

    def __init__(self, executor, jobs: int) -> None:
        import threading
        from collections import deque

        self._executor, self._jobs, self._limit = executor, jobs, 1
        self._queue: deque = deque()
        self._futures: dict[tuple, Future] = {}
        self._calls: dict[tuple, tuple] = {}  # a prefetched call's key -> (function, args)
        self._running = 0
        self._lock = threading.RLock()  # a done callback may run inside _fill, in its thread

    def submit(self, p: CellChannelParams, frames: bool) -> Future:
        """The future result of ``_run(p, frames)``: the one already queued or running, or a new one."""
        key = (p, frames)
        with self._lock:
            if not frames and (p, True) in self._futures:  # the run with frames serves this one too
                key = (p, True)
            if key not in self._futures:
                self._futures[key] = Future()
                self._queue.append(key)
            future = self._futures[key]
        self._fill()
        return future

    def prefetch(self, points: list[tuple[CellChannelParams, bool]]) -> None:
        """Queue every ``(params, frames)`` that the cache does not hold."""
        for p, flag in points:
            if not cache.ACTIVE.holds(CACHE_NAME, _cache_key(p, flag)):
                self.submit(p, flag)

    def prefetch_calls(self, calls: list[tuple[Callable, tuple]]) -> None:
        """Queue, after the transits, each call ``(function, args)`` of a study's
        :func:`comparisons.cache.memo` computation that the cache does not hold.

        A section that computes in the report's own process (the cell relaxing in free fluid)
        would otherwise run its calls one at a time at the report's end, when the transits are
        done and a core has nothing to do.  When the section asks for a call
        (:meth:`comparisons.cache.Cache.get`, through :meth:`claim`), it waits for one a worker
        has started, and computes one still queued itself.
        """
        for function, args in calls:
            name, stored = function.cache_name, (tuple(args), {})
            if cache.ACTIVE.holds(name, stored):
                continue
            key = ("call", cache.key(name, *stored))
            with self._lock:
                if key not in self._futures:
                    self._futures[key], self._calls[key] = Future(), (function.uncached, tuple(args))
                    self._queue.append(key)
        self._fill()

    def claim(self, name: str, stored: tuple) -> Future | None:
        """The future of the prefetched call ``(name, stored)`` (the cache's ``(args, kwargs)``) if a
        worker has started it; ``None`` if it was never queued, or was still queued and is the
        caller's to compute now (it leaves the queue)."""
        key = ("call", cache.key(name, *stored))
        with self._lock:
            if key not in self._futures:
                return None
            if key in self._queue:
                self._queue.remove(key)
                del self._futures[key], self._calls[key]
                return None
            return self._futures[key]

    def boost(self) -> None:
        """Run ``jobs`` transits at once from now on."""
        self._limit = self._jobs
        self._fill()

    def _fill(self) -> None:
        with self._lock:
            while self._queue and self._running < self._limit:
                key = self._queue.popleft()
                self._running += 1
                function, args = self._calls.get(key, (_run, key))
                self._executor.submit(function, *args).add_done_callback(
                    lambda done, key=key: self._finished(key, done))

    def _finished(self, key: tuple, done: Future) -> None:
        with self._lock:
            self._running -= 1
        target = self._futures[key]
        if done.cancelled():
            target.cancel()
        elif done.exception() is not None:
            target.set_exception(done.exception())
        else:
            target.set_result(done.result())
        self._fill()

    def cancel(self) -> None:
        """Drop the queued transits (the running ones finish)."""
        with self._lock:
            for key in self._queue:
                self._futures[key].cancel()
            self._queue.clear()


def _cache_key(p: CellChannelParams, frames: bool) -> tuple[CellChannelParams, bool]:
    """The cache entry that answers ``(p, frames)``: a stored run with frames holds everything one
    without them does."""
    if not frames and not cache.ACTIVE.holds(CACHE_NAME, (p, False)) and cache.ACTIVE.holds(CACHE_NAME, (p, True)):
        return p, True
    return p, frames


#: The report's pool while a full report runs (:func:`transit_pool`), else ``None``.
POOL: TransitPool | None = None


@contextmanager
def transit_pool(points: list[tuple[CellChannelParams, bool]]) -> Iterator[TransitPool]:
    """A :class:`TransitPool` on every core with ``points`` queued, as :data:`POOL` while it lasts."""
    global POOL
    from comparisons.sweep import _stop, default_jobs, local_executor

    jobs = default_jobs()
    executor = local_executor(jobs)(jobs)
    POOL = TransitPool(executor, jobs)
    try:
        # Finest first (walls, then meshes): the longest runs, which would otherwise leave a core idle at the
        # end; the runs of the same walls together, so that a worker takes the channel its last run factorised
        # (comparisons.scenes.channel_flow.shared_stokeslets).
        POOL.prefetch(sorted(points, key=lambda item: (item[0].wall_spacing, item[0].mesh_size,
                                                       repr(item[0].walls_key()))))
        yield POOL
    except BaseException:
        POOL.cancel()
        _stop(executor)  # an interrupt or a failed section: no transit is waited for
        raise
    else:
        POOL.cancel()
        executor.shutdown(wait=True)
    finally:
        POOL = None


def run_all(points: list[CellChannelParams], quick: bool, frames: bool | list[bool] = False) -> list[dict]:
    """Run every parameter set: serially when quick (inside the test suite), else one per core.

    Each run goes through the report's cache (:mod:`comparisons.cache`): only
    the runs it does not hold are computed, and each is stored as it arrives.
    ``frames`` is one flag for all or one per point.  Give the longest runs
    first: the pool hands out points in order, so a long one last leaves a
    core idle.  During a full report the runs go to its :class:`TransitPool`.
    """
    flags = [frames] * len(points) if isinstance(frames, bool) else list(frames)
    results: list[dict | None] = [None] * len(points)
    todo = []
    for k, (p, flag) in enumerate(zip(points, flags)):
        found, value = cache.ACTIVE.lookup(CACHE_NAME, _cache_key(p, flag))
        if found:
            results[k] = value
        else:
            todo.append(k)
    # A lone run is made here, not queued behind the pool's prefetched transits; but from one of the
    # threads of a section that runs several bisections at once (comparisons.studies.blocking.ladders)
    # it goes to the pool, so that no two transits share this process.
    alone = len(todo) <= 1 and (POOL is None or threading.current_thread() is threading.main_thread())
    if quick or alone:
        computed = (_run(points[k], flags[k]) for k in todo)
        for k, value in zip(todo, computed):
            cache.ACTIVE.store(CACHE_NAME, (points[k], flags[k]), value)
            results[k] = value
        return results
    if POOL is not None:
        POOL.boost()
        _collect([(POOL.submit(points[k], flags[k]), k) for k in todo], points, flags, results)
        return results
    from comparisons.sweep import default_jobs, local_executor

    # The sweep's pool: one spawned worker per core, one BLAS thread each (OPENBLAS_NUM_THREADS=1).
    with local_executor(default_jobs())(len(todo)) as pool:
        _collect([(pool.submit(_run, points[k], flags[k]), k) for k in todo], points, flags, results)
    return results


def _collect(futures: list[tuple[Future, int]], points: list, flags: list, results: list) -> None:
    """Store each result as it arrives (a future may serve several equal points)."""
    waiting: dict[Future, list[int]] = {}
    for future, k in futures:
        waiting.setdefault(future, []).append(k)
    for future in as_completed(waiting):
        for k in waiting[future]:
            results[k] = future.result()
            cache.ACTIVE.store(CACHE_NAME, (points[k], flags[k]), results[k])


def _outcome(run: dict) -> str:
    if "failure" in run:
        return "failed: " + run["failure"].split(";")[0]
    extra = run["extra"]
    if extra["transit_time_min"] is not None:
        return f"transit in {extra['transit_time_min']:.3g} min"
    return f"no transit by {extra['simulated_min']:g} min (front at x = {extra['front_x_final']:.3g} µm)"


def transit_time(run: dict) -> float:
    """The transit time (min) of one :func:`run_all` result; nan for a failure or no transit."""
    if "failure" in run or run["extra"]["transit_time_min"] is None:
        return math.nan
    return float(run["extra"]["transit_time_min"])


def plot_rear_positions(ax, runs: list[dict], transit_x: float) -> None:
    """Fig. 9's axes: each run's rear against time (the poroelastic cell solid grey, the relaxing ones
    dashed; a failed run is left out) and the line at which a transit ends."""
    for run in runs:
        if "extra" in run:
            lam, tr = run["params"].relaxation_time, run["extra"]["trajectory"]
            ax.plot(tr["t_min"], tr["rear_x"], "-" if math.isinf(lam) else "--", label=_label(lam),
                    color="grey" if math.isinf(lam) else None)
    ax.axhline(transit_x, color="k", ls=":", label=f"end of the narrow section, x = {transit_x:g} µm")
    ax.set_xlabel("time t (min)")
    ax.set_ylabel("rear of the cell, min x on the membrane (µm)")
    ax.legend(fontsize=8)


def _fig9(out: Path, runs: list[dict], base: CellChannelParams) -> str:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4))
    columns: dict[str, list] = {"case": [], "t_min": [], "rear_x": []}
    rows = []
    for run in runs:
        lam = run["params"].relaxation_time
        if "extra" in run:
            tr = run["extra"]["trajectory"]
            columns["case"] += [_label(lam)] * len(tr["t_min"])
            columns["t_min"] += tr["t_min"]
            columns["rear_x"] += tr["rear_x"]
        rows.append([_label(lam), PAPER_TRANSIT_MIN[lam], _outcome(run), _drift(run)])
    plot_rear_positions(ax, runs, base.transit_x)
    ax.set_title("Fig. 9: rear position against time")
    times = {run["params"].relaxation_time: transit_time(run) for run in runs}
    ratio = times.get(math.inf, math.nan) / times.get(2.0, math.nan)
    caption = ("The rear of the cell against time for the cytoskeleton models at the run's resolution and the "
               f"default corner radius {base.corner_radius:g} µm. Poroelastic over λ_T = 2 min transit time: "
               f"{ratio:.4g} (the paper: about 10). The table beside it puts each transit time next to the "
               "paper's; read it with the corner study below: the entrance geometry, which the paper does not "
               "give, decides whether the cell passes, and once it does it passes in seconds, too fast for "
               "any λ_T to matter.")
    return publish(out, "cell_fig9", fig, columns, caption, ["model", "paper (min)", "this project", "area drift"],
                   rows)


def _drift(run: dict) -> str:
    """The run's largest |A/A0 - 1| of the area inside the membrane, as a percentage (— for a failure)."""
    return "—" if "extra" not in run else f"{run['extra']['area_drift']:.2%}"


def _snapshots(out: Path, runs: list[dict], base: CellChannelParams) -> tuple[str, list[list]]:
    """Strain energy density at the same channel position for every case (Fig. 9 a-c), pyvista off screen."""
    from comparisons import pictures

    target = 0.5 * base.narrow_length
    walls = base.geometry.wall_segments()
    pngs, rows = [], []
    for run in runs:
        lam = run["params"].relaxation_time
        if "frames" not in run or not run["frames"]:
            continue
        frames = run["frames"]
        centres = np.array([f.points[:, 0].mean() for f in frames])
        k = int(np.argmin(np.abs(centres - target)))
        frame = frames[k]
        centre_x = float(frame.points[:, 0].mean())
        name = f"cell_snapshot_{_slug(lam)}.png"
        pictures.cell_png(out / name, frame, walls, _label(lam))
        pngs.append(name)
        W = frame.cell_data["strain_energy_density"]
        rows.append([_label(lam), frame.t, centre_x, float(W.min()), float(W.max())])
    if not pngs:
        return "No run produced frames.\n", rows
    table = save_table(out, "cell_snapshots", {k: [r[i] for r in rows] for i, k in enumerate(
        ["case", "t_min", "centre_x", "W_min", "W_max"])})
    images = "\n".join(f"![{p}]({p})" for p in pngs)
    return (f"{images}\n\nStrain energy density W (Eq. 9, Pa; positive in compression, negative in "
            f"expansion) when the cell's centre is nearest x = {target:g} µm (the middle of the narrow "
            "section), or at the last frame for a cell that never gets there; the walls in black. "
            f"Compare the colour of the four cells: the paper reports lower W for smaller λ_T "
            f"(table: [{table}]({table})).\n\n"
            + markdown_table(["model", "t (min)", "centre x (µm)", "W min (Pa)", "W max (Pa)"], rows)), rows


def _mesh_quality(out: Path, runs: list[dict]) -> str:
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.6))
    columns: dict[str, list] = {"case": [], "t_min": [], "min_J": [], "max_aspect_ratio": []}
    rows = []
    for run in runs:
        lam = run["params"].relaxation_time
        if "extra" not in run:
            continue
        tr = run["extra"]["trajectory"]
        ax1.plot(tr["t_min"], tr["min_J"], label=_label(lam))
        ax2.plot(tr["t_min"], tr["max_aspect_ratio"], label=_label(lam))
        for key in ("t_min", "min_J", "max_aspect_ratio"):
            columns[key] += tr[key]
        columns["case"] += [_label(lam)] * len(tr["t_min"])
        rows.append([_label(lam), min(tr["min_J"]), max(tr["max_aspect_ratio"])])
    ax1.set_xlabel("time t (min)")
    ax1.set_ylabel("smallest J over triangles")
    ax2.set_xlabel("time t (min)")
    ax2.set_ylabel("largest aspect ratio (1: equilateral)")
    ax1.legend(fontsize=8)
    caption = ("Mesh quality over the transit: the smallest area ratio J and the largest triangle aspect ratio. "
               "J > 0 throughout means no triangle inverted; a growing aspect ratio is the distortion the "
               "paper's Fig. 10 shows for large strain at small λ_T, where the reference follows the "
               "deformed mesh.")
    return publish(out, "cell_mesh_quality", fig, columns, caption,
                   ["model", "smallest J", "largest aspect ratio"], rows)


def _corner_points(quick: bool, base: CellChannelParams) -> list[CellChannelParams]:
    radii = QUICK_CORNER_RADII if quick else CORNER_RADII
    t_end = base.t_end if quick else CORNER_T_END
    cases = QUICK_CORNER_CASES if quick else CORNER_CASES
    return [replace(base, corner_radius=r, relaxation_time=lam, t_end=t_end) for r in radii for lam in cases]


def _corner_study(out: Path, base: CellChannelParams, points: list[CellChannelParams], runs: list[dict]) -> str:
    t_end = points[0].t_end
    rows = [[p.corner_radius, _label(p.relaxation_time), _outcome(run), _drift(run)] for p, run in zip(points, runs)]
    table = save_table(out, "cell_corners", {
        "corner_radius": [p.corner_radius for p in points], "case": [_label(p.relaxation_time) for p in points],
        "transit_time_min": [transit_time(run) for run in runs], "outcome": [_outcome(run) for run in runs],
    })
    return ("The paper gives the narrow section's width and length but not the shape of its entrance. Eq. 60 "
            "acts at the membrane's nodes, so a sharp corner, or one rounded too little, passes between two of "
            "them and the cell is impaled on it (the `pierced` failure); the barrier contacts (the default among "
            "them) also hold the membrane's segments off the walls' corners. The table gives what each radius does "
            f"with the default contact ({base.corner_radius:g} µm is the runs of Fig. 9). Each run up to "
            f"{t_end:g} min (table: [{table}]({table})):\n\n"
            + markdown_table(["corner radius (µm)", "model", "outcome", "area drift"], rows))


def _contact_points(quick: bool, base: CellChannelParams) -> list[CellChannelParams]:
    """Eq. 60 (``contact=paper``) on Fig. 9's cases, and every contact on the poroelastic cell under
    :data:`CONTACT_LOADS` to 60 min (the Fig. 9 cases with the default contact are the section's own runs)."""
    if quick:
        return [replace(base, relaxation_time=2.0, contact="paper")]
    points = [replace(base, relaxation_time=lam, contact="paper") for lam in CASES]
    for _, load in CONTACT_LOADS:
        for contact in CONTACTS:
            points.append(replace(base, relaxation_time=math.inf, contact=contact, output_interval=1.0, **load))
    return points


def _penetration(run: dict) -> str:
    if "failure" in run:
        return "—"
    return f"{run['extra']['wall_penetration_max']:.2g}"


def _contact_study(points: list[CellChannelParams], runs: list[dict], case_runs: list[dict]) -> str:
    """The contacts side by side (lagrangian.contact): outcome, deepest penetration, area drift, steps."""
    by_case = {run["params"].relaxation_time: run for run in case_runs}
    rows = []
    for p, run in zip(points, runs):
        load = next((name for name, values in CONTACT_LOADS
                     if all(getattr(p, k) == v for k, v in values.items())), "Table 1")
        pairs = [(p.contact, run)]
        if load == "Table 1" and p.relaxation_time in by_case:
            pairs.insert(0, (by_case[p.relaxation_time]["params"].contact, by_case[p.relaxation_time]))
        for contact, r in pairs:
            rows.append([load, _label(p.relaxation_time), contact, _outcome(r), _penetration(r), _drift(r),
                         r.get("n_steps", "—")])
    return ("The walls push the membrane by Eq. 60 at its nodes (`contact=paper`, as printed), by Incremental "
            "Potential Contact's log-barrier along its segments and at the walls' corners (`contact=barrier`), or "
            "by the same barrier without its part along the membrane at each node (`contact=frictionless`, the "
            "default: a frictionless wall leaves the tension one along the membrane it touches; "
            "`lagrangian/contact.py` has the equations and `docs/channel-entrance.md` the reasons). "
            "The penetration is the deepest a membrane point (node or segment point) went into a wall over every "
            "accepted step, or minus the smallest gap if none did (µm); each run is `pvcell run channel --set "
            "contact=... --set relaxation_time=...` with the load's settings (`--set pressure_drop=40`, or "
            "`--set shear_modulus=1425 --set bulk_modulus=2850`).\n\n"
            + markdown_table(["load", "model", "contact", "outcome", "penetration (µm)", "area drift", "steps"], rows))


def _sensitivity_points(quick: bool, base: CellChannelParams) -> list[CellChannelParams]:
    return [replace(base, relaxation_time=lam, **{name: value})
            for name, value in _sensitivity_study(quick) for lam in SENSITIVITY_CASES]


def _sensitivity_study(quick: bool) -> tuple:
    return QUICK_SENSITIVITY if quick else SENSITIVITY


def _sensitivity_groups(quick: bool, runs: list[dict]) -> list[tuple[str, object, list[dict]]]:
    """``(parameter, value, runs of SENSITIVITY_CASES)`` of each setting, from the runs in the
    order of :func:`_sensitivity_points`."""
    n = len(SENSITIVITY_CASES)
    return [(name, value, runs[i * n:(i + 1) * n]) for i, (name, value) in enumerate(_sensitivity_study(quick))]


def _transit_ratio(group: list[dict]) -> float:
    """First case's transit over the last one's (poroelastic over λ_T = 2 min); nan without both."""
    return transit_time(group[0]) / transit_time(group[-1])


def _sensitivity(out: Path, quick: bool, references: list[dict], runs: list[dict]) -> str:
    """``references``: the default runs of :data:`SENSITIVITY_CASES`; ``runs``: the study's, in
    the order of :func:`_sensitivity_points`."""
    rows, columns = [], {"parameter": [], "value": [], "ratio": [], "ordered": []}
    columns.update({f"transit_min_{_slug(lam)}": [] for lam in SENSITIVITY_CASES})
    for name, value, group in [("(default)", "", references)] + _sensitivity_groups(quick, runs):
        times = [transit_time(run) for run in group]
        ratio = _transit_ratio(group)
        ordered = "yes" if ratio > 1.0 else ("no" if ratio <= 1.0 else "")
        rows.append([name, value] + [_outcome(run) for run in group]
                    + ["" if math.isnan(ratio) else f"{ratio:.3f}", ordered, " / ".join(_drift(run) for run in group)])
        for key, item in (("parameter", name), ("value", str(value)), ("ratio", ratio), ("ordered", ordered)):
            columns[key].append(item)
        for lam, t in zip(SENSITIVITY_CASES, times):
            columns[f"transit_min_{_slug(lam)}"].append(t)
    table = save_table(out, "cell_sensitivity", columns)
    labels = [_label(lam) for lam in SENSITIVITY_CASES]
    return ("The transits of the two extreme models as each choice moves away from its default, one at a "
            "time; the ratio is the poroelastic transit over the λ_T = 2 min one (the paper's is about 10), "
            "and 'ordered' says whether the poroelastic cell is the slower; the area drift is each run's "
            "largest |A/A0 - 1|.  `membrane_relaxes = true` lets "
            "the membrane's reference lengths follow its nodes' relaxing reference positions; `x_start`, "
            "`inlet_length` and `pressure_inset` are details the paper does not give "
            f"(table: [{table}]({table})):\n\n"
            + markdown_table(["parameter", "value"] + labels + ["ratio", "ordered", "area drift"], rows))


def _slug(relaxation_time: float) -> str:
    return "poroelastic" if math.isinf(relaxation_time) else f"lambda_{relaxation_time:g}"


def transit_gif_name(relaxation_time: float) -> str:
    """The file name of a case's transit animation (the teaching section links it)."""
    return f"cell_transit_{_slug(relaxation_time)}.gif"


def _cost_points(quick: bool, base: CellChannelParams) -> list[CellChannelParams]:
    """The integrators at the default rtol, then the tighter ones, then the reference (last)."""
    t_end = base.t_end if quick else COST_T_END
    names = QUICK_COST_INTEGRATORS if quick else COST_INTEGRATORS
    short = replace(base, t_end=t_end, output_interval=base.output_interval if quick else t_end / COST_SAMPLES)
    points = [replace(short, integrator=name) for name in names]
    points += [replace(short, integrator=name, rtol=rtol) for name, rtol in COST_TIGHT]
    return points + [replace(short, integrator="bdf", rtol=COST_REFERENCE_RTOL, atol=COST_REFERENCE_RTOL / 10)]


def _cost(out: Path, points: list[CellChannelParams], runs: list[dict]) -> str:
    *points, _ = points  # the last point is the reference
    *runs, reference = runs
    t_end = points[0].t_end
    x_ref = reference["extra"]["front_x_final"] if "extra" in reference else math.nan
    rows, columns = [], {k: [] for k in ("integrator", "rtol", "outcome", "simulated_s", "wall_s", "n_rhs",
                                         "dt_mean_s", "dt_min_s", "n_rejected", "front_x_final",
                                         "front_x_error")}
    for p, run in zip(points, runs):
        if "extra" not in run:
            values = [p.integrator, p.rtol, _outcome(run)] + [math.nan] * 8
            rows.append([p.integrator, p.rtol, _outcome(run), "", "", "", "", ""])
        else:
            e = run["extra"]
            error = abs(e["front_x_final"] - x_ref)
            values = [p.integrator, p.rtol, _outcome(run), 60.0 * e["simulated_min"], e["integration_wall_s"],
                      e["n_rhs"], e["dt_mean"], e["dt_min"], e["n_rejected"], e["front_x_final"], error]
            rows.append([p.integrator, p.rtol, e["integration_wall_s"], e["n_rhs"], e["dt_mean"], e["dt_min"],
                         e["n_rejected"], error])
        for key, value in zip(columns, values):
            columns[key].append(value)
    table = save_table(out, "cell_cost", columns)
    rkf = next((r["extra"] for p, r in zip(points, runs) if p.integrator == "rkf45" and p.rtol == 1e-3
                and "extra" in r), None)
    if rkf is not None:
        claim("Section 4.4", "RKF45 at rtol 1e-3 takes steps of 5.53e-4 min on average", "5.53e-4 min",
              f"{rkf['dt_mean'] / 60:.2e} min over the first {60 * t_end:g} s (arrival and contact)",
              f"pvcell run channel --set integrator=rkf45 --set t_end={t_end:g} "
              f"--set output_interval={points[0].output_interval:g}",
              "holds" if 0.5 <= rkf["dt_mean"] / 60 / 5.53e-4 <= 2 else "does not hold")
    ok = [k for k, r in enumerate(runs) if "extra" in r and math.isfinite(columns["front_x_error"][k])]
    chart = speed_chart(
        out, "cell_speed_accuracy", [points[k].integrator for k in ok],
        [f"{points[k].integrator}, rtol {points[k].rtol:g}" for k in ok],
        [columns["wall_s"][k] for k in ok], [max(columns["front_x_error"][k], 1e-9) for k in ok],
        error_label=f"|front x - reference| at t = {60 * t_end:g} s (µm)",
        caption=(f"Error of the cell's front position after {60 * t_end:g} s against the integration wall time, "
                 f"every scheme at rtol 1e-3 and the two main ones at 1e-4; the reference is bdf at rtol "
                 f"{COST_REFERENCE_RTOL:g} ({reference['extra']['integration_wall_s'] if 'extra' in reference else math.nan:.0f} s). "
                 "One run each; a scheme that crossed a wall is absent. Every scheme lands within 0.1 µm of "
                 "the reference over a displacement of about 10 µm, so the step error is not what separates "
                 "the four models of Fig. 9; differences far below the reference's own tolerance (about "
                 "1e-4 µm) are luck, not accuracy. (Errors are floored at 1e-9 µm for the log axis.)"),
    )
    return (f"Cost of the first {60 * t_end:g} s of the λ_T = 2 min transit (the cell arriving at the entrance "
            "and touching the walls) for each adaptive scheme: wall time and right-hand-side "
            "evaluations (each one channel solve), with the accepted step statistics (bdf does not report "
            f"rejections: -1) and the front position's distance from the bdf rtol = {COST_REFERENCE_RTOL:g} run. "
            f"The paper's RKF45 averaged 0.033 s per step (table: [{table}]({table})).\n\n"
            + markdown_table(["integrator", "rtol", "wall (s)", "RHS evaluations", "mean dt (s)", "smallest dt (s)",
                              "rejected", "front x error (µm)"], rows)
            + "\n#### Speed against accuracy\n\n" + chart)


@memo
def fem_checks(p: CellChannelParams) -> list[dict]:
    """The scene's FEM checks at three accepted states spread over a run of ``p`` and at its closest
    approach to a wall (:func:`comparisons.scenes.channel.fem_checks`)."""
    return scene_fem_checks(p, transit(p, snapshots=3))


def _fem(out: Path, quick: bool, base: CellChannelParams) -> str:
    import matplotlib.pyplot as plt

    p = replace(base, relaxation_time=2.0, t_end=base.t_end if quick else 0.02,
                output_interval=base.output_interval if quick else 0.005)
    if quick:
        p = replace(p, fem_mesh_size=2.0, fem_corner_size=0.05)
    checks = fem_checks(p)
    keys = ("t_min", "min_gap", "force_outside_rel", "same_problem", "u_nodes_max_rel", "u_nodes_l2_rel",
            "u_interior_max_rel", "worst_node_gap",
            "u_max_stokeslets", "u_max_fem", "n_dofs")
    columns = {k: [c[k] for c in checks] for k in keys}
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    ax.semilogy(columns["min_gap"], columns["u_nodes_max_rel"], "o-", label="all nodes, max")
    ax.semilogy(columns["min_gap"], columns["u_interior_max_rel"], "s-", label="interior nodes, max")
    ax.semilogy(columns["min_gap"], columns["u_nodes_l2_rel"], "^-", label="all nodes, RMS")
    ax.set_xscale("log")
    ax.set_xlabel("smallest membrane-wall gap (µm)")
    ax.set_ylabel("|u_Stokeslets - u_FEM| / max |u_FEM|")
    ax.legend(fontsize=8)
    caption = ("Fluid velocity at the cell's nodes from the regularized Stokeslets against the Taylor-Hood "
               "reference solved with the same regularized forces, at three accepted states spread over the "
               "first 1.2 s of the λ_T = 2 min run and at its closest approach to a wall, against how close "
               "the membrane is to a wall. Away from the walls the two agree to the "
               "Stokeslet walls' own error. In contact they cannot: the FEM applies only the part of each "
               "blob inside the channel, and a membrane node 0.03 µm from a wall has 46 % of its blob "
               "(ε = 0.4 µm) beyond it; the column 'force outside' is that share of all the cell's force, "
               "and 'same problem' says where it is below 1e-3 (the scene's fem method takes its errors "
               "there only). The gap itself is resolved by neither method.")
    rows = [[c["t_min"], c["min_gap"], c["force_outside_rel"], "yes" if c["same_problem"] else "no",
             c["u_nodes_max_rel"], c["u_interior_max_rel"], c["u_nodes_l2_rel"]] for c in checks]
    return publish(out, "cell_fem_check", fig, columns, caption,
                   ["t (min)", "min gap (µm)", "force outside", "same problem", "max rel (all)",
                    "max rel (interior)", "RMS rel"], rows)


def _transit_gifs(out: Path, runs: list[dict], base: CellChannelParams) -> str:
    """The transit of the GIF cases as animated GIFs, for watching without ParaView."""
    from comparisons import pictures

    walls = base.geometry.wall_segments()
    parts = []
    for run in runs:
        lam = run["params"].relaxation_time
        if lam not in GIF_CASES or not run.get("frames"):
            continue
        name = transit_gif_name(lam)
        n = pictures.cell_gif(out / name, run["frames"], walls, _label(lam))
        q = run["params"]
        parts.append(f"![{name}]({name})\n\n{_label(lam)}: {n} frames, one each {q.frame_distance:g} µm of the "
                     f"rear's travel and one every {60 * q.output_interval:g} s of simulated time "
                     f"({_outcome(run)}).\n")
    if not parts:
        return "No run produced frames.\n"
    return ("The cell's transit, coloured by the strain energy density W (Pa), the camera following the cell. "
            "The VTK series of the same run (`pvcell run channel --set relaxation_time=2`, `vtk/channel.pvd` "
            "with `vtk/walls.vtu`) shows the same in ParaView.\n\n" + "\n".join(parts))


def strain_energy_at_position(run: dict, position: float = W_POSITION) -> float:
    """The largest strain energy density over the cell (Pa) when its rear passes ``position``,
    interpolated between the samples; nan for a failed run or one whose rear never gets there."""
    if "extra" not in run:
        return math.nan
    tr = run["extra"]["trajectory"]
    rear = np.maximum.accumulate(np.asarray(tr["rear_x"]))
    if rear[-1] < position:
        return math.nan
    return float(np.interp(position, rear, np.asarray(tr["max_strain_energy"])))


def resolution_spread(references: list[dict], groups: list[tuple[str, object, list[dict]]], measure) -> float:
    """How much ``measure(run)``'s ratio between the extreme models (poroelastic over λ_T = 2 min)
    moves, relative, when the resolution changes: the largest ``|r_s / r_0 - 1|`` over the
    :data:`RESOLUTION` settings of the sensitivity study (``groups``), against the default runs
    (``references``); nan when none of them gives a ratio.  The differences between the models
    are counted only beyond it (:func:`comparisons.reporting.ordering_verdict`)."""
    def ratio(group):
        return measure(group[0]) / measure(group[-1])

    base = ratio(references)
    moves = [abs(ratio(group) / base - 1.0) for name, _, group in groups if name in RESOLUTION]
    moves = [m for m in moves if np.isfinite(m)]
    return max(moves) if moves else math.nan


def _ordering_text(values: list[float], unit: str, steps: list[float], spread: float, digits: int = 4) -> str:
    listing = ", ".join(f"{v:.{digits}g}" for v in values)
    return (f"{listing} {unit} (poroelastic, 17, 5, 2); each over the next "
            + ", ".join(f"{r:.4f}" for r in steps) + f", against ±{spread:.2g}, the ratio's spread over "
            f"{', '.join(RESOLUTION)} (the same command gives the same numbers)")


def _claims(runs: list[dict], references: list[dict] = (), groups: list[tuple[str, object, list[dict]]] = ()
            ) -> None:
    """Fig. 9's order of the transit times and Fig. 9 a-c's strain energy at the scene's default (the
    paper's mesh), for the report's summary table.  Section 4.4's transit figures are decided on the
    converged transits (:mod:`comparisons.studies.converged`).

    ``references``: the default runs of :data:`SENSITIVITY_CASES`; ``groups``: ``(parameter,
    value, runs)`` of the sensitivity study.  An ordering holds only where each step is beyond
    the resolution's uncertainty (:func:`resolution_spread`).
    """
    times = {run["params"].relaxation_time: transit_time(run) for run in runs}
    if not all(lam in times for lam in CASES):
        return  # quick mode runs two cases: the claims are the full report's
    command = "pvcell run channel --set relaxation_time=inf|17|5|2"
    spread = resolution_spread(references, groups, transit_time) if references else math.nan
    values = [times[lam] for lam in CASES]
    verdict, steps = ordering_verdict(values, spread)
    claim("Fig. 9", "transit time falls with λ_T: poroelastic > 17 > 5 > 2 min (the paper's mesh, Table 1's ΔP = "
          "190 Pa, G/ΔP = 0.75)", "ordered",
          _ordering_text(values, "min", steps, spread), command, verdict)
    energy = {run["params"].relaxation_time: strain_energy_at_position(run) for run in runs}
    values = [energy[lam] for lam in CASES]
    spread = resolution_spread(references, groups, strain_energy_at_position) if references else math.nan
    verdict, steps = ordering_verdict(values, spread)
    claim("Fig. 9 a-c", "lower strain energy in the narrow section for smaller λ_T (ΔP = 190 Pa)",
          "colour fades with λ_T",
          f"largest W with the rear at x = {W_POSITION:g} µm: " + _ordering_text(values, "Pa", steps, spread),
          # W is read off the trajectory's samples: the command samples as the report does.
          f"{command} --set output_interval={runs[0]['params'].output_interval:g}", verdict)


def _studies(quick: bool) -> dict[str, list[CellChannelParams]]:
    base = QUICK if quick else FULL
    # The Fig. 9 cases keep the scene's per-step extremes, so that the claim's command (the scene's
    # defaults) gives their transits to the last bit: a flow evaluation at every accepted step moves the
    # trajectory by round-off (step_extremes in comparisons.scenes.channel).
    cases = [replace(base, relaxation_time=lam, step_extremes=True) for lam in (QUICK_CASES if quick else CASES)]
    return {"sensitivity": _sensitivity_points(quick, base), "cases": cases,
            "corners": _corner_points(quick, base), "cost": _cost_points(quick, base),
            "contact": _contact_points(quick, base)}


def _with_frames(studies: dict[str, list[CellChannelParams]]) -> list[tuple[CellChannelParams, bool]]:
    """``(params, frames)`` of every run: the Fig. 9 cases keep their frames (VTK, GIFs, snapshots)."""
    return [(p, key == "cases") for key, group in studies.items() for p in group]


def transit_points(quick: bool) -> list[tuple[CellChannelParams, bool]]:
    """Every ``(params, frames)`` transit of this section, for the report's :class:`TransitPool`."""
    return _with_frames(_studies(quick))


@section("channel", "Cell in the channel (paper Section 4, Fig. 9)", order=40)
def build(out: Path, quick: bool) -> str:
    base = QUICK if quick else FULL
    studies = _studies(quick)
    # One pool for every run of the section, longest first (the sensitivity study's fine mesh).
    points, flags = (list(column) for column in zip(*_with_frames(studies)))
    results, runs = iter(run_all(points, quick, frames=flags)), {}
    for key, group in studies.items():
        runs[key] = [next(results) for _ in group]
    case_runs = runs["cases"]
    references = [next(r for r in case_runs if r["params"].relaxation_time == lam) for lam in SENSITIVITY_CASES]
    snapshots, _ = _snapshots(out, case_runs, base)
    _claims(case_runs, references, _sensitivity_groups(quick, runs["sensitivity"]))
    settings = ("quick: 43-node cell, wall points every 1.6 µm, 0.24 s, two models" if quick else
                "full: 66-node cell (the paper's 62 points), wall points every 0.4 µm, up to 60 min")
    parts = [
        f"Settings: {settings}. Each case is `pvcell run channel --set relaxation_time=...` "
        "(`inf` for the poroelastic cell).\n",
        "### Fig. 9: transit against λ_T\n", _fig9(out, case_runs, base),
        "### Strain energy at the same position (Fig. 9 a-c)\n", snapshots,
        "### The transit, animated\n", _transit_gifs(out, case_runs, base),
        "### The walls' contact: Eq. 60, the barrier and the frictionless barrier\n",
        _contact_study(studies["contact"], runs["contact"], case_runs),
        "### The entrance corner decides the transit\n",
        _corner_study(out, base, studies["corners"], runs["corners"]),
        "### Sensitivity to the discretisation and to the membrane's reference\n",
        _sensitivity(out, quick, references, runs["sensitivity"]),
        "### Mesh quality over time\n", _mesh_quality(out, case_runs),
        "### Cost of each integrator\n", _cost(out, studies["cost"], runs["cost"]),
        "### FEM check of the fluid solve\n", _fem(out, quick, base),
    ]
    return "\n".join(parts)
