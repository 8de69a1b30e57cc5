"""Report section for the linear expansion (paper Section 3.2, Figs. 6 and 7, Appendix A).

Every number here comes from the scene's own methods
(:mod:`comparisons.scenes.expansion`) and the Appendix-A series
(:class:`pvfem.analytic.ExpansionSolution`); this module only chooses the
settings, measures (convergence orders, stability limits, wall times),
tabulates and plots.  The measuring helpers (:func:`lagrangian_convergence`,
:func:`fem_mesh_convergence`, :func:`fem_step_convergence`,
:func:`largest_stable_dt`) are public so that the tests
call exactly what the report shows.
"""

from __future__ import annotations

import math
import statistics
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from comparisons import meshing
from comparisons.convergence import fit_order
from comparisons.cache import memo
from comparisons.reporting import claim, markdown_table, publish, save_table, section
from comparisons.speed import fastest_for_targets, pareto_front
from comparisons.scenes.expansion import ExpansionParams, run_fem as _run_fem, run_lagrangian as _run_lagrangian
from lagrangian.diagnostics import NumericalFailure
from lagrangian.elasticity import ForceKernel, JScaledNeoHookean
from lagrangian.integrators import INTEGRATORS
from lagrangian.rates import NetworkRates
from lagrangian.stability import lattice_kappa, predicted_dt_limit, real_stability_limit
from pvfem.analytic import elastic_limit

# The scene runs, through the report's cache (a re-run of an unchanged tree reuses them).
run_fem = memo(_run_fem)
run_lagrangian = memo(_run_lagrangian)

# ---------------------------------------------------------------------------
# Study settings (full report, then the quick variants used by the tests)

#: Snapshot times of Figs. 6a and 7; all are multiples of PROFILE_OUTPUT_DT.
PROFILE_TIMES = (0.002, 0.01, 0.02, 0.05, 0.1)
PROFILE_OUTPUT_DT = 0.002
#: Fig. 6a/7 particle runs: the paper's own setting (255 nodes, forward Euler, dt = 1e-5).
PROFILE_LAGRANGIAN = {"mesh_size": 0.13, "integrator": "euler", "dt": 1e-5}
QUICK_PROFILE_LAGRANGIAN = {"mesh_size": 0.26, "integrator": "ros2", "dt": 1e-3}
#: Fig. 6a FEM run: the scene's default mesh with fem_dt 1e-4, not the default 1e-3: BDF2
#: errors decay like (dt/t)^2 from the jump at t = 0, and at t = 0.002 the default step
#: leaves 4e-2 U0, more than the particle method.
PROFILE_FEM = {"fem_mesh_size": 0.07, "fem_dt": 1e-4}
QUICK_PROFILE_FEM = {"fem_mesh_size": 0.2, "fem_dt": 1e-3}
#: The two relaxation times of Fig. 7.
RELAXATION_TIMES = (0.05, 2.0)

#: Fig. 6b: particle meshes (78 to ~1900 nodes) run with RK4 at a step whose
#: time error is negligible (fourth order; below every mesh's explicit limit,
#: the smallest being ~1.2e-4 on mesh_size 0.045); halved on the finest mesh
#: to show it.
CONVERGENCE_MESHES = (0.26, 0.18, 0.13, 0.09, 0.065, 0.045)
QUICK_CONVERGENCE_MESHES = (0.26, 0.18, 0.13)
CONVERGENCE_INTEGRATOR = "rk4"
CONVERGENCE_DT = 5e-5
QUICK_CONVERGENCE_DT = 2.5e-4
#: The relaxations run beside the node-level Eq. 35 in the Fig. 6b study.
OTHER_RELAXATIONS = ("element", "ucm")
#: Fig. 6b is repeated at U0 / LINEAR_U0_FACTOR, nearer the linear limit of the series.
LINEAR_U0_FACTOR = 10

#: FEM in mesh size at a step whose BDF2 error (~2e-8 U0 at 1e-4) is far below
#: the finest mesh's space error (~2e-6 U0).
FEM_MESHES = (0.3, 0.2, 0.14, 0.1, 0.07, 0.05)
QUICK_FEM_MESHES = (0.2, 0.14, 0.1)
FEM_MESH_DT = 1e-4
QUICK_FEM_MESH_DT = 1e-3
#: FEM in time step on one fine mesh, against the series and against the same
#: mesh at FEM_REF_DT (which isolates the time error from the space error).
FEM_STEP_MESH = 0.05
QUICK_FEM_STEP_MESH = 0.14
#: From 1e-2 on the local orders are 2.7, 2.2, 2.1, 2.0 (at 2e-2 the start is not yet asymptotic).
FEM_STEPS = (1e-2, 5e-3, 2.5e-3, 1.25e-3, 6.25e-4)
QUICK_FEM_STEPS = (1e-2, 5e-3, 2.5e-3)
FEM_REF_DT = 1e-4
QUICK_FEM_REF_DT = 2.5e-4

#: Stability: explicit schemes and meshes of the bisection.
STABILITY_INTEGRATORS = ("euler", "rk4")
STABILITY_MESHES = (0.26, 0.18, 0.13, 0.09, 0.065)
QUICK_STABILITY_MESHES = (0.26,)
#: Steps per bisection run.  Unstable runs measured past the limit fail within
#: ~100-150 steps (the start seeds the fastest modes at O(U0)), so 400 steps
#: classify a step 2 % past the limit; the full report repeats the coarsest
#: mesh with 4x the steps to show the answer does not change.
STABILITY_STEPS = 400
STABILITY_CHECK_FACTOR = 4
STABILITY_RTOL = 0.02
#: A run counts as unstable past this max |U_r| / U0 (the exact solution never exceeds 1).
STABILITY_MAX_U = 1.5

#: Speed against accuracy.  Explicit steps are fractions of each mesh's
#: predicted limit; linearly implicit ones are absolute (no limit); FEM over
#: meshes and BDF2 steps.  Wall time: median of TIMING_REPEATS runs.
SPEED_MESHES = (0.26, 0.13, 0.065)
QUICK_SPEED_MESHES = (0.26,)
SPEED_EXPLICIT_FRACTIONS = (0.9, 0.3, 0.1)
QUICK_SPEED_EXPLICIT_FRACTIONS = (0.9,)
SPEED_IMPLICIT_DTS = (1e-2, 3e-3, 1e-3, 3e-4)
QUICK_SPEED_IMPLICIT_DTS = (1e-2, 1e-3)
SPEED_FEM = [(h, dt) for h in (0.3, 0.2, 0.14, 0.1, 0.07) for dt in (1e-2, 2.5e-3, 1e-3)]
QUICK_SPEED_FEM = [(0.3, 1e-2), (0.2, 1e-3)]
#: Target errors of the fastest-configuration table.
SPEED_TARGETS = (1e-2, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5)
TIMING_REPEATS = 3
QUICK_TIMING_REPEATS = 1

BASE = ExpansionParams()


# ---------------------------------------------------------------------------
# Measurements


def _rel(field: np.ndarray, p: ExpansionParams) -> np.ndarray:
    return np.asarray(field) / p.u0


def lagrangian_convergence(p: ExpansionParams, mesh_sizes, integrator: str, dt: float, *,
                           jobs: int = 1) -> dict[str, np.ndarray]:
    """Errors at ``p.t_end`` of the particle method on each mesh, with sizes.

    The runs are a ``pvcell sweep`` over ``mesh_size`` (:func:`comparisons.sweep.run_grid`),
    kept in the report cache's ``sweeps/`` folder, so a re-run reuses its points as the
    command would; without a cache folder they go to a temporary one.
    """
    import tempfile

    from comparisons import cache
    from comparisons.sweep import run_grid

    q = replace(p, integrator=integrator, dt=dt, output_dt=p.t_end)
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(cache.ACTIVE.folder) / "sweeps" if cache.ACTIVE.folder else Path(scratch)
        # One folder per fixed setting, so that each sweep.csv is one study's table.
        name = f"expansion-lagrangian-{cache.key('convergence', q)[:12]}"
        records = run_grid("expansion", "lagrangian", q, {"mesh_size": list(mesh_sizes)}, folder / name,
                           jobs=jobs, fresh=cache.ACTIVE.fresh)
    failed = [r for r in records if r["status"] != "ok"]
    if failed:
        raise NumericalFailure(f"convergence run mesh_size = {failed[0]['grid']['mesh_size']}: {failed[0]['message']}")
    return {
        "mesh_size": np.array(mesh_sizes, dtype=float),
        **{key: np.array([r["size"][key] for r in records]) for key in ("n_nodes", "mean_edge", "min_edge")},
        **{key: np.array([r["errors"][key] for r in records]) for key in ("U_r_L2_rel", "U_r_Linf_rel")},
    }


def fem_h(n_dofs, radius: float) -> np.ndarray:
    """Spacing of the P2 nodes, ``sqrt(area / n_nodes)`` with ``n_nodes = n_dofs / 2`` (two components)."""
    return np.sqrt(math.pi * radius**2 / (np.asarray(n_dofs, dtype=float) / 2.0))


def fem_mesh_convergence(p: ExpansionParams, mesh_sizes, fem_dt: float) -> dict[str, np.ndarray]:
    """FEM errors at ``p.t_end`` against the series on each ``fem_mesh_size``."""
    runs = [run_fem(replace(p, fem_mesh_size=h, fem_dt=fem_dt, output_dt=p.t_end)) for h in mesh_sizes]
    n_dofs = np.array([r.size["n_dofs"] for r in runs])
    return {
        "fem_mesh_size": np.array(mesh_sizes, dtype=float),
        "n_dofs": n_dofs,
        "h_nodes": fem_h(n_dofs, p.radius),
        "U_r_L2_rel": np.array([r.errors["U_r_L2_rel"] for r in runs]),
        "U_r_Linf_rel": np.array([r.errors["U_r_Linf_rel"] for r in runs]),
    }


def fem_step_convergence(p: ExpansionParams, mesh_size: float, steps, ref_dt: float) -> dict[str, np.ndarray]:
    """FEM errors at ``p.t_end`` for each ``fem_dt`` on one mesh.

    ``U_r_L2_rel``/``U_r_Linf_rel`` are against the series (time and space
    error together); ``time_Linf_rel`` is ``max |U_r(dt) - U_r(ref_dt)| / U0``
    over the nodes of the same mesh, the time error alone.
    """
    def run(dt: float):
        return run_fem(replace(p, fem_mesh_size=mesh_size, fem_dt=dt, output_dt=p.t_end))

    ref = np.asarray(run(ref_dt).extra["snapshots"][-1]["U_r"])
    runs = [run(dt) for dt in steps]
    return {
        "fem_dt": np.array(steps, dtype=float),
        "U_r_L2_rel": np.array([r.errors["U_r_L2_rel"] for r in runs]),
        "U_r_Linf_rel": np.array([r.errors["U_r_Linf_rel"] for r in runs]),
        "time_Linf_rel": np.array(
            [np.max(np.abs(np.asarray(r.extra["snapshots"][-1]["U_r"]) - ref)) / p.u0 for r in runs]
        ),
    }


@dataclass(frozen=True)
class StabilityLimit:
    """Bisection result: ``stable`` ran cleanly, ``unstable`` (≤ (1 + rtol) · stable) did not."""

    integrator: str
    mesh_size: float
    n_nodes: int
    min_edge: float
    predicted: float
    stable: float
    unstable: float
    n_runs: int

    @property
    def ratio(self) -> float:
        """Measured largest stable step over the predicted limit."""
        return self.stable / self.predicted


def is_stable(p: ExpansionParams, integrator: str, dt: float, n_steps: int = STABILITY_STEPS) -> bool:
    """Whether ``n_steps`` steps of ``dt`` run without :class:`NumericalFailure` and keep
    ``max |U_r| <= STABILITY_MAX_U · U0`` at ten snapshots (``t_end = n_steps · dt``)."""
    t_end = n_steps * dt
    q = replace(p, integrator=integrator, dt=dt, t_end=t_end, output_dt=t_end / 10)
    try:
        with np.errstate(all="ignore"):  # a blow-up overflows before the check names it
            run = run_lagrangian(q)
    except NumericalFailure:
        return False
    peak = max(float(np.max(np.abs(s["U_r"]))) for s in run.extra["snapshots"])
    return bool(np.isfinite(peak) and peak <= STABILITY_MAX_U * p.u0)


@memo
def largest_stable_dt(
    p: ExpansionParams,
    integrator: str,
    *,
    rtol: float = STABILITY_RTOL,
    bracket: tuple[float, float] = (0.3, 3.0),
    n_steps: int = STABILITY_STEPS,
) -> StabilityLimit:
    """Largest stable step of an explicit ``integrator`` on ``p.mesh_size``, by bisection.

    The bracket is ``bracket × predicted_dt_limit`` (with the mesh's shortest
    edge); both ends are checked (a ``ValueError`` if the low end is unstable
    or the high end stable) and the bracket is halved geometrically until
    ``unstable / stable - 1 <= rtol``.  Stability is :func:`is_stable` with
    ``n_steps`` steps.
    """
    mesh = meshing.disk(p.radius, p.mesh_size)
    law = JScaledNeoHookean(p.shear_modulus)
    predicted = predicted_dt_limit(INTEGRATORS[integrator], law, p.xi, mesh.min_edge, p.relaxation_time)
    lo, hi = bracket[0] * predicted, bracket[1] * predicted
    if not is_stable(p, integrator, lo, n_steps):
        raise ValueError(f"{integrator}: dt = {lo:.3g} ({bracket[0]} x predicted) is already unstable")
    if is_stable(p, integrator, hi, n_steps):
        raise ValueError(f"{integrator}: dt = {hi:.3g} ({bracket[1]} x predicted) is still stable")
    n_runs = 2
    while hi / lo - 1.0 > rtol:
        mid = math.sqrt(lo * hi)
        if is_stable(p, integrator, mid, n_steps):
            lo = mid
        else:
            hi = mid
        n_runs += 1
    return StabilityLimit(integrator, p.mesh_size, mesh.n_nodes, mesh.min_edge, predicted, lo, hi, n_runs)


def spectral_dt_limit(p: ExpansionParams, integrator: str) -> float:
    """``β / ρ(W)``: the exact linear-stability limit on ``p.mesh_size``, from the spectral
    radius of the network's Jacobian at rest (the matrix the Rosenbrock schemes use;
    its eigenvalues are real and non-positive, :mod:`lagrangian.stability`).  An
    independent check of the bisection, which it should match to its tolerance."""
    from scipy.sparse.linalg import eigs

    mesh = meshing.disk(p.radius, p.mesh_size)
    kernel = ForceKernel(mesh.triangles, mesh.n_nodes)
    rates = NetworkRates(kernel, JScaledNeoHookean(p.shear_modulus), p.relaxation_time, "numpy")
    boundary = np.zeros(mesh.n_nodes, dtype=bool)
    boundary[mesh.boundary] = True
    W = rates.jacobian_at_rest(mesh.points, p.xi, boundary)
    rho = float(np.max(np.abs(eigs(W, k=1, which="LM", return_eigenvectors=False))))
    return real_stability_limit(INTEGRATORS[integrator]) / rho


def wall_time(run, p: ExpansionParams, repeats: int):
    """Median over ``repeats`` of the wall time of ``run(p)`` (``time.perf_counter``), and the last result."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = run(p)
        times.append(time.perf_counter() - start)
    return statistics.median(times), result


# ---------------------------------------------------------------------------
# Figures


def _profile_runs(p: ExpansionParams, quick: bool, *, fem: bool):
    lag = QUICK_PROFILE_LAGRANGIAN if quick else PROFILE_LAGRANGIAN
    q = replace(p, output_dt=PROFILE_OUTPUT_DT, **lag)
    runs = {"lagrangian": run_lagrangian(q)}
    if fem:
        runs["fem"] = run_fem(replace(q, **(QUICK_PROFILE_FEM if quick else PROFILE_FEM)))
    return runs


def _snapshot_at(run, t: float) -> dict:
    return next(s for s in run.extra["snapshots"] if abs(s["t"] - t) < 1e-9)


def _draw_profiles(ax, p: ExpansionParams, runs: dict, columns: dict, rows: list, label: str) -> None:
    """Series lines and each method's nodes at PROFILE_TIMES; fill the table columns and rows."""
    import matplotlib.pyplot as plt

    exact = p.exact()
    r = np.linspace(0.0, p.radius, 401)
    markers = {"lagrangian": ("o", 9, 0.8), "fem": ("x", 6, 0.35)}
    colors = plt.cm.viridis(np.linspace(0.0, 0.9, len(PROFILE_TIMES)))
    for t, color in zip(PROFILE_TIMES, colors):
        ax.plot(r, _rel(exact.velocity(r, t), p), "-", color=color, lw=1.5, label=f"series, t = {t:g}")
        for method, run in runs.items():
            snap = _snapshot_at(run, t)
            r0, U_r = np.asarray(snap["r0"]), np.asarray(snap["U_r"])
            marker, size, alpha = markers[method]
            ax.scatter(r0, _rel(U_r, p), s=size, marker=marker, color=color, alpha=alpha, lw=0.6)
            series = exact.velocity(r0, t)
            n = len(r0)
            columns["case"] += [label] * n
            columns["method"] += [method] * n
            columns["t"] += [t] * n
            columns["r0"] += r0.tolist()
            columns["U_r/U0"] += _rel(U_r, p).tolist()
            columns["series/U0"] += _rel(series, p).tolist()
            rows.append([label, method, t, float(np.max(np.abs(U_r - series)) / p.u0)])
    for method, (marker, _, _) in markers.items():
        if method in runs:
            ax.scatter([], [], marker=marker, color="gray", label=f"{method} nodes")
    ax.set_xlabel("r0 (initial radius, arb. length)")
    ax.set_ylabel("U_r / U0")


def _empty_profile_columns() -> dict[str, list]:
    return {"case": [], "method": [], "t": [], "r0": [], "U_r/U0": [], "series/U0": []}


def _settings(quick: bool) -> str:
    lag = QUICK_PROFILE_LAGRANGIAN if quick else PROFILE_LAGRANGIAN
    return f"mesh_size {lag['mesh_size']}, {lag['integrator']}, dt = {lag['dt']:g}"


def _profiles(out: Path, quick: bool) -> str:
    import matplotlib.pyplot as plt

    p = BASE
    runs = _profile_runs(p, quick, fem=True)
    fem = QUICK_PROFILE_FEM if quick else PROFILE_FEM
    fig, ax = plt.subplots(figsize=(7, 5))
    columns, rows = _empty_profile_columns(), []
    _draw_profiles(ax, p, runs, columns, rows, f"lambda_T={p.relaxation_time:g}")
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(f"λ_T = {p.relaxation_time:g}, ξ = {p.xi:g}, G = {p.shear_modulus:g}")
    lag, fe = runs["lagrangian"], runs["fem"]
    claim("Fig. 6a", "the particle method's U_r(r, t) follows the Appendix-A series", "dots on the lines",
          f"U_r_L2_rel {lag.errors['U_r_L2_rel']:.2e} at t = 0.1 (FEM {fe.errors['U_r_L2_rel']:.2e})",
          "pvcell run expansion", lag.errors["U_r_L2_rel"] < 1e-2)
    return publish(
        out, "expansion_profiles", fig, columns,
        f"Radial velocity U_r(r, t)/U0 at t = {', '.join(f'{t:g}' for t in PROFILE_TIMES)} (paper Fig. 6a): "
        f"the particle method ({lag.size['n_nodes']} nodes, {_settings(quick)}; dots at each node's initial "
        f"radius), the FEM reference (curved P2, fem_mesh_size {fem['fem_mesh_size']}, BDF2 fem_dt = "
        f"{fem['fem_dt']:g}; crosses at its P2 nodes) and the Appendix-A series (lines). The profile reaches "
        f"its steady state I1(αr)/I1(αR) within about two relaxation times, as the paper says. At t = 0.1 the "
        f"particle method's U_r_L2_rel is {lag.errors['U_r_L2_rel']:.2e}, the FEM's "
        f"{fe.errors['U_r_L2_rel']:.2e}. The table gives max over nodes of |U_r − series|/U0 at each time; "
        f"the early times carry the steep boundary layer of the jump in the boundary data.",
        ["case", "method", "t", "max |U_r - series| / U0"], rows,
    )


def _relaxation_times(out: Path, quick: bool) -> str:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 5), sharey=True)
    columns, rows = _empty_profile_columns(), []
    r = np.linspace(0.0, BASE.radius, 401)
    steady_rows = []
    for ax, lam in zip(axes, RELAXATION_TIMES):
        p = replace(BASE, relaxation_time=lam)
        runs = _profile_runs(p, quick, fem=False)
        _draw_profiles(ax, p, runs, columns, rows, f"lambda_T={lam:g}")
        steady = p.exact().steady(r)
        linear = elastic_limit(r, p.radius, p.u0)
        ax.plot(r, _rel(steady, p), "k:", lw=1.5, label="steady state I1(αr)/I1(αR)")
        ax.plot(r, _rel(linear, p), "k--", lw=1.0, label="elastic limit λ_T → ∞: r/R")
        ax.set_title(f"λ_T = {lam:g}")
        ax.legend(fontsize=7, ncol=2)
        final = p.exact().velocity(r, p.t_end)
        steady_rows.append([lam, float(np.max(np.abs(final - linear)) / p.u0),
                            float(np.max(np.abs(steady - linear)) / p.u0)])
    (_, short, _), (_, long, _) = steady_rows
    worst = max(e for case, method, t, e in rows if method == "lagrangian" and abs(t - BASE.t_end) < 1e-9)
    claim("Fig. 7", "with a long relaxation time the profile tends to the elastic limit r/R",
          "λ_T = 2 nearly linear, λ_T = 0.05 curved",
          f"max |U_r − U0 r/R| / U0 at t = 0.1: {long:.3f} (λ_T = 2) against {short:.3f} (λ_T = 0.05); the "
          f"particle method within {worst:.1e} U0 of the series", "pvcell run expansion --set relaxation_time=2",
          long < 0.1 * short and worst < 1e-2)
    return publish(
        out, "expansion_relaxation_time", fig, columns,
        f"Velocity profiles for λ_T = {RELAXATION_TIMES[0]:g} (left) and λ_T = {RELAXATION_TIMES[1]:g} (right) "
        f"(paper Fig. 7), particle method ({_settings(quick)}) against the series, all other parameters as in "
        f"Fig. 6a, with each steady state (dotted) and the elastic limit λ_T → ∞, the linear profile U0 r/R "
        f"(dashed). With the long relaxation time the profile at t = 0.1 is nearly linear: its largest "
        f"distance from r/R is {steady_rows[1][1]:.3f} U0 against {steady_rows[0][1]:.3f} U0 for "
        f"λ_T = {RELAXATION_TIMES[0]:g} (last table). The first table gives the particle method's max nodal "
        f"error at each time.",
        ["case", "method", "t", "max |U_r - series| / U0"], rows,
    ) + "\n" + markdown_table(
        ["λ_T", "max |series(t=0.1) − r/R| / U0", "max |steady − r/R| / U0"], steady_rows
    )


def local_orders(h, error) -> np.ndarray:
    """Slope between successive resolutions (``nan`` for the first)."""
    h, error = np.asarray(h, dtype=float), np.asarray(error, dtype=float)
    return np.concatenate([[np.nan], np.diff(np.log(error)) / np.diff(np.log(h))])


def _fmt_order(x: float) -> str:
    return "" if np.isnan(x) else f"{x:.2f}"


def _lagrangian_convergence(out: Path, quick: bool) -> str:
    import matplotlib.pyplot as plt

    p = BASE
    meshes = QUICK_CONVERGENCE_MESHES if quick else CONVERGENCE_MESHES
    dt = QUICK_CONVERGENCE_DT if quick else CONVERGENCE_DT
    keys = ("U_r_L2_rel", "U_r_Linf_rel")
    jobs = 1 if quick else 2
    data = lagrangian_convergence(p, meshes, CONVERGENCE_INTEGRATOR, dt, jobs=jobs)
    # The same meshes at U0/10: the particle method's nonlinearity against the linearised
    # series scales with the deformation U0 t/R, its discretisation error relative to U0 does not.
    linear = lagrangian_convergence(replace(p, u0=p.u0 / LINEAR_U0_FACTOR), meshes, CONVERGENCE_INTEGRATOR, dt,
                                    jobs=jobs)
    h = data["mean_edge"]
    orders = {k: fit_order(h, data[k]) for k in keys}
    linear_orders = {k: fit_order(h, linear[k]) for k in keys}
    local = {k: local_orders(h, data[k]) for k in keys}
    # The per-triangle relaxations on the same meshes (lagrangian.relaxation): side by side with node.
    others = {name: lagrangian_convergence(replace(p, relaxation=name), meshes, CONVERGENCE_INTEGRATOR, dt, jobs=jobs)
              for name in OTHER_RELAXATIONS}
    other_orders = {name: fit_order(h, run["U_r_L2_rel"]) for name, run in others.items()}
    # Time-step check on the finest mesh: dt halved.
    half = lagrangian_convergence(p, [meshes[-1]], CONVERGENCE_INTEGRATOR, dt / 2)
    dt_change = float(abs(half["U_r_L2_rel"][0] - data["U_r_L2_rel"][-1]) / data["U_r_L2_rel"][-1])
    u0_change = float(abs(linear["U_r_L2_rel"][-1] - data["U_r_L2_rel"][-1]) / data["U_r_L2_rel"][-1])
    small_u0 = p.u0 / LINEAR_U0_FACTOR
    columns = {**data, **{f"{k}_u0={small_u0:g}": linear[k] for k in keys},
               **{f"U_r_L2_rel_{name}": run["U_r_L2_rel"] for name, run in others.items()},
               "U_r_L2_rel_dt_halved": [np.nan] * (len(meshes) - 1) + [float(half["U_r_L2_rel"][0])]}

    fig, ax = plt.subplots(figsize=(6.5, 4.8))
    for k, marker in zip(keys, ("o", "s")):
        ax.loglog(h, data[k], marker + "-", label=f"{k}, U0 = {p.u0:g} (fitted order {orders[k]:.2f})")
        ax.loglog(h, linear[k], marker + ":", mfc="none",
                  label=f"{k}, U0 = {small_u0:g} (fitted order {linear_orders[k]:.2f})")
    for name, run in others.items():
        ax.loglog(h, run["U_r_L2_rel"], "x--", label=f"U_r_L2_rel, relaxation={name} (fitted order "
                                                      f"{other_orders[name]:.2f})")
    for slope, style in ((1, "k-."), (2, "k--")):
        ax.loglog(h, 0.5 * data["U_r_L2_rel"][0] * (h / h[0]) ** slope, style, lw=0.8, label=f"slope {slope}")
    ax.set_xlabel("mean edge Δs (arb. length)")
    ax.set_ylabel("error at t = 0.1 / U0")
    ax.legend(fontsize=7)
    rows = [[f"{m:g}", int(n), float(e), float(a), _fmt_order(la), float(b), _fmt_order(lb), float(c),
             *(float(run["U_r_L2_rel"][i]) for run in others.values())]
            for i, (m, n, e, a, la, b, lb, c) in enumerate(zip(
                data["mesh_size"], data["n_nodes"], h, data["U_r_L2_rel"], local["U_r_L2_rel"],
                data["U_r_Linf_rel"], local["U_r_Linf_rel"], linear["U_r_L2_rel"]))]
    rows.append(["fitted order", "", "", f"{orders['U_r_L2_rel']:.3f}", "", f"{orders['U_r_Linf_rel']:.3f}", "",
                 f"{linear_orders['U_r_L2_rel']:.3f}", *(f"{other_orders[name]:.3f}" for name in others)])
    order = orders["U_r_L2_rel"]
    claim("Fig. 6b", "the particle method converges in mesh size (the paper: at first order)", "order 1",
          f"L2 order {order:.2f} (L∞ {orders['U_r_Linf_rel']:.2f}), finest error {data['U_r_L2_rel'][-1]:.1e}",
          f"pvcell sweep expansion --method lagrangian --grid mesh_size={','.join(f'{m:g}' for m in meshes)} "
          f"--set integrator={CONVERGENCE_INTEGRATOR} --set dt={dt:g}", "holds" if 0.9 <= order <= 1.2 else ("holds in part" if order > 1.2 else "does not hold"))
    return publish(
        out, "expansion_lagrangian_convergence", fig, columns,
        f"Particle-method error at t = 0.1 against the mean edge Δs (paper Fig. 6b, which shows order 1 with "
        f"forward Euler at dt = 1e-5), here with {CONVERGENCE_INTEGRATOR} at dt = {dt:g} so that the time "
        f"error is negligible: on the finest mesh halving dt changes the L2 error by a relative "
        f"{dt_change:.1e}. At the paper's U0 = {p.u0:g} the fitted orders are {orders['U_r_L2_rel']:.2f} (L2) "
        f"and {orders['U_r_Linf_rel']:.2f} (L∞), against the paper's 1; the last local orders are "
        f"{_fmt_order(local['U_r_L2_rel'][-1])} and {_fmt_order(local['U_r_Linf_rel'][-1])}. At U0 = "
        f"{small_u0:g} (dotted), closer to the linear limit in which the series is exact, the L2 order is "
        f"{linear_orders['U_r_L2_rel']:.2f} (L∞ {linear_orders['U_r_Linf_rel']:.2f}, last local orders "
        f"{_fmt_order(local_orders(h, linear['U_r_L2_rel'])[-1])} and "
        f"{_fmt_order(local_orders(h, linear['U_r_Linf_rel'])[-1])}) and the finest mesh's L2 "
        f"error differs from the U0 = {p.u0:g} one by a relative {u0_change:.2f}: the nonlinearity of the "
        f"particle method against the linearised series (deformation U0 t/R = {p.u0 * p.t_end:g}) is "
        f"{'a visible part' if u0_change > 0.05 else 'a negligible part'} of the finest mesh's error at the "
        f"paper's U0. The per-triangle relaxations (crosses: Eq. 22 per triangle and UCM per triangle, "
        f"lagrangian.relaxation) converge at fitted L2 orders "
        f"{', '.join(f'{other_orders[n]:.2f} ({n})' for n in others)}: linearised, all three are the same "
        f"filter of the displacement, and they differ at second order in the strain.",
        ["mesh_size", "n_nodes", "mean edge", "U_r_L2_rel", "local order", "U_r_Linf_rel", "local order",
         f"U_r_L2_rel at U0 = {small_u0:g}", *(f"U_r_L2_rel, {n}" for n in others)], rows,
    )


def _fem_convergence(out: Path, quick: bool) -> str:
    import matplotlib.pyplot as plt

    p = BASE
    mesh_dt = QUICK_FEM_MESH_DT if quick else FEM_MESH_DT
    space = fem_mesh_convergence(p, QUICK_FEM_MESHES if quick else FEM_MESHES, mesh_dt)
    step_mesh = QUICK_FEM_STEP_MESH if quick else FEM_STEP_MESH
    ref_dt = QUICK_FEM_REF_DT if quick else FEM_REF_DT
    steps = fem_step_convergence(p, step_mesh, QUICK_FEM_STEPS if quick else FEM_STEPS, ref_dt)
    space_orders = {k: fit_order(space["h_nodes"], space[k]) for k in ("U_r_L2_rel", "U_r_Linf_rel")}
    time_order = fit_order(steps["fem_dt"], steps["time_Linf_rel"])
    steps_csv = save_table(out, "expansion_fem_step_convergence", steps)

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.5))
    for key, marker in (("U_r_L2_rel", "o-"), ("U_r_Linf_rel", "s-")):
        left.loglog(space["h_nodes"], space[key], marker, label=f"{key} (fitted order {space_orders[key]:.2f})")
    left.set_xlabel("P2 node spacing sqrt(area / n_nodes) (arb. length)")
    left.set_ylabel("error at t = 0.1 / U0")
    left.set_title(f"mesh, fem_dt = {mesh_dt:g}")
    left.legend(fontsize=8)
    right.loglog(steps["fem_dt"], steps["U_r_L2_rel"], "o-", label="U_r_L2_rel against the series")
    right.loglog(steps["fem_dt"], steps["time_Linf_rel"], "^-",
                 label=f"time error alone, max-norm (fitted order {time_order:.2f})")
    right.set_xlabel("fem_dt (arb. time)")
    right.set_title(f"time step, fem_mesh_size = {step_mesh:g}")
    right.legend(fontsize=8)
    space_local = {k: local_orders(space["h_nodes"], space[k]) for k in ("U_r_L2_rel", "U_r_Linf_rel")}
    time_local = local_orders(steps["fem_dt"], steps["time_Linf_rel"])
    rows = [[f"{m:g}", int(n), float(a), _fmt_order(la), float(b), _fmt_order(lb)]
            for m, n, a, la, b, lb in zip(space["fem_mesh_size"], space["n_dofs"], space["U_r_L2_rel"],
                                          space_local["U_r_L2_rel"], space["U_r_Linf_rel"], space_local["U_r_Linf_rel"])]
    rows.append(["fitted order", "", f"{space_orders['U_r_L2_rel']:.3f}", "", f"{space_orders['U_r_Linf_rel']:.3f}", ""])
    step_rows = [[float(d), float(a), float(b), _fmt_order(lo)]
                 for d, a, b, lo in zip(steps["fem_dt"], steps["U_r_L2_rel"], steps["time_Linf_rel"], time_local)]
    step_rows.append(["fitted order", "", f"{time_order:.3f}", ""])
    return publish(
        out, "expansion_fem_convergence", fig, space,
        f"The FEM reference against the series at t = 0.1. Left: in mesh size (fem_dt = {mesh_dt:g}, whose "
        f"BDF2 error is far below the space error), fitted orders {space_orders['U_r_L2_rel']:.2f} (L2) and "
        f"{space_orders['U_r_Linf_rel']:.2f} (L∞) (P2 elements: 3 expected in L2), down to "
        f"{space['U_r_L2_rel'][-1]:.1e} U0. Right: in time step on fem_mesh_size {step_mesh:g}; the time error "
        f"alone (against the same mesh at fem_dt = {ref_dt:g}) has fitted order {time_order:.2f} (BDF2; last "
        f"local order {_fmt_order(time_local[-1])}), and the "
        f"error against the series levels off at the mesh's space error (time-step table: "
        f"[{steps_csv}]({steps_csv})).",
        ["fem_mesh_size", "n_dofs", "U_r_L2_rel", "local order", "U_r_Linf_rel", "local order"], rows,
    ) + "\n" + markdown_table(["fem_dt", "U_r_L2_rel (series)", "time error, max-norm", "local order"], step_rows)


def _stability(out: Path, quick: bool) -> str:
    import matplotlib.pyplot as plt

    p = BASE
    meshes = QUICK_STABILITY_MESHES if quick else STABILITY_MESHES
    limits = [largest_stable_dt(replace(p, mesh_size=m), name) for name in STABILITY_INTEGRATORS for m in meshes]
    check = []
    if not quick:
        for name in STABILITY_INTEGRATORS:
            longer = largest_stable_dt(replace(p, mesh_size=meshes[0]), name,
                                       n_steps=STABILITY_STEPS * STABILITY_CHECK_FACTOR)
            check.append([name, f"{meshes[0]:g}", STABILITY_STEPS * STABILITY_CHECK_FACTOR, longer.stable,
                          f"{longer.ratio:.3f}"])

    spectral = [spectral_dt_limit(replace(p, mesh_size=lim.mesh_size), lim.integrator) for lim in limits]
    law = JScaledNeoHookean(p.shear_modulus)
    kappa = lattice_kappa(law)
    beta = {n: real_stability_limit(INTEGRATORS[n]) for n in STABILITY_INTEGRATORS}

    def bound(name: str, h: np.ndarray) -> np.ndarray:
        """predicted_dt_limit's formula, vectorised over h (that function costs ~0.25 s a call)."""
        return beta[name] / (kappa * p.shear_modulus / (p.xi * h**2) + 1.0 / p.relaxation_time)

    for lim in limits:  # the vectorised line is the library's bound
        assert math.isclose(float(bound(lim.integrator, np.array(lim.min_edge))), lim.predicted, rel_tol=1e-12)

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    h_all = np.array([lim.min_edge for lim in limits])
    h_line = np.geomspace(h_all.min() * 0.8, h_all.max() * 1.25, 50)
    exponents = {}
    for name, color in zip(STABILITY_INTEGRATORS, ("C0", "C1")):
        mine = [k for k, lim in enumerate(limits) if lim.integrator == name]
        h = np.array([limits[k].min_edge for k in mine])
        stable = np.array([limits[k].stable for k in mine])
        ax.loglog(h, stable, "o", color=color, label=f"{name}: measured largest stable dt")
        ax.loglog(h, [spectral[k] for k in mine], "+", color="k", ms=9,
                  label=f"{name}: β/ρ(Jacobian at rest)")
        ax.loglog(h_line, bound(name, h_line), "-", color=color, lw=1, label=f"{name}: predicted β/(κG/(ξh²) + 1/λ_T)")
        if len(h) > 1:
            exponents[name] = fit_order(h, stable)
    ax.set_xlabel("shortest edge h (arb. length)")
    ax.set_ylabel("dt (arb. time)")
    ax.legend(fontsize=8)
    columns = {
        "integrator": [lim.integrator for lim in limits],
        "mesh_size": [lim.mesh_size for lim in limits],
        "n_nodes": [lim.n_nodes for lim in limits],
        "min_edge": [lim.min_edge for lim in limits],
        "predicted_dt": [lim.predicted for lim in limits],
        "largest_stable_dt": [lim.stable for lim in limits],
        "smallest_unstable_dt": [lim.unstable for lim in limits],
        "ratio_measured_over_predicted": [lim.ratio for lim in limits],
        "spectral_dt": spectral,
        "ratio_measured_over_spectral": [lim.stable / sp for lim, sp in zip(limits, spectral)],
        "bisection_runs": [lim.n_runs for lim in limits],
    }
    rows = [[lim.integrator, f"{lim.mesh_size:g}", lim.n_nodes, lim.min_edge, lim.predicted, lim.stable,
             f"{lim.ratio:.3f}", f"{lim.stable / sp:.3f}"] for lim, sp in zip(limits, spectral)]
    ratios = np.array([lim.ratio for lim in limits])
    to_spectral = np.array([lim.stable / sp for lim, sp in zip(limits, spectral)])
    constants = {n: beta[n] / kappa for n in STABILITY_INTEGRATORS}
    slope = (f" Measured limits scale as h^{exponents['euler']:.2f} (euler) and h^{exponents['rk4']:.2f} (rk4)."
             if exponents else "")
    text = publish(
        out, "expansion_stability", fig, columns,
        f"Largest stable explicit step against the shortest mesh edge h, measured by bisection (bracket "
        f"0.3–3 × predicted, relative tolerance {STABILITY_RTOL:g}) on runs of {STABILITY_STEPS} steps "
        f"(t_end = {STABILITY_STEPS} dt, not 0.1: instabilities past the limit end the run within ~150 steps), "
        f"a run counting as stable when it ends without NumericalFailure and max |U_r| ≤ "
        f"{STABILITY_MAX_U:g} U0; lines: the bound of lagrangian.stability, β/(κG/(ξh²) + 1/λ_T) ≈ C ξh²/G with "
        f"κ = {kappa:.3f} from the lattice analysis, C = β/κ = "
        f"{', '.join(f'{c:.4g} ({n})' for n, c in constants.items())}. Measured/predicted lies in "
        f"[{ratios.min():.2f}, {ratios.max():.2f}]"
        f"{': the prediction is safe (every ratio ≥ 1)' if ratios.min() >= 1 else ' (a ratio below 1: the prediction is NOT safe)'}"
        f"{' and within a factor 1.5' if ratios.max() <= 1.5 else ''}; the lattice κ overestimates the "
        f"spectral radius of the unstructured mesh's stiffness, whose shortest edges have longer neighbours "
        f"(lagrangian.stability). Crosses: the exact linear limit β/ρ(W) from the spectral radius of the "
        f"network's Jacobian at rest; the bisection matches it to within "
        f"{100 * np.max(np.abs(to_spectral - 1)):.1f} %.{slope}",
        ["integrator", "mesh_size", "n_nodes", "shortest edge", "predicted dt", "largest stable dt",
         "measured / predicted", "measured / spectral"], rows,
    )
    if check:
        text += "\n" + markdown_table(
            ["integrator", "mesh_size", "steps per run", "largest stable dt", "measured / predicted"], check
        )
    return text


@memo
def speed_measurements(p: ExpansionParams, quick: bool) -> dict[str, list]:
    """Wall time (median of repeated runs, timed without the cache) and error of every method,
    integrator, mesh and step of the speed-against-accuracy study."""
    repeats = QUICK_TIMING_REPEATS if quick else TIMING_REPEATS
    law = JScaledNeoHookean(p.shear_modulus)
    # Warm up: numba compilation and first gmsh call outside the timings.
    for name in INTEGRATORS:
        _run_lagrangian(replace(p, mesh_size=0.26, integrator=name, dt=1e-3))
    _run_fem(replace(p, fem_mesh_size=0.3, fem_dt=1e-2))

    points: dict[str, list] = {"method": [], "integrator": [], "mesh_size": [], "dt": [], "size": [],
                               "wall_s": [], "U_r_L2_rel": [], "U_r_Linf_rel": []}

    def add(method, integrator, mesh_size, dt, size, wall, errors):
        for key, value in zip(points, (method, integrator, mesh_size, dt, size, wall,
                                       errors["U_r_L2_rel"], errors["U_r_Linf_rel"])):
            points[key].append(value)

    for h in QUICK_SPEED_MESHES if quick else SPEED_MESHES:
        mesh = meshing.disk(p.radius, h)
        for name, scheme in INTEGRATORS.items():
            if scheme.needs_jacobian:
                dts = QUICK_SPEED_IMPLICIT_DTS if quick else SPEED_IMPLICIT_DTS
            else:
                limit = predicted_dt_limit(scheme, law, p.xi, mesh.min_edge, p.relaxation_time)
                dts = [f * limit for f in (QUICK_SPEED_EXPLICIT_FRACTIONS if quick else SPEED_EXPLICIT_FRACTIONS)]
            for dt in dts:
                wall, run = wall_time(_run_lagrangian, replace(p, mesh_size=h, integrator=name, dt=dt), repeats)
                add("lagrangian", name, h, dt, run.size["n_nodes"], wall, run.errors)
    for h, dt in QUICK_SPEED_FEM if quick else SPEED_FEM:
        wall, run = wall_time(_run_fem, replace(p, fem_mesh_size=h, fem_dt=dt), repeats)
        add("fem", "bdf2", h, dt, run.size["n_dofs"], wall, run.errors)
    return points


def _speed(out: Path, quick: bool) -> str:
    import matplotlib.pyplot as plt

    p = replace(BASE, output_dt=BASE.t_end)
    repeats = QUICK_TIMING_REPEATS if quick else TIMING_REPEATS
    points = speed_measurements(p, quick)
    wall = np.array(points["wall_s"])
    error = np.array(points["U_r_L2_rel"])
    front = pareto_front(wall, error)
    points["on_pareto_front"] = front.tolist()

    particle = np.array([m == "lagrangian" for m in points["method"]])
    particle_front = np.zeros_like(front)
    particle_front[particle] = pareto_front(wall[particle], error[particle])
    points["on_particle_front"] = particle_front.tolist()

    fig, ax = plt.subplots(figsize=(8, 6))
    labels = [f"{m}: {i}" for m, i in zip(points["method"], points["integrator"])]
    colors = dict(zip(dict.fromkeys(labels), plt.cm.tab10.colors))
    shapes = {"lagrangian": "os^Dv", "fem": "PXh*p"}
    marker = {}
    for m in shapes:
        sizes = sorted({h for h, mm in zip(points["mesh_size"], points["method"]) if mm == m}, reverse=True)
        marker.update({(m, h): shapes[m][i % len(shapes[m])] for i, h in enumerate(sizes)})
    for k, label in enumerate(labels):
        ax.loglog(wall[k], error[k], marker[(points["method"][k], points["mesh_size"][k])],
                  color=colors[label], ms=6, alpha=0.85)
    for label, color in colors.items():
        ax.plot([], [], "s", color=color, label=label)
    for (m, h), shape in marker.items():
        ax.plot([], [], shape, color="gray", label=f"{m} mesh_size {h:g}")
    for mask, style, name in ((front, "k-", "Pareto front, all methods"),
                              (particle_front, "k--", "Pareto front, particle method only")):
        order = np.argsort(wall[mask])
        ax.loglog(wall[mask][order], error[mask][order], style, lw=1.0, zorder=0, label=name)
    ax.loglog(wall[front], error[front], "o", mfc="none", mec="k", ms=12)
    ax.loglog(wall[particle_front], error[particle_front], "s", mfc="none", mec="k", ms=12)
    ax.set_xlabel(f"wall time (s, median of {repeats})")
    ax.set_ylabel("U_r_L2_rel at t = 0.1")
    ax.legend(fontsize=6, ncol=2)

    def front_rows(mask, name):
        return [[name, points["method"][k], points["integrator"][k], f"{points['mesh_size'][k]:g}",
                 float(points["dt"][k]), float(wall[k]), float(error[k])]
                for k in np.flatnonzero(mask)[np.argsort(wall[mask])]]

    rows = front_rows(front, "all") + front_rows(particle_front, "particle")
    labels = [f"{m} {i}, mesh_size {h:g}, dt {d:.3g}" for m, i, h, d in
              zip(points["method"], points["integrator"], points["mesh_size"], points["dt"])]
    targets = fastest_for_targets(labels, wall, error, SPEED_TARGETS)
    return publish(
        out, "expansion_speed_accuracy", fig, points,
        f"Error at t = 0.1 against wall time (median of {repeats} runs of run_lagrangian / run_fem each, meshing "
        f"and assembly included, after a warm-up run of every scheme) for every particle integrator over meshes "
        f"{', '.join(f'{h:g}' for h in (QUICK_SPEED_MESHES if quick else SPEED_MESHES))} (explicit ones at "
        f"{', '.join(f'{f:g}' for f in (QUICK_SPEED_EXPLICIT_FRACTIONS if quick else SPEED_EXPLICIT_FRACTIONS))} "
        f"× their predicted limit, linearly implicit ones at dt = "
        f"{', '.join(f'{d:g}' for d in (QUICK_SPEED_IMPLICIT_DTS if quick else SPEED_IMPLICIT_DTS))}) and for "
        f"the FEM over meshes and BDF2 steps. Pareto fronts (no other point both faster and more accurate), "
        f"over all points (solid, circled) and over the particle method alone (dashed, squared), listed below. "
        f"A point below its mesh's small-step error is a cancellation of time "
        f"and space errors of opposite signs, not extra accuracy.",
        ["front", "method", "integrator", "mesh_size", "dt", "wall time (s)", "U_r_L2_rel"], rows,
    ) + ("\nThe fastest configuration for each target U_r_L2_rel (the FEM wins below the particle "
         "method's mesh error on these meshes; the particle method only where a coarse mesh is enough):\n\n"
         + markdown_table(["target error", "fastest configuration", "wall time (s)", "U_r_L2_rel"], targets))


@section("expansion", "Linear expansion of a porous viscoelastic disk (paper Section 3.2, Appendix A)", order=20)
def build(out: Path, quick: bool) -> str:
    """The expansion section: Figs. 6a, 7, 6b, FEM convergence, stability, speed against accuracy."""
    return "\n".join(
        [
            "### Velocity profiles (Fig. 6a)\n", _profiles(out, quick),
            "### Relaxation time and the elastic limit (Fig. 7)\n", _relaxation_times(out, quick),
            "### Particle method: convergence in mesh size (Fig. 6b)\n", _lagrangian_convergence(out, quick),
            "### FEM reference: convergence in mesh size and time step\n", _fem_convergence(out, quick),
            "### Explicit stability limit\n", _stability(out, quick),
            "### Speed against accuracy\n", _speed(out, quick),
        ]
    )
