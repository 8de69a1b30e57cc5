"""Report section: the cell's transit converged in its resolution, and Fig. 9's transits decided on it.

On the paper's mesh (22 membrane nodes 2.08 µm apart) Table 1's network
presses the loaded membrane to within a few δ_w of the wall, and the transit
follows the discretisation (the film section, :mod:`comparisons.studies.bretherton`).
Here the film is refined along :data:`LADDER`, one parameter at a time:

=====  =========  ==========================
level  mesh_size  wall_spacing = cell's ε
=====  =========  ==========================
1      0.8 µm     0.4 µm
2      0.8 µm     0.2 µm
3      0.8 µm     0.1 µm
=====  =========  ==========================

The wall points and the blob of every force (``cell_epsilon_ratio`` 1: the
cell's ε is the walls') halve at each level, so the film is resolved by
more points at each, and the network's mesh stays at the finest the
Newton matrix affords (its dense LU costs the cube of the nodes).  A ladder
that refined the mesh with ε (1.6, 1.2, 0.8 µm, as before) was two
refinements at once: at ε = 0.4 µm the mesh 1.6 → 1.2 µm alone moved the
transit by 3.7 %, more than the ladder's finest step, and the fitted order
(1.2 to 1.9) was the sum of the two effects.  Each level is also run on the
coarser :data:`MESH_CHECK` mesh (the printed reading's two models), so the
table shows the mesh's own step at each ε.  The order is fitted in the wall
spacing from the last two changes, capped, and the transit extrapolated to
zero spacing beside its first-order limit (:data:`EXPECTED_ORDER`,
:func:`comparisons.convergence.extrapolate`).

What runs
---------
The two models whose ratio is the claim (poroelastic and λ_T = 2 min) under
two readings (:mod:`comparisons.studies.readings`):

- the paper as printed on the closed membrane, :data:`AS_PRINTED_CLOSED`
  (Pa·s, Eq. 9 as printed, Eq. 35 at the nodes).  The printed membrane's
  blobs let the fluid through (Section 4.1's claim): its cell loses tens of
  per cent of its area, and its converged transit would be a converged leak;
- the readings section's best reading, chosen on the paper's mesh (the
  readings' survey runs there, at a fraction of a converged run's cost).

Fig. 9 and Section 4.4's transit claims (the poroelastic cell about 30 min,
λ_T = 2 min an order of magnitude faster) are decided here, on each
reading's extrapolated transits: the ratio's uncertainty is the two
extrapolations' own sizes added.  The film's gap over the walls' repulsion
range δ_w says whether Eq. 60 still acts once the film is resolved.

The cause
---------
A relaxation much faster than the transit leaves the network almost no
elastic stress; the most it can do to the transit is what removing the
network's stiffness does.  So the printed reading's poroelastic cell also
runs with its moduli divided by :data:`SOFTENING` (:data:`SOFT`), on the
same ladder: the ratio of the two extrapolated transits estimates the
ceiling of poroelastic / λ_T over every λ_T.  It holds for any μ, since for
a cell that does not relax every time scales with μ (the readings' doc),
and for the printed law only up to its prestress ``P(I) = -G I``, which no
relaxation removes and the soft network scales down with the rest.  Each
reading's converged ratio is then the share of that ceiling its relaxation
reached in the time the transit gave it.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from comparisons.convergence import MAX_ORDER, Extrapolation, extrapolate
from comparisons.reporting import claim, markdown_table, number, percent, publish, section
from comparisons.scenes.channel import CellChannelParams
from comparisons.studies.channel import FULL, QUICK, _label, run_all, transit_time
from comparisons.studies.readings import (AS_PRINTED, PAPER_POROELASTIC_MIN, PAPER_RATIO, READINGS, ranked_readings,
                                          reading_params, run_readings)
from comparisons.studies.readings import command as reading_command

#: ``(mesh_size, wall_spacing)`` in µm, coarsest first (module doc).
LADDER = ((0.8, 0.4), (0.8, 0.2), (0.8, 0.1))
#: The quick report's (inside the test suite): the quick settings' coarse mesh at three wall spacings,
#: over its short window (no transit: the table and the claims' code paths only).
QUICK_LADDER = ((3.0, 1.6), (3.0, 0.8), (3.0, 0.4))
#: The coarser mesh (µm) each level also runs on, for the mesh's own step at that ε (module doc): the former
#: ladder's middle mesh, 1.5 times the spacing.  The quick report's: its coarse mesh's.
MESH_CHECK, QUICK_MESH_CHECK = 1.2, 3.5
#: The ladder's samples of the trajectory (min, in Pa·s; a reading stretches it with μ): about 14 while the cell
#: is wholly inside the narrow section at 40 µm/s, for the gap's median and the speed's fit.  Each sample costs
#: an evaluation of the flow (the leak), so the scene's coarser interval is kept for the runs without a gap.
OUTPUT_INTERVAL = 0.001
#: The paper as printed, on the closed membrane (module doc).
AS_PRINTED_CLOSED = "Pa·s, paper, node"
#: The models: poroelastic and the shortest relaxation time.
MODELS = (math.inf, 2.0)
#: The ceiling's model: the poroelastic cell with the network's moduli divided by this, a network that carries
#: almost no stress, which is what a relaxation much faster than the transit leaves (module doc).  The film
#: section's negligible network (moduli 1e-3 Pa) inverted a triangle on the 1.2 µm mesh; a hundredth of
#: Table 1's passes at every level.
SOFTENING = 100.0
SOFT = "soft"
#: The order the transit should converge at in ε: the film's, which converges at first order (the film
#: section's convergence table: the nodes stand a fixed fraction of ε off the surfaces the flow sees).  Three
#: levels fit their order exactly, so the limit at this order is given beside the fitted one and their spread
#: goes into the error (:func:`comparisons.convergence.extrapolate`).
EXPECTED_ORDER = 1.0
#: What the issue asks of the finest refinement: a transit that moves by less than this, an area
#: inside the membrane that drifts by at most this.
FINEST_CHANGE, AREA_DRIFT = 0.05, 0.005


def closed(name: str) -> str:
    """A reading on the closed membrane: :data:`AS_PRINTED` is :data:`AS_PRINTED_CLOSED`, any other
    reading is one already."""
    return AS_PRINTED_CLOSED if name == AS_PRINTED else name


def ladder_params(name: str, model: float | str, quick: bool) -> list[CellChannelParams]:
    """One reading and model (λ_T in min, or :data:`SOFT`) at every level of the ladder."""
    base = QUICK if quick else replace(FULL, output_interval=OUTPUT_INTERVAL)
    if model == SOFT:
        base = replace(base, shear_modulus=base.shear_modulus / SOFTENING, bulk_modulus=base.bulk_modulus / SOFTENING)
    relaxation_time = math.inf if model == SOFT else model
    return [reading_params(name, relaxation_time, replace(base, mesh_size=mesh, wall_spacing=wall))
            for mesh, wall in (QUICK_LADDER if quick else LADDER)]


def _model_label(model: float | str) -> str:
    return f"poroelastic, moduli / {SOFTENING:g}" if model == SOFT else _label(model)


def mesh_check_params(model: float, quick: bool) -> list[CellChannelParams]:
    """The printed reading's ``model`` at every level of the ladder on the coarser :data:`MESH_CHECK` mesh."""
    mesh = QUICK_MESH_CHECK if quick else MESH_CHECK
    return [replace(p, mesh_size=mesh) for p in ladder_params(AS_PRINTED_CLOSED, model, quick)]


def transit_points(quick: bool) -> list[tuple[CellChannelParams, bool]]:
    """The ladder known before any result (the printed reading's, and its mesh check; the best one's waits
    for the readings' survey), for the report's pool (:mod:`comparisons.report`)."""
    ladders = [p for model in MODELS + (SOFT,) for p in ladder_params(AS_PRINTED_CLOSED, model, quick)]
    return [(p, False) for p in ladders + [p for model in MODELS for p in mesh_check_params(model, quick)]]


def mesh_steps(fine: Extrapolation, coarse_values: list[float]) -> list[float]:
    """``|T(ε, the ladder's mesh) / T(ε, MESH_CHECK) - 1|`` at each level: the mesh's own step there."""
    return [abs(f / c - 1.0) for f, c in zip(fine.values, coarse_values)]


def _mesh_table(ladders: dict, checks: dict[float, list[float]], levels: tuple, quick: bool) -> str:
    """The mesh's own step at each level beside the ε step there (module doc)."""
    mesh = QUICK_MESH_CHECK if quick else MESH_CHECK
    rows = []
    for model, coarse in checks.items():
        e = ladders[(AS_PRINTED_CLOSED, model)][0]
        steps = mesh_steps(e, coarse)
        for i, ((_, wall), value, c, step) in enumerate(zip(levels, e.values, coarse, steps)):
            eps_step = percent(abs(e.values[i] / e.values[i - 1] - 1.0)) if i else "—"
            rows.append([_model_label(model), f"{wall:g}", number(c, 4), number(value, 4), percent(step), eps_step])
    caption = (f"The mesh's own convergence at each level ({AS_PRINTED_CLOSED}): the transit on the {mesh:g} µm mesh "
               f"and on the ladder's {levels[-1][0]:g} µm at the same ε, and the step between them beside the ladder's "
               f"step in ε that reached that level (`... --set mesh_size={mesh:g} --set wall_spacing=W`).")
    return caption + "\n\n" + markdown_table(
        ["model", "walls = ε (µm)", f"transit, mesh {mesh:g} µm (min)", f"mesh {levels[-1][0]:g} µm (min)",
         "mesh step", "ε step to this level"], rows)


def gap_summary(run: dict) -> dict:
    """The cell's speed and its gap to the walls while it is wholly inside the narrow section, from one
    ``channel`` run (:func:`comparisons.studies.channel.run_all`'s): the rear's speed fitted over those
    samples, Ca = μU/γ, the smallest and the median of the trajectory's ``min_gap`` there, the transit,
    the area drift and the integration's wall time."""
    p, extra = run["params"], run["extra"]
    trajectory = extra["trajectory"]
    t = np.asarray(trajectory["t_min"]) * 60.0
    rear, front, gap = (np.asarray(trajectory[k]) for k in ("rear_x", "front_x", "min_gap"))
    inside = (rear > 0.0) & (front < p.narrow_length)
    speed = float(np.polyfit(t[inside], rear[inside], 1)[0]) if inside.sum() >= 2 else math.nan
    gaps = gap[inside] if inside.any() else np.array([math.nan])
    return {"speed": speed, "capillary_number": p.mu * speed / p.gamma, "gap_min": float(gaps.min()),
            "gap_median": float(np.median(gaps)), "samples": int(inside.sum()), "epsilon": p.cell_epsilon,
            "transit_min": transit_time(run), "area_drift": extra["area_drift"],
            "wall_s": extra["integration_wall_s"], "mesh_size": p.mesh_size, "wall_spacing": p.wall_spacing,
            "delta_w": p.delta_w}


def converge(runs: list[dict]) -> tuple[Extrapolation, list[dict]]:
    """The transit's :class:`~comparisons.convergence.Extrapolation` over one ladder's runs (coarsest
    first) in the wall spacing, and each run's :func:`gap_summary` (``None`` for a failed run)."""
    summaries = [None if "failure" in run else gap_summary(run) for run in runs]
    spacing = [run["params"].wall_spacing for run in runs]
    return extrapolate(spacing, [transit_time(run) for run in runs], expected_order=EXPECTED_ORDER), summaries


def ratio(slow: Extrapolation, fast: Extrapolation) -> tuple[float, float]:
    """One extrapolated transit over another (the poroelastic over λ_T = 2 min, or over the soft network's),
    and its uncertainty: the two extrapolations' relative sizes added (the worst case; they come from the
    same ladder, whose errors are alike)."""
    value = slow.limit / fast.limit
    return value, value * (slow.error / slow.limit + fast.error / fast.limit)


def verdict(poroelastic_min: float, ratio_value: float) -> str:
    """Section 4.4's two figures: a poroelastic transit within a factor 2 of 30 min, a ratio of at least 5."""
    met = (0.5 * PAPER_POROELASTIC_MIN <= poroelastic_min <= 2.0 * PAPER_POROELASTIC_MIN) + (ratio_value >= 5.0)
    return ("does not hold", "holds in part", "holds")[int(met)]


def command(name: str, relaxation_time: float, quick: bool = False) -> str:
    """The ``pvcell run`` line of one reading and model at the ladder's finest level."""
    p = ladder_params(name, relaxation_time, quick)[-1]
    return (f"{reading_command(name, relaxation_time)} --set mesh_size={p.mesh_size:g} "
            f"--set wall_spacing={p.wall_spacing:g} --set output_interval={p.output_interval:g}")


def _rows(name: str, ladders: dict, levels: tuple, columns: dict) -> list[list]:
    """The table's rows of one reading: each model at each level, then its extrapolation."""
    rows = []
    for lam, (e, summaries) in ladders.items():
        for (mesh, wall), value, s in zip(levels, e.values, summaries):
            s = s or {}  # a failed run: its transit is nan, its gap unknown
            rows.append([name, _model_label(lam), f"{mesh:g}", f"{wall:g}", number(value, 4),
                         number(s.get("gap_median"), 3),
                         number(s.get("gap_min", math.nan) / s.get("delta_w", math.nan), 2),
                         f"{s['area_drift']:.1e}" if s else "—", f"{s['wall_s']:.0f}" if s else "—"])
            for key, item in (("reading", name), ("model", _model_label(lam)), ("mesh_size_um", mesh),
                              ("wall_spacing_um", wall), ("transit_min", value),
                              ("gap_median_um", s.get("gap_median", math.nan)),
                              ("gap_min_um", s.get("gap_min", math.nan)),
                              ("area_drift", s.get("area_drift", math.nan))):
                columns[key].append(item)
        rows.append([name, _model_label(lam), "→ 0", "→ 0", f"{number(e.limit, 4)} ± {number(e.error, 1)}",
                     f"order {number(e.order, 3)}; at order {EXPECTED_ORDER:g}: {number(e.expected_limit, 4)}",
                     f"finest step {percent(e.finest_change)}", "", ""])
    return rows


def _figure(ladders: dict, levels: tuple, checks: dict[float, list[float]] | None = None, check_mesh: float = 0.0):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for (name, lam), (e, _) in ladders.items():
        if not np.isfinite(e.limit):
            continue
        line, = ax.plot(e.h, np.asarray(e.values) / e.limit, "o-", label=f"{name}, {_model_label(lam)}")
        ax.errorbar([0.0], [1.0], yerr=[[e.error / e.limit]], color=line.get_color(), capsize=3)
        if name == AS_PRINTED_CLOSED and checks and lam in checks:
            ax.plot(e.h, np.asarray(checks[lam]) / e.limit, "o--", mfc="none", color=line.get_color(), lw=0.8,
                    label=f"the same on the {check_mesh:g} µm mesh")
    meshes = ", ".join(dict.fromkeys(f"{mesh:g}" for mesh, _ in levels))
    ax.set_xlabel(f"wall spacing = cell's ε (µm); mesh {meshes} µm")
    ax.set_ylabel("transit / its extrapolation (at 0)")
    ax.set_xlim(left=-0.02)
    if ax.get_legend_handles_labels()[0]:  # the quick report's windows end before any transit
        ax.legend(fontsize=7)
    return fig


def contact(closest_over_delta_w: float) -> str:
    """Whether the wall repulsion (Eq. 60, range δ_w) acted, from the smallest gap over δ_w."""
    if not np.isfinite(closest_over_delta_w):
        return "no sample inside the narrow section"
    return f"Eq. 60 {'never acts' if closest_over_delta_w > 1.0 else 'acts'} in the narrow section"


def _decide(name: str, by_model: dict, quick: bool) -> str:
    """Record one reading's converged claim (Section 4.4's two figures on the extrapolated transits) and
    say how its ladder met the issue's limits: the finest step, the area drift, the ratio."""
    slow, fast = by_model[math.inf][0], by_model[2.0][0]
    value, error = ratio(slow, fast)
    changes = [by_model[lam][0].finest_change for lam in MODELS]
    worst = float(np.max(changes))  # nan when a run failed or did not pass
    drift = max((s["area_drift"] for lam in MODELS for s in by_model[lam][1] if s), default=math.nan)
    finest_gaps = [by_model[lam][1][-1] for lam in MODELS if by_model[lam][1][-1]]
    closest = min((g["gap_min"] / g["delta_w"] for g in finest_gaps), default=math.nan)
    claim("Fig. 9, Section 4.4",
          f"transit: poroelastic ≈ 30 min, λ_T = 2 min ten times faster ({name}, converged, ΔP = 190 Pa)",
          f"{PAPER_POROELASTIC_MIN:g} min, ratio {PAPER_RATIO:g}",
          f"poroelastic {number(slow.limit, 3)} min (finest {number(slow.values[-1], 4)}), ratio {number(value, 4)} "
          f"± {number(error, 1)}; finest step {percent(worst)}",
          command(name, 2.0, quick), verdict(slow.limit, value))
    return (f"- {name}: the finest step moves the transits by {percent(changes[0])} (poroelastic) and "
            f"{percent(changes[1])} (λ_T = 2 min), {'under' if worst < FINEST_CHANGE else 'not under'} "
            f"{FINEST_CHANGE:.0%}; the largest area drift is {percent(drift, 2)} "
            f"({'within' if drift <= AREA_DRIFT else 'beyond'} {AREA_DRIFT:.1%}); at the finest level the smallest "
            f"gap is {number(closest, 2)} δ_w ({contact(closest)}); poroelastic / "
            f"λ_T = 2 converges to {number(value, 4)} ± {number(error, 1)}.")


def _cause(by_reading: dict[str, dict[float, Extrapolation]], soft: Extrapolation) -> str:
    """Why the converged ratios are what they are, from the runs themselves: the ceiling that a network
    carrying almost no stress sets on any relaxation's effect, and each reading's transit against λ_T."""
    stiff = by_reading[AS_PRINTED_CLOSED][math.inf]
    ceiling, error = ratio(stiff, soft)
    law = READINGS[AS_PRINTED_CLOSED]["law"]
    text = (f"- Why: with the network's moduli a hundredth of Table 1's (what a relaxation much faster than the "
            f"transit leaves of its stress) the printed reading's cell passes in {number(soft.limit, 3)} min against "
            f"{number(stiff.limit, 3)} min: Table 1's network lengthens the transit by {percent(ceiling - 1.0, 0)}, "
            f"so no relaxation time takes poroelastic / λ_T beyond about {number(ceiling, 3)} ± {number(error, 1)} "
            f"(with law={law}, whatever μ's unit: both transits scale with μ). ")
    for name, models in by_reading.items():
        share = (ratio(models[math.inf], models[2.0])[0] - 1.0) / (ceiling - 1.0)
        text += (f"{name}: the poroelastic transit is {number(models[math.inf].limit / MODELS[-1], 2)} of "
                 f"λ_T = {MODELS[-1]:g} min, and relaxation takes back {percent(share, 0)} of that lengthening"
                 + ("" if READINGS[name]["law"] == law else f" (the ceiling is law={law}'s, not this reading's)")
                 + ". ")
    p = CellChannelParams()
    text += (f"The group that would have to change is the network's stiffness against the drive, G / ΔP = "
             f"{number(p.shear_modulus / p.pressure_drop, 2)} at Table 1's point: the ceiling grows only as the drive "
             "falls toward the blocking pressure, where the network holds the poroelastic cell (G / ΔPc: the "
             "blocking-pressure and drive sections).")
    return text.rstrip()


def runner_up(ranked: list[str]) -> str | None:
    """The readings section's second reading on the closed membrane, the first after the best that is
    not the best itself (:func:`closed` may make two names one), or ``None``."""
    closed_names = list(dict.fromkeys(closed(name) for name in ranked))
    return closed_names[1] if len(closed_names) > 1 else None


def _standing(poroelastic_min: float, ratio_value: float) -> tuple[int, float]:
    """A reading's rank key at one level: Section 4.4's figures met (:func:`verdict`), then the ratio."""
    met = ("does not hold", "holds in part", "holds").index(verdict(poroelastic_min, ratio_value))
    return met, ratio_value if np.isfinite(ratio_value) else -math.inf


def _best_against_runner_up(best: str, runner: str | None, finest: dict[str, dict[float, float]],
                            quick: bool = False) -> str:
    """Whether the best reading (chosen on the paper's mesh) stays ahead of the runner-up at the ladder's
    finest level, by the same key as the choice (:func:`_standing`)."""
    if runner is None:
        return ""
    ratios = {name: finest[name][math.inf] / finest[name][2.0] for name in (best, runner)}
    if not all(np.isfinite(finest[name][model]) for name in (best, runner) for model in MODELS):
        return (f"- The best reading, chosen on the paper's mesh, cannot be compared with the runner-up there, "
                f"{runner}, at the finest level: a run has no transit (`{command(runner, 2.0, quick)}`).")
    stays = _standing(finest[best][math.inf], ratios[best]) >= _standing(finest[runner][math.inf], ratios[runner])
    return (f"- The best reading was chosen on the paper's mesh; at the finest level it gives poroelastic "
            f"{number(finest[best][math.inf], 4)} min and a ratio {number(ratios[best], 4)}, the runner-up there, "
            f"{runner}, {number(finest[runner][math.inf], 4)} min and {number(ratios[runner], 4)}: {best} "
            f"{'stays' if stays else 'does not stay'} the best (`{command(runner, 2.0, quick)}`).")


@section("converged", "Fig. 9 converged: the transit with the film resolved", order=47)
def build(out: Path, quick: bool) -> str:
    ranked = ranked_readings(run_readings(quick))
    best = closed(ranked[0])
    runner = runner_up(ranked)
    names = list(dict.fromkeys([AS_PRINTED_CLOSED, best]))
    keys = [(name, model) for name in names for model in MODELS] + [(AS_PRINTED_CLOSED, SOFT)]
    params = [ladder_params(name, model, quick) for name, model in keys]
    # The runner-up at the finest level only, unless it is on a ladder already.
    extra = [] if runner is None or runner in names else [ladder_params(runner, model, quick)[-1] for model in MODELS]
    checks = [mesh_check_params(model, quick) for model in MODELS]
    results = run_all([p for ladder in params for p in ladder] + extra + [p for c in checks for p in c], quick)
    runs = iter(results)
    ladders = {key: converge([next(runs) for _ in ladder]) for key, ladder in zip(keys, params)}
    finest = {name: {model: ladders[(name, model)][0].values[-1] for model in MODELS} for name in names}
    extra_runs = [next(runs) for _ in extra]
    if extra:
        finest[runner] = {model: transit_time(run) for model, run in zip(MODELS, extra_runs)}
    mesh_checks = {model: [transit_time(next(runs)) for _ in c] for model, c in zip(MODELS, checks)}
    columns = {k: [] for k in ("reading", "model", "mesh_size_um", "wall_spacing_um", "transit_min",
                               "gap_median_um", "gap_min_um", "area_drift")}
    rows, findings = [], []
    levels = QUICK_LADDER if quick else LADDER
    soft = ladders[(AS_PRINTED_CLOSED, SOFT)]
    for name in names:
        by_model = {model: ladders[(name, model)] for model in MODELS}
        rows += _rows(name, by_model | ({SOFT: soft} if name == AS_PRINTED_CLOSED else {}), levels, columns)
        findings.append(_decide(name, by_model, quick))
    findings.append(_cause({name: {model: ladders[(name, model)][0] for model in MODELS} for name in names},
                           soft[0]))
    if runner is not None:
        findings.append(_best_against_runner_up(best, runner, finest, quick))
    caption = (
        "The transit of the poroelastic and the λ_T = 2 min cell with the film refined alone (module doc): at "
        "each level the wall spacing and the cell's ε halve on one mesh; "
        "then the limit at zero spacing, with the order fitted to the last two changes (capped at "
        f"{MAX_ORDER:g}) and an error that covers the limit at the film's order {EXPECTED_ORDER:g} with its own "
        "correction (three levels fit their order exactly, so the spread between the two limits is the only test "
        "of the sequence's range). Beside each transit, the membrane's gap to the walls while the cell is wholly inside the "
        "narrow section (its median, and its smallest over δ_w: Eq. 60 acts below 1) and the area drift. "
        f"Readings: {AS_PRINTED_CLOSED} (the paper as printed, on the closed membrane) and the readings section's "
        f"best, {best}. The finest λ_T = 2 min row runs with `{command(AS_PRINTED_CLOSED, 2.0, quick)}`, the others "
        "with their reading's, model's and level's values (the output interval stretches with μ).")
    figure = _figure(ladders, levels, mesh_checks, QUICK_MESH_CHECK if quick else MESH_CHECK)
    text = publish(out, "converged", figure, columns, caption,
                   ["reading", "model", "mesh (µm)", "walls = ε (µm)", "transit (min)", "gap median (µm)",
                    "smallest gap / δ_w", "area drift", "wall (s)"], rows)
    return text + "\n\n" + _mesh_table(ladders, mesh_checks, levels, quick) + "\n\n" + "\n".join(findings)
