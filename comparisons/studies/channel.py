"""Report section for the cell in the channel (paper Section 4, Fig. 9).

Every number comes from the ``channel`` scene (:mod:`comparisons.scenes.channel`):
the transit of the four cytoskeleton models of Fig. 9, the entrance corner's
radius that decides whether the cell passes at all, the transit's
sensitivity to the discretisation, mesh quality over time, the cost of each
integrator and the FEM check of the fluid solves.  Full runs go two at a
time in a process pool (one BLAS thread each).

The sensitivity study varies one discretisation choice at a time for the
λ_T = 2 min cell only, with one finer mesh (137 nodes): a transit costs
about 3 CPU-minutes at the paper's resolution, and several times that on
finer meshes, which the report's budget does not hold.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from comparisons.report import markdown_table, publish, save_table, section
from comparisons.scenes.channel import CellChannelParams, fem_check, run_lagrangian, transit
from lagrangian.diagnostics import NumericalFailure

#: The cytoskeleton models of Fig. 9: λ_T in minutes, inf = poroelastic.
CASES = (math.inf, 17.0, 5.0, 2.0)
#: The paper's transit times (Section 4.4): about 30 min poroelastic, "an order of magnitude"
#: less for λ_T = 2 min; 5 and 17 min are shown between them without numbers.
PAPER_TRANSIT_MIN = {math.inf: "≈ 30", 17.0: "between", 5.0: "between", 2.0: "≈ 3 (a tenth)"}

FULL = CellChannelParams(output_interval=0.005)
QUICK = CellChannelParams(mesh_size=3.0, wall_spacing=1.6, t_end=0.004, output_interval=0.002)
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
#: Sensitivity of the λ_T = 2 min transit: (parameter, value) away from the default, one at a time.
SENSITIVITY = (("mesh_size", 1.6), ("cell_epsilon_ratio", 2.0), ("wall_spacing", 0.8), ("delta_w", 0.1),
               ("rtol", 1e-4), ("membrane_relaxes", True))
QUICK_SENSITIVITY = (("mesh_size", 2.5),)
#: Integrators of the cost study, over the first simulated seconds of the λ_T = 2 min case.
COST_INTEGRATORS = ("bdf", "rkf45", "dopri54", "ros34pw2")
QUICK_COST_INTEGRATORS = ("bdf", "rkf45")
COST_T_END = 0.02  # min


def _label(relaxation_time: float) -> str:
    return "poroelastic" if math.isinf(relaxation_time) else f"λ_T = {relaxation_time:g} min"


def _run(p: CellChannelParams, frames: bool = False) -> dict:
    """One transit as plain data (picklable for the pool); a numerical failure is a result too."""
    try:
        result = run_lagrangian(p, frames=frames)
    except NumericalFailure as failure:
        return {"params": p, "failure": str(failure)}
    return {"params": p, "extra": result.extra, "frames": result.frames, "n_steps": result.n_steps}


def run_all(points: list[CellChannelParams], quick: bool, frames: bool = False) -> list[dict]:
    """Run every parameter set: serially when quick (inside the test suite), else two at a time."""
    if quick:
        return [_run(p, frames) for p in points]
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # read by each spawned worker's numpy
    with ProcessPoolExecutor(max_workers=2, mp_context=get_context("spawn")) as pool:
        return list(pool.map(_run, points, [frames] * len(points)))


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


def _fig9(out: Path, runs: list[dict], base: CellChannelParams) -> str:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4))
    columns: dict[str, list] = {"case": [], "t_min": [], "rear_x": []}
    rows = []
    for run in runs:
        lam = run["params"].relaxation_time
        if "extra" in run:
            tr = run["extra"]["trajectory"]
            ax.plot(tr["t_min"], tr["rear_x"], "-" if math.isinf(lam) else "--", label=_label(lam),
                    color="grey" if math.isinf(lam) else None)
            columns["case"] += [_label(lam)] * len(tr["t_min"])
            columns["t_min"] += tr["t_min"]
            columns["rear_x"] += tr["rear_x"]
        rows.append([_label(lam), PAPER_TRANSIT_MIN[lam], _outcome(run)])
    ax.axhline(base.transit_x, color="k", ls=":", label=f"end of the narrow section, x = {base.transit_x:g} µm")
    ax.set_xlabel("time t (min)")
    ax.set_ylabel("rear of the cell, min x on the membrane (µm)")
    ax.legend(fontsize=8)
    ax.set_title("Fig. 9: rear position against time")
    times = {run["params"].relaxation_time: transit_time(run) for run in runs}
    ratio = times.get(math.inf, math.nan) / times.get(2.0, math.nan)
    caption = ("The rear of the cell against time for the cytoskeleton models at the run's resolution and the "
               f"default corner radius {base.corner_radius:g} µm. Poroelastic over λ_T = 2 min transit time: "
               f"{ratio:.4g} (the paper: about 10). The table beside it puts each transit time next to the "
               "paper's; read it with the corner study below: the entrance geometry, which the paper does not "
               "give, decides whether the cell passes, and once it does it passes in seconds, too fast for "
               "any λ_T to matter.")
    return publish(out, "cell_fig9", fig, columns, caption, ["model", "paper (min)", "this project"], rows)


def _snapshots(out: Path, runs: list[dict], base: CellChannelParams) -> str:
    """Strain energy density at the same channel position for every case (Fig. 9 a-c), pyvista off screen."""
    import pyvista as pv
    from vtkmodules.vtkCommonCore import vtkLogger

    # Off screen there is no X server, which VTK reports as a warning on every new window.
    vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)
    pv.OFF_SCREEN = True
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
        points = np.column_stack([frame.points, np.zeros(len(frame.points))])
        faces = np.column_stack([np.full(len(frame.triangles), 3), frame.triangles]).ravel()
        cell = pv.PolyData(points, faces=faces)
        cell.cell_data["W (Pa)"] = frame.cell_data["strain_energy_density"]
        line_points = np.column_stack([walls.reshape(-1, 2), np.zeros(2 * len(walls))])
        lines = np.column_stack([np.full(len(walls), 2), np.arange(2 * len(walls)).reshape(-1, 2)]).ravel()
        plotter = pv.Plotter(off_screen=True, window_size=(700, 300))
        plotter.add_mesh(cell, scalars="W (Pa)", cmap="coolwarm", show_edges=True, clim=(-60.0, 60.0),
                         scalar_bar_args={"vertical": True, "position_x": 0.86, "position_y": 0.15,
                                          "height": 0.7, "width": 0.06})
        plotter.add_mesh(pv.PolyData(line_points, lines=lines), color="black", line_width=3)
        plotter.view_xy()
        centre_x = float(frame.points[:, 0].mean())
        plotter.camera.focal_point = (centre_x, 0.0, 0.0)
        plotter.camera.position = (centre_x, 0.0, 60.0)
        plotter.camera.parallel_projection = True
        plotter.camera.parallel_scale = 11.0
        # VTK's default font has no λ.
        plotter.add_text(f"{_label(lam).replace('λ', 'lambda')}, t = {frame.t:.3g} min", font_size=10)
        name = f"cell_snapshot_{'poroelastic' if math.isinf(lam) else f'lambda{lam:g}'}.png"
        plotter.screenshot(str(out / name))
        plotter.close()
        pngs.append(name)
        W = frame.cell_data["strain_energy_density"]
        rows.append([_label(lam), frame.t, centre_x, float(W.min()), float(W.max())])
    if not pngs:
        return "No run produced frames.\n"
    table = save_table(out, "cell_snapshots", {k: [r[i] for r in rows] for i, k in enumerate(
        ["case", "t_min", "centre_x", "W_min", "W_max"])})
    images = "\n".join(f"![{p}]({p})" for p in pngs)
    return (f"{images}\n\nStrain energy density W (Eq. 9, Pa; positive in compression, negative in "
            f"expansion) when the cell's centre is nearest x = {target:g} µm (the middle of the narrow "
            "section), or at the last frame for a cell that never gets there; the walls in black. "
            f"Compare the colour of the four cells: the paper reports lower W for smaller λ_T "
            f"(table: [{table}]({table})).\n\n"
            + markdown_table(["model", "t (min)", "centre x (µm)", "W min (Pa)", "W max (Pa)"], rows))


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


def _corner_study(out: Path, quick: bool, base: CellChannelParams) -> str:
    radii = QUICK_CORNER_RADII if quick else CORNER_RADII
    t_end = base.t_end if quick else CORNER_T_END
    cases = QUICK_CORNER_CASES if quick else CORNER_CASES
    points = [replace(base, corner_radius=r, relaxation_time=lam, t_end=t_end) for r in radii for lam in cases]
    runs = run_all(points, quick)
    rows = [[p.corner_radius, _label(p.relaxation_time), _outcome(run)] for p, run in zip(points, runs)]
    table = save_table(out, "cell_corners", {
        "corner_radius": [p.corner_radius for p in points], "case": [_label(p.relaxation_time) for p in points],
        "transit_time_min": [transit_time(run) for run in runs], "outcome": [_outcome(run) for run in runs],
    })
    return ("The paper gives the narrow section's width and length but not the shape of its entrance. With "
            "sharp corners, or corners rounded less than the membrane's node spacing, a corner passes "
            "between two membrane nodes and the cell is impaled on it (the `pierced` failure); rounded "
            f"enough ({base.corner_radius:g} µm, the runs of Fig. 9), the cell enters. Each run up to "
            f"{t_end:g} min (table: [{table}]({table})):\n\n"
            + markdown_table(["corner radius (µm)", "model", "outcome"], rows))


def _sensitivity(out: Path, quick: bool, base: CellChannelParams, reference: dict) -> str:
    study = QUICK_SENSITIVITY if quick else SENSITIVITY
    points = [replace(base, relaxation_time=2.0, **{name: value}) for name, value in study]
    runs = run_all(points, quick)
    rows = [["(default)", "", _outcome(reference)]]
    rows += [[name, value, _outcome(run)] for (name, value), run in zip(study, runs)]
    table = save_table(out, "cell_sensitivity", {
        "parameter": ["default"] + [name for name, _ in study], "value": [""] + [str(v) for _, v in study],
        "transit_time_min": [transit_time(reference)] + [transit_time(run) for run in runs],
        "outcome": [r[2] for r in rows],
    })
    return ("The λ_T = 2 min transit as each choice moves away from its default, one at a time "
            "(`membrane_relaxes = true` lets the membrane's reference lengths follow its nodes' relaxing "
            f"reference positions) (table: [{table}]({table})):\n\n"
            + markdown_table(["parameter", "value", "outcome"], rows))


def _cost(out: Path, quick: bool, base: CellChannelParams) -> str:
    t_end = base.t_end if quick else COST_T_END
    names = QUICK_COST_INTEGRATORS if quick else COST_INTEGRATORS
    interval = base.output_interval if quick else t_end / 5
    points = [replace(base, integrator=name, t_end=t_end, output_interval=interval) for name in names]
    runs = run_all(points, quick)
    rows, columns = [], {k: [] for k in ("integrator", "outcome", "simulated_s", "wall_s", "n_rhs", "dt_mean_s",
                                         "dt_min_s", "n_rejected", "front_x_final")}
    for p, run in zip(points, runs):
        if "extra" not in run:
            values = [p.integrator, _outcome(run)] + [math.nan] * 6 + [math.nan]
            rows.append([p.integrator, _outcome(run), "", "", "", ""])
        else:
            e = run["extra"]
            values = [p.integrator, _outcome(run), 60.0 * e["simulated_min"], e["integration_wall_s"], e["n_rhs"],
                      e["dt_mean"], e["dt_min"], e["n_rejected"], e["front_x_final"]]
            rows.append([p.integrator, e["integration_wall_s"], e["n_rhs"], e["dt_mean"], e["dt_min"],
                         e["n_rejected"]])
        for key, value in zip(columns, values):
            columns[key].append(value)
    table = save_table(out, "cell_cost", columns)
    return (f"Cost of the first {60 * t_end:g} s of the λ_T = 2 min transit (the cell arriving at the entrance "
            "and touching the walls) for each adaptive scheme at rtol = 1e-3: wall time and right-hand-side "
            "evaluations (each one channel solve), with the accepted step statistics (bdf does not report "
            f"rejections: -1). The paper's RKF45 averaged 0.033 s per step (table: [{table}]({table})).\n\n"
            + markdown_table(["integrator", "wall (s)", "RHS evaluations", "mean dt (s)", "smallest dt (s)",
                              "rejected"], rows))


def _fem(out: Path, quick: bool, base: CellChannelParams) -> str:
    import matplotlib.pyplot as plt

    p = replace(base, relaxation_time=2.0, t_end=base.t_end if quick else 0.02,
                output_interval=base.output_interval if quick else 0.005)
    if quick:
        p = replace(p, fem_mesh_size=2.0, fem_corner_size=0.05)
    setup, trajectory, _, _, _, snapshots = transit(p, snapshot_every=1)
    picks = [snapshots[0], snapshots[len(snapshots) // 2], snapshots[-1]]
    checks = [{"t_min": t / 60.0, **fem_check(p, setup.model, X, s)} for t, X, s in picks]
    keys = ("t_min", "min_gap", "force_outside_rel", "u_nodes_max_rel", "u_nodes_l2_rel", "u_interior_max_rel",
            "worst_node_gap",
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
               "reference solved with the same regularized forces, at three instants of the λ_T = 2 min run, "
               "against how close the membrane is to a wall. Away from the walls the two agree to the "
               "Stokeslet walls' own error. In contact they cannot: the FEM applies only the part of each "
               "blob inside the channel, and a membrane node 0.03 µm from a wall has 46 % of its blob "
               "(ε = 0.4 µm) beyond it; the column 'force outside' is that share of all the cell's force. "
               "The gap itself is resolved by neither method.")
    rows = [[c["t_min"], c["min_gap"], c["force_outside_rel"], c["u_nodes_max_rel"], c["u_interior_max_rel"],
             c["u_nodes_l2_rel"]] for c in checks]
    return publish(out, "cell_fem_check", fig, columns, caption,
                   ["t (min)", "min gap (µm)", "force outside", "max rel (all)", "max rel (interior)", "RMS rel"],
                   rows)


@section("channel", "Cell in the channel (paper Section 4, Fig. 9)", order=40)
def build(out: Path, quick: bool) -> str:
    base = QUICK if quick else FULL
    cases = run_all([replace(base, relaxation_time=lam) for lam in (QUICK_CASES if quick else CASES)], quick,
                    frames=True)
    settings = ("quick: 43-node cell, wall points every 1.6 µm, 0.24 s, two models" if quick else
                "full: 66-node cell (the paper's 62 points), wall points every 0.4 µm, up to 60 min")
    parts = [
        f"Settings: {settings}. Each case is `pvcell run channel --set relaxation_time=...` "
        "(`inf` for the poroelastic cell).\n",
        "### Fig. 9: transit against λ_T\n", _fig9(out, cases, base),
        "### Strain energy at the same position (Fig. 9 a-c)\n", _snapshots(out, cases, base),
        "### The entrance corner decides the transit\n", _corner_study(out, quick, base),
        "### Sensitivity to the discretisation and to the membrane's reference\n",
        _sensitivity(out, quick, base, next(r for r in cases if r["params"].relaxation_time == 2.0)),
        "### Mesh quality over time\n", _mesh_quality(out, cases),
        "### Cost of each integrator\n", _cost(out, quick, base),
        "### FEM check of the fluid solve\n", _fem(out, quick, base),
    ]
    return "\n".join(parts)
