"""Report section: the paper's possible readings of its cell model, and which reproduces Fig. 9.

The ``channel`` scene as the paper is printed gives transits of seconds and no
dependence on λ_T (the cell section).  Three details change the physics
without changing a Table 1 value:

units
    ``Pa·s`` reads μ = 0.5 as printed.  ``Pa·min`` reads it as 0.5 Pa·min =
    30 Pa·s, as if the paper's code ran in minutes (its own numbers are: a
    10 µm/min cell, an RKF45 mean step of 5.53e-4 min): μ and ξ = μ/κ are 60
    times larger.  For the poroelastic cell nothing else sets a time, so this
    reading is the Pa·s run with time stretched 60 times (a test holds it to
    that); with relaxation, λ_T then has time to act.
law
    ``paper``: Eq. 9 as printed (tr C/J², prestressed at rest, P(I) = -G I,
    which no relaxation removes); ``standard``: tr C/J, stress-free at rest
    (:mod:`lagrangian.elasticity`).
relaxation
    ``node``: the paper's Eq. 35 at the nodes, which depends on the distance
    travelled; ``element``: Eq. 22 exactly per triangle; ``ucm``: the
    upper-convected Maxwell model per triangle (:mod:`lagrangian.relaxation`).

membrane
    Every reading above runs on the closed membrane, the scene's default
    (:mod:`lagrangian.spreading`); :data:`AS_PRINTED` is the paper as printed
    in every detail: Pa·s, Eq. 9 as printed, Eq. 35 at the nodes and every
    force a blob at its node (``membrane=nodes``), whose cell's area drifts by
    tens of per cent (the tables' area columns).

Each reading is one named set of ``--set`` values (:data:`READINGS`), so any
row can be run with ``pvcell run channel``.  For each, both extreme models run
(poroelastic and λ_T = 2 min); where they differ by more than
:data:`DIFFERENCE` the 17 and 5 min models run too.

Every run here is on the paper's mesh, where the loaded film is not resolved
(the film section): the survey ranks the readings at a fraction of a
converged run's cost, and :mod:`comparisons.studies.converged` refines the
best one and the printed one and decides Fig. 9's transit claims on them.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from comparisons.reporting import SectionText, number, percent, publish, section
from comparisons.scenes.channel import CellChannelParams
from comparisons.studies.channel import (CASES, COST_SAMPLES, COST_T_END, FULL, QUICK, W_POSITION, _label, run_all,
                                         strain_energy_at_position, transit_time)

#: μ of each unit reading (Pa·s); Table 1's 0.5 either way.
UNITS = {"Pa·s": 0.5, "Pa·min": 0.5 * 60.0}
LAWS = ("paper", "standard")
RELAXATIONS = ("node", "element", "ucm")
#: Every reading: its name and the ``--set`` values that make it (nothing else changes).
AS_PRINTED = "Pa·s, paper, node, printed membrane"
READINGS: dict[str, dict[str, object]] = {
    AS_PRINTED: {"mu": UNITS["Pa·s"], "law": "paper", "relaxation": "node", "membrane": "nodes"},
    **{f"{unit}, {law}, {relaxation}": {"mu": mu, "law": law, "relaxation": relaxation}
       for (unit, mu), law, relaxation in itertools.product(UNITS.items(), LAWS, RELAXATIONS)},
}
QUICK_READINGS = (AS_PRINTED, "Pa·min, standard, element")
#: Extremes first; the intermediate models run where the extremes' transits differ by more than this.
EXTREMES = (math.inf, 2.0)
DIFFERENCE = 0.2
#: The paper's figures (Section 4.3-4.4): poroelastic ≈ 30 min, λ_T = 2 min an order of magnitude less,
#: RKF45's mean step 5.53e-4 min at rtol 1e-3.
PAPER_POROELASTIC_MIN = 30.0
PAPER_RATIO = 10.0
PAPER_RKF45_STEP_MIN = 5.53e-4


def time_scale(overrides: dict) -> float:
    """How many times slower a reading runs than the printed μ (1 or 60)."""
    return float(overrides["mu"]) / UNITS["Pa·s"]


def reading_params(name: str, relaxation_time: float, base: CellChannelParams = FULL) -> CellChannelParams:
    """The channel parameters of a reading: ``base`` with its ``--set`` values and λ_T.  The output
    interval and the end time stretch with the reading's time scale, so every reading has the same
    samples per transit; the end time never beyond the scene's 60 min (a run stops at its transit)."""
    overrides = READINGS[name]
    scale = time_scale(overrides)
    return replace(base, **overrides, relaxation_time=relaxation_time, output_interval=base.output_interval * scale,
                   t_end=min(base.t_end * scale, FULL.t_end))


def command(name: str, relaxation_time: float) -> str:
    """The ``pvcell run`` line of one reading and model."""
    sets = " ".join(f"--set {key}={value:g}" if isinstance(value, float) else f"--set {key}={value}"
                    for key, value in READINGS[name].items())
    return f"pvcell run channel {sets} --set relaxation_time={relaxation_time:g}"


def measures(run: dict, p: CellChannelParams) -> dict:
    """What the issue asks of every run: transit or failure, gaps and length over the narrow section,
    the largest strain energy density with the rear at :data:`W_POSITION`.

    The narrow section's samples are those with the rear in it, less the crossing's: a run that
    passes ends with a sample at the crossing itself, its rear on the exit's line to the root
    finder's tolerance (:mod:`comparisons.scenes.channel`), so inside or outside by round-off, and
    the whole cell past the narrow section either way (its gap to the wide section's walls).  Counted
    by the sign of that round-off, it moved a mean gap of a few samples by a factor of two and more
    between two runs a part in 1e8 apart."""
    if "failure" in run:
        return {"transit_min": math.nan, "failure": run["failure"]}
    tr = run["extra"]["trajectory"]
    rear, front = np.asarray(tr["rear_x"]), np.asarray(tr["front_x"])
    gap = np.asarray(tr["min_gap"])
    narrow = (rear >= 0.0) & (rear <= p.transit_x)
    if run["extra"]["status"] == "passed":
        narrow[-1] = False
    result = {"transit_min": transit_time(run), "failure": None, "dt_mean_min": run["extra"]["dt_mean"] / 60.0,
              "area_drift": run["extra"]["area_drift"]}
    if narrow.any():
        result.update(min_gap=float(gap[narrow].min()), mean_gap=float(gap[narrow].mean()),
                      length=float((front - rear)[narrow].mean()))
    if rear.max() >= W_POSITION:
        result["W_at_position"] = strain_energy_at_position(run)
    return result


def points(quick: bool) -> list[tuple[str, float]]:
    """``(reading, λ_T)`` of the first pass: every reading's two extremes."""
    names = QUICK_READINGS if quick else tuple(READINGS)
    return [(name, lam) for name in names for lam in EXTREMES]


def _needs_intermediates(times: dict[float, float]) -> bool:
    slow, fast = times[math.inf], times[2.0]
    return bool(np.isfinite(slow) and np.isfinite(fast) and abs(slow / fast - 1.0) > DIFFERENCE)


def transit_points(quick: bool) -> list[tuple[CellChannelParams, bool]]:
    """The runs known before any result (every reading's extremes and RKF45 window), for the
    report's :class:`~comparisons.studies.channel.TransitPool`."""
    base = QUICK if quick else FULL
    first = points(quick)
    windows = _rkf45_points(quick, dict.fromkeys(name for name, _ in first))
    return [(reading_params(n, lam, base), False) for n, lam in first] + [(p, False) for p in windows]


def run_readings(quick: bool) -> dict[str, dict[float, dict]]:
    """Every reading's runs, by name and λ_T: the extremes, then the intermediates where they differ."""
    base = QUICK if quick else FULL
    first = points(quick)
    # The RKF45 windows ride in the same pool (short runs that fill its tail); rkf45_steps reads them back.
    runs = run_all([p for p, _ in transit_points(quick)], quick)[:len(first)]
    table: dict[str, dict[float, dict]] = {}
    for (name, lam), run in zip(first, runs):
        table.setdefault(name, {})[lam] = measures(run, reading_params(name, lam, base)) | {"run": run}
    more = [(name, lam) for name in table if _needs_intermediates({k: v["transit_min"] for k, v in table[name].items()})
            for lam in CASES if lam not in EXTREMES]
    for (name, lam), run in zip(more, run_all([reading_params(n, lam, base) for n, lam in more], quick)):
        table[name][lam] = measures(run, reading_params(name, lam, base)) | {"run": run}
    return table


def _rkf45_points(quick: bool, names) -> list[CellChannelParams]:
    """Each reading's RKF45 window: the first ``COST_T_END`` of the λ_T = 2 min cell in the reading's
    own time (stretched with μ), sampled as the channel section's cost runs are, so that the printed
    reading's window is that section's RKF45 run."""
    base = QUICK if quick else FULL
    return [replace(reading_params(name, 2.0, base), integrator="rkf45", t_end=COST_T_END * time_scale(READINGS[name]),
                    output_interval=COST_T_END * time_scale(READINGS[name]) / COST_SAMPLES) for name in names]


def rkf45_steps(quick: bool, names) -> dict[str, float]:
    """The mean accepted RKF45 step (min) over each reading's first :data:`COST_T_END` (stretched)."""
    out = {}
    for name, run in zip(names, run_all(_rkf45_points(quick, names), quick)):
        out[name] = math.nan if "failure" in run else run["extra"]["dt_mean"] / 60.0
    return out


def failed_runs(table: dict[str, dict[float, dict]]) -> list[tuple[str, float, dict]]:
    """``(reading, λ_T, run)`` of every run of ``table`` that stopped on a numerical failure."""
    return [(name, lam, m["run"]) for name, models in table.items() for lam, m in models.items()
            if m["failure"] is not None]


def _ratio(models: dict[float, dict]) -> float:
    return models[math.inf]["transit_min"] / models[2.0]["transit_min"]


def _drift(models: dict[float, dict]) -> float:
    """The largest area drift over a reading's runs that did not fail (nan if none)."""
    drifts = [m["area_drift"] for m in models.values() if m.get("area_drift") is not None]
    return max(drifts) if drifts else math.nan


def verdict(models: dict[float, dict]) -> dict[str, bool]:
    """(a) the ordering inf > 17 > 5 > 2, (b) a ratio inf/2 of at least 5, (c) a poroelastic transit
    within a factor 2 of 30 min."""
    times = {lam: m["transit_min"] for lam, m in models.items()}
    ordered = [times.get(lam, math.nan) for lam in CASES]
    ratio = times[math.inf] / times[2.0]
    return {
        "ordering": bool(all(np.isfinite(ordered)) and all(a > b for a, b in zip(ordered, ordered[1:]))),
        "ratio": bool(np.isfinite(ratio) and ratio >= 5.0),
        "poroelastic": bool(np.isfinite(times[math.inf])
                            and 0.5 * PAPER_POROELASTIC_MIN <= times[math.inf] <= 2.0 * PAPER_POROELASTIC_MIN),
    }


def ranked_readings(table: dict[str, dict[float, dict]]) -> list[str]:
    """The readings, best first: the most of :func:`verdict`'s three met, then the largest ratio inf/2
    (ties keep the table's order)."""
    def score(name):
        models = table[name]
        ratio = _ratio(models)
        return sum(verdict(models).values()), ratio if np.isfinite(ratio) else -math.inf
    return sorted(table, key=score, reverse=True)


def best_reading(table: dict[str, dict[float, dict]]) -> str:
    """The first of :func:`ranked_readings`."""
    return ranked_readings(table)[0]


def explain(name: str, models: dict[float, dict], delta_w: float) -> str:
    """Why a reading does or does not give Fig. 9, in the terms of its own measurements: a failure,
    a transit short against λ_T (no time to relax), or what relaxation changed (strain energy,
    gap, length) against how little the transit changed."""
    slow, fast = models[math.inf], models[2.0]
    if fast["failure"] is not None or slow["failure"] is not None:
        failed = fast if fast["failure"] is not None else slow
        return f"{name}: a run stopped ({failed['failure'].split(';')[0]}), so no ratio."
    transit = slow["transit_min"]
    if transit < 0.1 * EXTREMES[-1]:
        return (f"{name}: the poroelastic transit, {number(transit)} min, is {number(transit / EXTREMES[-1])} of the "
                f"shortest relaxation time: the network has no time to relax, and the ratio is "
                f"{number(_ratio(models))}.")
    gap = fast.get("mean_gap", math.nan)
    widening = gap / slow.get("mean_gap", math.nan) - 1.0
    lengthening = fast.get("length", math.nan) / slow.get("length", math.nan) - 1.0
    prestress = (" (Eq. 9 as printed keeps its prestress P(I) = -G I through relaxation)"
                 if READINGS[name].get("law") == "paper" else "")
    return (f"{name}: relaxation acts, the largest strain energy at x = {W_POSITION:g} µm falling from "
            f"{number(slow.get('W_at_position'))} to {number(fast.get('W_at_position'))} Pa{prestress}; the relaxing "
            f"cell is {lengthening:+.0%} longer in the narrow section and its mean gap {widening:+.0%} wider, "
            f"{number(gap)} µm ({number(gap / delta_w)} times the repulsion's range δ_w = {delta_w:g} µm); yet the "
            f"transit shortens by only {1.0 - 1.0 / _ratio(models):.0%}: the ratio is {number(_ratio(models))}.")


@section("readings", "Fig. 9 decided: the paper's possible readings of its cell model", order=46)
def build(out: Path, quick: bool) -> SectionText:
    import matplotlib.pyplot as plt

    table = run_readings(quick)
    steps = rkf45_steps(quick, list(table))
    best = best_reading(table)
    rows, columns = [], {k: [] for k in ("reading", "relaxation_time_min", "transit_min", "min_gap_um",
                                         "mean_gap_um", "length_um", "W_at_position_Pa", "area_drift", "failure")}
    for name, models in table.items():
        v = verdict(models)
        ratio = _ratio(models)
        times = ", ".join(f"{_label(lam)}: " + (number(models[lam]["transit_min"]) if models[lam]["failure"] is None
                                                 else "failed at " + models[lam]["failure"].split(":")[0])
                          for lam in CASES if lam in models)
        two = models[2.0]
        rows.append([name, times, number(ratio),
                     "".join("✓" if v[k] else "✗" for k in ("ordering", "ratio", "poroelastic")),
                     number(two.get("min_gap")), number(two.get("mean_gap")), number(models[math.inf].get("mean_gap")),
                     number(two.get("length")), number(models[math.inf].get("length")),
                     number(two.get("W_at_position")), number(models[math.inf].get("W_at_position")),
                     percent(_drift(models), 2), number(steps[name])])
        for lam, m in models.items():
            columns["reading"].append(name)
            columns["relaxation_time_min"].append(lam)
            columns["transit_min"].append(m["transit_min"])
            columns["min_gap_um"].append(m.get("min_gap", math.nan))
            columns["mean_gap_um"].append(m.get("mean_gap", math.nan))
            columns["length_um"].append(m.get("length", math.nan))
            columns["W_at_position_Pa"].append(m.get("W_at_position", math.nan))
            columns["area_drift"].append(m.get("area_drift", math.nan))
            columns["failure"].append(m["failure"] or "")
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for lam, m in sorted(table[best].items(), key=lambda item: -item[0]):
        if m["failure"] is None:
            tr = m["run"]["extra"]["trajectory"]
            ax.plot(tr["t_min"], tr["rear_x"], label=_label(lam))
    ax.axhline(FULL.transit_x, color="k", ls="--", lw=0.8, label="end of the narrow section")
    ax.set_xlabel("t (min)")
    ax.set_ylabel("rear of the cell, x (µm)")
    ax.set_title(f"best reading: {best}")
    ax.legend(fontsize=8)
    text = publish(
        out, "readings", fig, columns,
        "Every reading of the paper's cell model (module doc): transit times of the Fig. 9 models, the "
        "ratio poroelastic / λ_T = 2 min, the paper's three claims ((a) ordering inf > 17 > 5 > 2, (b) ratio "
        "≥ 5, (c) poroelastic within a factor 2 of 30 min), the smallest and mean gap to the walls and the "
        "cell's length while its rear is in the narrow section, the largest strain energy density with the "
        f"rear at x = {W_POSITION:g} µm, and RKF45's mean step over the first {COST_T_END:g} min (stretched "
        f"with μ) against the paper's {PAPER_RKF45_STEP_MIN:g} min; the area drift is the largest |A/A0 - 1| "
        f"of the area inside the membrane over the reading's runs (every reading but {AS_PRINTED} runs on the "
        "closed membrane). Beside it, the rear against time of the "
        f"best reading, {best}: the paper's Fig. 9 has the poroelastic cell at about 30 min and λ_T = 2 min "
        "an order of magnitude faster. Each row runs with the command of its reading "
        "(pvcell run channel --set mu=... --set law=... --set relaxation=...). Every run here is on the paper's "
        "mesh, where the film is not resolved: the next section converges the best reading and the printed one, "
        "and decides the claims there.",
        ["reading", "transits (min)", "ratio inf/2", "(a)(b)(c)", "min gap λ2 (µm)", "mean gap λ2",
         "mean gap inf", "length λ2 (µm)", "length inf", "W λ2 (Pa)", "W inf", "area drift",
         "RKF45 mean dt (min)"], rows,
    )
    reasons = "\n".join(f"- {explain(name, models, (QUICK if quick else FULL).delta_w)}"
                        for name, models in table.items())
    failures = failed_runs(table)
    ratios = {name: _ratio(models) for name, models in table.items()}
    largest = max(ratios, key=lambda name: ratios[name] if math.isfinite(ratios[name]) else -math.inf)
    passing = [name for name, models in table.items()
               if all(verdict(models)[k] for k in ("ordering", "ratio", "poroelastic"))]
    largest_text = (f"the largest ratio poroelastic / λ_T = 2 min is {number(ratios[largest])} ({largest})"
                    if math.isfinite(ratios[largest]) else "no reading has both transits, so no ratio")
    finding = (f"{len(passing)} of {len(table)} readings of the paper's cell model give all three of Fig. 9's "
               f"claims on the paper's mesh; {largest_text}, against the paper's about 10.")
    return SectionText(finding=finding, body="\n".join([
        text,
        "\n### Why each reading gives what it gives\n",
        "From each reading's own transit, length, gap and strain-energy measurements (the table above):\n",
        reasons,
        "\n" + (f"{len(failures)} run(s) of the readings stopped on a numerical failure; the failures "
                 "section quotes each message and saves its last state." if failures else
                 "No run of the readings failed."),
    ]))
