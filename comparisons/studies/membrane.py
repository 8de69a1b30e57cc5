"""Report section: the closed membrane, its candidates side by side.

Section 4.1 makes the membrane-cortex impermeable and the cytosol
incompressible, so the area inside the membrane is constant; the paper's
discretisation (every force a blob at its node, ``membrane=nodes``) lets the
fluid through between the nodes.  Every strategy of
:mod:`lagrangian.spreading` is measured here on the same runs:

* the λ_T = 2 min transit at the paper's resolution (the ``channel`` scene):
  the transit time, the largest drift of the area inside the membrane, the
  largest local leak speed (``Σ|q_j|`` over the perimeter,
  :func:`lagrangian.spreading.local_leak`), the steps and the wall time;
* the ``cell-relaxation`` scene at the paper's 66 nodes: the membrane-only
  decay rate of modes 2 and 3 against the exact ``nγ/(4μR)``, and the whole
  Table 1 cell's amplitude history against the FEM.

Beside the table, the area against time of the printed and the default cell.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from comparisons.reporting import UNMEASURED, claim, publish, section
from comparisons.scenes.cell_relaxation import membrane_only_rate
from comparisons.studies.cell_relaxation import BASE as RELAXATION_BASE
from comparisons.studies.cell_relaxation import MEMBRANE_ONLY, QUICK_TIMES, _history_error, _settings
from comparisons.studies.cell_relaxation import run_fem, run_lagrangian as run_relaxation
from comparisons.studies.channel import FULL, QUICK, run_all, transit_time
from lagrangian.spreading import MEMBRANES

#: Every strategy; quick mode measures the printed one and the default only.
CANDIDATES = tuple(MEMBRANES)
QUICK_CANDIDATES = ("nodes", FULL.membrane)
#: The transit of the comparison: Fig. 9's fastest model, where the printed cell's area changes most.
RELAXATION_TIME = 2.0
#: The contact the strategies are compared under: Eq. 60, as printed.  Under the barrier (the channel's
#: default) the printed membrane, which swells by 15 % in the transit's first second, lodges at the
#: entrance and creeps for minutes of the report's time (docs/channel-entrance.md).
CONTACT = "paper"
#: ... and the integrator they were designed and compared under: scipy's BDF step with the forces' Jacobian
#: (the channel's defaults before the barrier).  The defaults' CVODE Newton test and full Jacobian were
#: built for the barrier; under Eq. 60, whose force is bounded, they let a node of three of the six
#: strategies (nodes, nodes+traction, segments+traction) through the wall at 0.6-4.7 s, where this pair
#: passes all six (the cold report of 4ef1aad against 9b6ab43).
INTEGRATOR, JACOBIAN = "bdf-scipy", "forces"
SETTINGS = f"--set contact={CONTACT} --set integrator={INTEGRATOR} --set jacobian={JACOBIAN}"
#: The printed membrane's blob size in the cell-relaxation scene before the closed one: the spacing.
PRINTED_RELAXATION_EPSILON = 1.0


def _candidates(quick: bool) -> tuple[str, ...]:
    return QUICK_CANDIDATES if quick else CANDIDATES


def transit_points(quick: bool) -> list:
    """The section's transits, ``(params, frames)``, for the report's pool."""
    base = QUICK if quick else FULL
    return [(replace(base, relaxation_time=RELAXATION_TIME, membrane=name, contact=CONTACT, integrator=INTEGRATOR,
                     jacobian=JACOBIAN, step_extremes=True), False)  # the leak over every step
            for name in _candidates(quick)]


def membrane_only_command(name: str = "NAME", mode: int | str = "2|3", **values) -> str:
    """The command that gives a row's membrane-only rate error: every setting the report's run uses
    (:data:`~comparisons.studies.cell_relaxation.MEMBRANE_ONLY`, its fit's window ``t_end`` and
    ``n_outputs`` included, since the fitted rate moves with the window by about half a point)."""
    settings = {"membrane": name, **MEMBRANE_ONLY, **values, "mode": mode}
    return "pvcell run cell-relaxation " + " ".join(
        f"--set {key}={value:g}" if isinstance(value, float) else f"--set {key}={value}"
        for key, value in settings.items())


def _rates(name: str, **values) -> list[float]:
    """Membrane-only rate errors of modes 2 and 3 at the paper's 66 nodes, and the mode-2 run's area
    drift (the cell-relaxation section's membrane-only runs: the same in quick mode, seconds each)."""
    runs = [run_relaxation(replace(RELAXATION_BASE, **MEMBRANE_ONLY, membrane=name, mode=n, **values))
            for n in (2, 3)]
    return [r.errors["decay_rate_rel"] for r in runs] + [runs[0].extra["area_drift"]]


def _whole_cell_error(name: str, quick: bool) -> float:
    """The Table 1 cell's amplitude history against the cell-relaxation section's FEM reference."""
    times = QUICK_TIMES if quick else {}
    fem = run_fem(replace(RELAXATION_BASE, **_settings(quick), **times))
    particles = run_relaxation(replace(RELAXATION_BASE, membrane=name, **times))
    return _history_error(particles.series["amplitude"], fem.series["amplitude"])


@section("membrane", "The closed membrane: the area inside the cell (paper Section 4.1)", order=38)
def build(out: Path, quick: bool) -> str:
    import matplotlib.pyplot as plt

    names = _candidates(quick)
    points = [p for p, _ in transit_points(quick)]
    runs = dict(zip(names, run_all(points, quick)))
    rows, columns = [], {k: [] for k in ("membrane", "transit_min", "area_drift", "leak_speed_max_um_s", "n_steps",
                                         "wall_s", "rate2_rel", "rate3_rel", "relaxation_area_drift",
                                         "history_rel")}
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for name in names:
        run = runs[name]
        rate2, rate3, relaxation_drift = _rates(name)
        history = _whole_cell_error(name, quick)
        if "failure" in run:
            cells = ["failed: " + run["failure"].split(";")[0], "", "", "", ""]
            values = [math.nan] * 5
        else:
            extra = run["extra"]
            values = [transit_time(run), extra["area_drift"], extra["leak_speed_max"], run["n_steps"],
                      extra["integration_wall_s"]]
            cells = [f"{values[0]:.4g}", f"{values[1]:.2%}", f"{values[2]:.3g}", values[3], f"{values[4]:.1f}"]
            tr = extra["trajectory"]
            if name in ("nodes", FULL.membrane):
                area = np.asarray(tr["area"])
                ax.plot(np.asarray(tr["t_min"]) * 60.0, 100.0 * (area / area[0] - 1.0),
                        "-" if name == FULL.membrane else "--", label=f"membrane={name}")
        rows.append([name + (" (the paper)" if name == "nodes" else " (default)" if name == FULL.membrane else "")]
                    + cells + [f"{rate2:.2%}", f"{rate3:.2%}", f"{relaxation_drift:.2%}", f"{history:.2e}"])
        for key, value in zip(columns, [name, *values, rate2, rate3, relaxation_drift, history]):
            columns[key].append(value)
    printed2, printed3, _ = _rates("nodes", epsilon_ratio=PRINTED_RELAXATION_EPSILON)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("area inside the membrane, A/A0 - 1 (%)")
    ax.set_title(f"λ_T = {RELAXATION_TIME:g} min transit")
    ax.legend(fontsize=8)
    exact2 = membrane_only_rate(2, RELAXATION_BASE.gamma, RELAXATION_BASE.mu, RELAXATION_BASE.radius)
    base = QUICK if quick else FULL
    caption = (
        f"Each membrane strategy (lagrangian.spreading) on the λ_T = {RELAXATION_TIME:g} min transit "
        f"(`pvcell run channel --set relaxation_time={RELAXATION_TIME:g} {SETTINGS} --set membrane=NAME`: "
        "Eq. 60 and the integrator the strategies were designed under; cell ε = "
        f"{base.cell_epsilon:g} µm) and in the cell-relaxation scene at its 66 nodes, membrane only "
        f"(`{membrane_only_command()}`: the rate fitted to the amplitude's {MEMBRANE_ONLY['n_outputs']} samples "
        f"over t ≤ {MEMBRANE_ONLY['t_end']:g} s; the exact rate {exact2:g}/s for n = 2; the whole cell: "
        "`pvcell run cell-relaxation --set membrane=NAME`). The area drift is "
        "the largest |A/A0 - 1| over every accepted step; the leak speed is the fluid's flux through the "
        "membrane relative to its own motion, Σ|q_j| over the perimeter, at its largest over every accepted step; "
        "the history error is the whole Table 1 cell's max |a - a_FEM|/a0. The paper's membrane as printed "
        "leaks through the gaps between its blobs (the membrane-only cell loses area while its mode decays, "
        "so its fitted rate measures a shrinking cell); with ε equal to its spacing (the cell-relaxation scene's "
        f"former default) its membrane-only rates are {printed2:.1%} and {printed3:.1%} off, the blobs' "
        "smoothing. The segments carry a line density and keep the fluid out; the closures hold the area's "
        "net change to the integrator's tolerance, +correction without the uniform traction's flow, which "
        "moves the modes' rates. What the closed cells still leak locally is the film between the membrane "
        "and the walls, thinner than ε there.")
    text = publish(out, "membrane_candidates", fig, columns, caption,
                   ["membrane", "transit (min)", "area drift", "leak speed (µm/s)", "steps", "wall (s)",
                    "rate error n = 2", "rate error n = 3", "area drift, membrane only", "history error"], rows)
    if not quick:
        printed, closed = runs["nodes"], runs[FULL.membrane]
        command = f"pvcell run channel --set relaxation_time={RELAXATION_TIME:g} {SETTINGS} --set membrane=nodes"
        statement = "the membrane is impermeable: the area inside it is constant"
        if "extra" in printed and "extra" in closed:
            claim("Section 4.1", statement, "constant",
                  f"area drift {printed['extra']['area_drift']:.1%} as printed (membrane=nodes), "
                  f"{closed['extra']['area_drift']:.2%} with the closed membrane", command, "does not hold")
        else:
            failed = printed if "failure" in printed else closed
            claim("Section 4.1", statement, "constant", "the run failed: " + failed["failure"].split(";")[0],
                  command, UNMEASURED)
    return text
