"""Report section: where each method fails, and the message the user gets when it does.

Every limit here is measured by running past it, and every message is the
one the run raised (``NumericalFailure``), quoted as the user sees it:

- the particle method's explicit step limit against mesh size (forward
  Euler and RK4), with the blow-up past it; the linearly implicit ros2
  and the FEM's BDF2 (at fifty times its default step) without such a limit;
- the strain at which a triangle inverts, against λ_T (expansion at growing
  boundary speed, ros2 so that the step is not what fails);
- the regularized Stokeslet walls: the blob sizes ε/h at which the stepped
  channel's flow rate leaks beyond 1 % (no message: a leak is silent, which
  is why the report measures it);
- the cell in the channel: a sharp entrance corner piercing the membrane,
  a step size collapsing, and the membrane crossing a wall at a loose
  tolerance;
- every run of the readings study (:mod:`comparisons.studies.readings`) that
  stopped, with its last accepted state saved beside the message.

The measurements reuse the other sections' (through the cache, or the same
deterministic runs) wherever they exist.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np

from comparisons.cache import memo
from comparisons.output import write_failure
from comparisons.reporting import SectionText, markdown_table, publish, save_table, section
from comparisons.scenes.channel import CellChannelParams
from comparisons.scenes.expansion import ExpansionParams, run_fem as _run_expansion_fem, \
    run_lagrangian as _run_expansion
from comparisons.studies import channel as cell_study
from comparisons.studies import channel_flow as flow_study
from comparisons.studies import expansion as expansion_study
from comparisons.studies import readings
from lagrangian.diagnostics import NumericalFailure

#: Relaxation times of the inversion study (the expansion scene's arbitrary time unit).
INVERSION_RELAXATION_TIMES = (0.05, 0.2, 0.5, 2.0)
QUICK_INVERSION_RELAXATION_TIMES = (0.05, 2.0)
#: Boundary speeds bracketing the inversion (u0 t_end / R from 0.1 to 100).
INVERSION_U0 = (1.0, 1000.0)
INVERSION_RTOL = 0.05
#: The inversion runs: paper's disk, coarse mesh, ros2 with a step far inside its accuracy range.
INVERSION_BASE = ExpansionParams(mesh_size=0.26, integrator="ros2", dt=1e-3)
#: A step 100 times the FEM reference's default (two steps over the run).
FEM_LARGE_DT = 0.05
#: A stepped channel leaks when its flow rate is this far below the reference.
LEAK_TOLERANCE = 0.02
#: The loose-tolerance study of the cell: the tests' coarse resolution, arrival and contact.
CROSSING = CellChannelParams(mesh_size=3.0, wall_spacing=1.6, t_end=0.03, output_interval=0.01, relaxation_time=2.0)
CROSSING_CASES = (("rkf45", 1e-2), ("rkf45", 1e-3), ("rkf45", 1e-4), ("bdf", 1e-2), ("bdf", 1e-3))
QUICK_CROSSING_CASES = (("rkf45", 1e-2),)

_TIME = re.compile(r"at t = ([-+0-9.eE]+)")


def _failure_time(message: str) -> float:
    match = _TIME.search(message)
    return float(match.group(1)) if match else math.nan


@memo
def expansion_outcome(p: ExpansionParams) -> tuple[str, str]:
    """``("ok", "")`` or ``("failed", message)`` for one expansion run (failures are results here)."""
    try:
        with np.errstate(all="ignore"):  # a blow-up overflows before the check names it
            _run_expansion(p)
    except NumericalFailure as failure:
        return "failed", str(failure)
    return "ok", ""


@memo
def inversion_threshold(p: ExpansionParams, lo: float, hi: float, rtol: float) -> dict:
    """The boundary speed u0 between ``lo`` (no inversion) and ``hi`` (a triangle inverts), by bisection.

    Returns the bracket, the strain at the failure (u0 · t_failure / R, the radial stretch the
    boundary had reached) and the failure's message at ``hi``.
    """
    status, message = expansion_outcome(replace(p, u0=hi))
    if status == "ok":
        return {"u0_ok": hi, "u0_fail": math.nan, "strain": math.nan, "message": ""}
    if expansion_outcome(replace(p, u0=lo))[0] != "ok":
        raise ValueError(f"u0 = {lo:g} already fails: widen the bracket")
    while hi / lo - 1.0 > rtol:
        mid = math.sqrt(lo * hi)
        status, text = expansion_outcome(replace(p, u0=mid))
        if status == "ok":
            lo = mid
        else:
            hi, message = mid, text
    return {"u0_ok": lo, "u0_fail": hi, "strain": hi * _failure_time(message) / p.radius, "message": message}


def _step_limits(quick: bool) -> tuple[list[list], list[list]]:
    """Measured explicit limits (the expansion section's bisection) and the message past them."""
    meshes = expansion_study.QUICK_STABILITY_MESHES if quick else expansion_study.STABILITY_MESHES
    rows, messages = [], []
    for name in expansion_study.STABILITY_INTEGRATORS:
        limits = [expansion_study.largest_stable_dt(replace(expansion_study.BASE, mesh_size=h), name)
                  for h in meshes]
        for h, limit in zip(meshes, limits):
            rows.append(["particle", name, f"mesh_size {h:g} (shortest edge {limit.min_edge:.3g})",
                         f"largest stable dt {limit.stable:.3g}", f"{limit.ratio:.2f} × the predicted limit"])
        # Past the limit on the coarsest mesh (cheapest): the blow-up and its message.
        h, dt = meshes[0], 2.0 * limits[0].stable
        status, message = expansion_outcome(replace(expansion_study.BASE, mesh_size=h, integrator=name, dt=dt,
                                                    t_end=400 * dt, output_dt=40 * dt))
        messages.append([f"particle, {name}, dt = 2 × stable on mesh_size {h:g}", message or "(no failure)"])
    dt = 1e-2  # beyond every explicit limit measured above
    status, message = expansion_outcome(replace(expansion_study.BASE, mesh_size=meshes[0], integrator="ros2", dt=dt))
    rows.append(["particle", "ros2", f"mesh_size {meshes[0]:g}", f"dt = {dt:g} runs ({status})",
                 "linearly implicit: no step limit (accuracy, not stability, bounds dt)"])
    error = fem_step_error(replace(expansion_study.BASE, fem_dt=FEM_LARGE_DT, output_dt=FEM_LARGE_DT))
    rows.append(["fem", "bdf2", f"fem_mesh_size {expansion_study.BASE.fem_mesh_size:g}",
                 f"fem_dt = {FEM_LARGE_DT:g} ({round(expansion_study.BASE.t_end / FEM_LARGE_DT)} steps) runs, "
                 f"U_r_L2_rel {error:.2e}", "A-stable: no step limit; the FEM fails only on bad input (exit 2)"])
    return rows, messages


@memo
def fem_step_error(p: ExpansionParams) -> float:
    """U_r_L2_rel of the FEM reference at a large step: BDF2 has no stability limit to find."""
    return float(_run_expansion_fem(p).errors["U_r_L2_rel"])


def _inversion(out: Path, quick: bool) -> tuple[str, list[list]]:
    import matplotlib.pyplot as plt

    times = QUICK_INVERSION_RELAXATION_TIMES if quick else INVERSION_RELAXATION_TIMES
    found = [inversion_threshold(replace(INVERSION_BASE, relaxation_time=lam), *INVERSION_U0, INVERSION_RTOL)
             for lam in times]
    columns = {"relaxation_time": list(times), "u0_ok": [f["u0_ok"] for f in found],
               "u0_fail": [f["u0_fail"] for f in found], "strain_at_inversion": [f["strain"] for f in found]}
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    strain = np.array(columns["strain_at_inversion"], dtype=float)
    ax.semilogx(times, strain, "o-", label="first triangle with J ≤ 0 (bisection in u0)")
    ax.legend(fontsize=8)
    ax.set_xlabel("relaxation time λ_T (arb. time)")
    ax.set_ylabel("boundary strain u0 t / R at inversion")
    ax.set_title(f"expansion, mesh_size {INVERSION_BASE.mesh_size:g}, ros2 dt {INVERSION_BASE.dt:g}")
    rows = [[lam, f["u0_fail"], f["strain"]] for lam, f in zip(times, found)]
    caption = ("The boundary strain at which the first triangle inverts (J ≤ 0) when the disk's boundary is "
               f"pushed out at speed u0 for t ≤ {INVERSION_BASE.t_end:g}, bisected in u0 to {INVERSION_RTOL:.0%} "
               "(ros2, so that the step cannot be what fails). NaN: no inversion up to "
               f"u0 = {INVERSION_U0[1]:g}. A short relaxation time lets the reference follow the stretched "
               "boundary triangles and postpones (or removes) the inversion; a long one inverts the interior "
               "triangles next to the boundary once the stretch is a few radii.")
    text = publish(out, "failures_inversion", fig, columns, caption,
                   ["λ_T", "u0 at inversion", "strain at inversion"], rows)
    messages = [[f"particle, expansion, λ_T = {lam:g}, u0 = {f['u0_fail']:.3g}", f["message"]]
                for lam, f in zip(times, found) if f["message"]]
    return text, messages


def _leaks(quick: bool) -> list[list]:
    """The smallest ε/h at which the stepped channel's flow rate is within LEAK_TOLERANCE, per wall spacing."""
    reference = flow_study.fem_convergence(flow_study.BASE, flow_study.QUICK_FEM_MESHES if quick
                                           else flow_study.FEM_MESHES)
    spacings = flow_study.QUICK_MAP_SPACINGS if quick else flow_study.MAP_SPACINGS
    ratios = flow_study.QUICK_MAP_RATIOS if quick else flow_study.MAP_RATIOS
    data = flow_study.regularization_map(spacings, ratios, float(reference["flow_rate"][-1]))
    rows = []
    for h in spacings:
        at = data["wall_spacing"] == h
        good = [(r, e) for r, e in zip(data["epsilon_ratio"][at], data["stepped_flow_rate_rel"][at])
                if abs(e) <= LEAK_TOLERANCE]
        worst = float(np.max(np.abs(data["stepped_flow_rate_rel"][at])))
        rows.append(["stokeslets", f"wall_spacing {h:g} µm",
                     f"ε/h ≥ {min(r for r, _ in good):g}" if good else f"no ε/h of {', '.join(map(str, ratios))}",
                     f"flow rate within {LEAK_TOLERANCE:.0%} of the FEM (worst {worst:.1%})",
                     "no message: a leak is silent; watch flow_rate and wall_slip_max in result.json"])
    return rows


def _cell(quick: bool) -> tuple[list[list], list[list]]:
    """The cell's failures: the corner study's runs (pierced, step collapse) and loose tolerances."""
    base = cell_study.QUICK if quick else cell_study.FULL
    corner_points = cell_study._corner_points(quick, base)
    corners = cell_study.run_all(corner_points, quick)
    cases = QUICK_CROSSING_CASES if quick else CROSSING_CASES
    crossing_points = [replace(CROSSING, integrator=name, rtol=rtol) for name, rtol in cases]
    crossings = cell_study.run_all(crossing_points, quick)
    rows, messages = [], []
    for p, run in zip(corner_points + crossing_points, corners + crossings):
        setting = (f"corner_radius {p.corner_radius:g} µm, {cell_study._label(p.relaxation_time)}"
                   if p in corner_points else f"{p.integrator}, rtol {p.rtol:g} (mesh_size {p.mesh_size:g}, "
                                              f"wall_spacing {p.wall_spacing:g})")
        if "failure" in run:
            kind = run["failure"].split(" at t = ")[0]
            rows.append(["cell", setting, kind, f"t = {_failure_time(run['failure']):.3g} s", ""])
            messages.append([f"cell, {setting}", run["failure"]])
        else:
            rows.append(["cell", setting, "runs", cell_study._outcome(run), ""])
    return rows, messages


def _readings(out: Path, quick: bool) -> tuple[list[list], list[list]]:
    """The readings study's failed runs (its cached runs): each message, and its last accepted
    state saved as ``failed/<reading>-<model>.failed/`` (``failure.json``, ``last_state.pvd``)."""
    rows, messages = [], []
    for name, lam, run in readings.failed_runs(readings.run_readings(quick)):
        setting = f"reading {name}, {cell_study._label(lam)}"
        kind = run["failure"].split(" at t = ")[0]
        saved = ""
        if run.get("last_state") is not None:
            slug = re.sub(r"[^a-z0-9]+", "-", f"{name} {cell_study._slug(lam)}".lower()).strip("-")
            folder = write_failure(out / "failed" / slug, run["failure"], run["last_state"],
                                   times=run.get("failure_times", {}), params=run["params"])
            saved = f"last state: [{folder.relative_to(out)}/last_state.pvd]({folder.relative_to(out)}/last_state.pvd)"
        rows.append(["cell", setting, kind, f"t = {_failure_time(run['failure']):.3g} s", saved])
        messages.append([f"cell, {setting} (`{readings.command(name, lam)}`)", run["failure"]])
    return rows, messages


@section("failures", "Where each method fails", order=50)
def build(out: Path, quick: bool) -> SectionText:
    step_rows, step_messages = _step_limits(quick)
    inversion_text, inversion_messages = _inversion(out, quick)
    leak_rows = _leaks(quick)
    cell_rows, cell_messages = _cell(quick)
    reading_rows, reading_messages = _readings(out, quick)
    header = ["method", "setting", "limit", "measured", "note"]
    limits = step_rows + leak_rows + cell_rows + reading_rows
    table = save_table(out, "failures_limits", {k: [r[i] for r in limits] for i, k in enumerate(header)})
    messages = step_messages + inversion_messages + cell_messages + reading_messages
    message_table = save_table(out, "failures_messages", {"run": [m[0] for m in messages],
                                                          "message": [m[1] for m in messages]})
    quoted = "\n".join(f"- **{run}**:\n\n  ```\n  {text}\n  ```\n" for run, text in messages)
    finding = (f"{len(limits)} limits of the two methods, each found by running past it (time step, mesh, leak, "
               f"the cell's contact and the readings), and the {len(messages)} messages a user sees when a run "
               "stops on one.")
    return SectionText(finding=finding, body="\n".join([
        "Each limit was found by running past it. A numerical failure stops the run with exit code 1 and "
        "saves its last accepted state (`DIR.failed/`); the messages below are those runs' own.\n",
        "### Limits\n",
        f"(table: [{table}]({table}))\n",
        markdown_table(header, limits),
        "### Triangles invert at large strain and long λ_T\n", inversion_text,
        "### What the user sees\n",
        f"(table: [{message_table}]({message_table}))\n",
        quoted,
    ]))
