r"""Report section: the blocking pressure, the drive below which the cell stops at the entrance.

A body pushed into the narrow section by a drive ``ΔP`` passes once the drive
exceeds the largest pressure difference its shape can hold on its way in; at
a smaller drive it stops where the two first balance.  That largest
difference is the **blocking pressure** :math:`\Delta P_c`, and it is where
the paper's mechanism lives: a poroelastic network that holds the cell at the
entrance below it, and a relaxing one that lets the cell creep through on the
scale of ``λ_T`` (Section 4.4).  Close above it passage slows without bound,
as :math:`(\Delta P - \Delta P_c)^{-1/2}`, the law of a saddle-node (Zheng,
Ye, Komura and Doi, arXiv:2210.08991, derive it for a vesicle through a pore).

The bisection
    :math:`\Delta P_c` is the largest drive at which the cell does not pass,
    found by :func:`comparisons.bisection.refine` with a true bracket (a run
    that lodged below, one that passed above), its ends guessed and widened
    until they bracket.  Each run ends when the rear is past the entrance's
    corner arcs (``transit_at = entrance``, :mod:`comparisons.scenes.channel`):
    a cell that far in is in the uniform narrow section, where nothing can
    hold it, and the half of the transit after that decides nothing.  A run
    that lodges runs to ``t_end`` = 20 min.  A cell just above :math:`\Delta P_c`
    that would need longer counts as lodged; the saddle-node law bounds that
    bias.  With ``t = c δ^{-1/2}`` (``δ = ΔP - ΔP_c``) and the bracket's upper
    end passing at ``t_u`` from at most its width ``w`` above the threshold,
    ``c ≤ t_u w^{1/2}``, and a cell needing more than ``t_end`` is within
    ``δ ≤ w (t_u/t_end)^2`` of it (the time to reach the entrance only makes
    ``c`` smaller): the section gives the largest such bound.  A round tries
    :data:`PER_ROUND` drives, whatever the machine, and the section's
    bisections run side by side (:func:`ladders`), so a core that one
    bisection's round leaves idle runs another's.

The membrane-only body, against Laplace
    With moduli of 0.01 Pa (the network's stress under a ten-thousandth of the
    drive) the body is its membrane alone, and its threshold is exact: the
    difference of its two menisci's Laplace pressures at their largest along
    the way in, for the mesh's membrane polygon and the film the barrier
    leaves (:func:`comparisons.scenes.channel.membrane_only_threshold`,
    :func:`~comparisons.scenes.channel.barrier_film`, :mod:`comparisons.menisci`
    for the derivation).  The bisection's value against it on a ladder of
    meshes, with the order of its error fitted against the membrane's
    segment length (:func:`comparisons.convergence.fit_order`), for the
    default ``frictionless`` contact; and, on the paper's mesh, for the
    ``barrier`` whose nodal forces slide the membrane at the corner
    (:mod:`lagrangian.contact`): the tension then changes across the contact,
    which a frictionless wall cannot do, and the body holds more than Laplace
    allows whatever the mesh (``docs/channel-entrance.md``).

Table 1's poroelastic cell
    The scene's defaults with ``relaxation_time = inf``, on the same ladder,
    extrapolated (:func:`comparisons.convergence.extrapolate`): each level's
    value, the order, the limit and the finest refinement's change.  Its
    ratio ``G / ΔPc`` is the network's stiffness against the drive that holds
    the cell: the cell passes where the drive beats it.

The best reading's cell has the same threshold
    The readings (:mod:`comparisons.studies.readings`) differ in μ's unit,
    the law and how the relaxation is discretised.  At ``λ_T = ∞`` nothing
    relaxes, and a lodged cell is a steady Stokes flow with forces: its
    velocities scale as ``ΔP/μ`` and its stresses as ``ΔP`` alone, so
    whether a drive has a lodged state does not depend on μ, and ΔPc is the
    same for every reading with Table 1's law (``law = paper``), the best
    reading ("Pa·min, paper, ucm") among them.  Only the time to lodge or
    pass scales, by the ratio of the μ's: a bisection of that reading needs
    ``t_end`` that many times longer to decide the same drives.  The section
    checks it with two runs: the best reading at the paper mesh's bracket
    ends, its ``t_end`` so scaled (:func:`best_reading_check`), must lodge
    at the lower one and pass at the upper.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from comparisons.bisection import Bracket, BracketError, refine, rounded
from comparisons.convergence import Extrapolation, extrapolate, fit_order
from comparisons.reporting import SectionText, markdown_table, number, percent, save_figure, save_table, section
from comparisons.scenes.channel import CellChannelParams, barrier_film, membrane_only_threshold, membrane_spacing
from comparisons.studies.channel import FULL, QUICK, run_all

#: The membrane-only body: the network's moduli far below any drive here (Pa).
MEMBRANE_ONLY = {"relaxation_time": math.inf, "shear_modulus": 0.01, "bulk_modulus": 0.01}
#: Table 1's poroelastic cell.
POROELASTIC = {"relaxation_time": math.inf}
#: The runs of a bisection: to the entrance's end or 20 min, sampled each minute (the samples are not
#: read).  A lodged membrane-only body does not sit still (its membrane circulates, driven by the leak
#: through the films, and the nodes passing the corners move its front by tenths of a µm), so a
#: lodged run's cost grows with ``t_end``; the bias of a shorter one is bounded in the section.
RUNS = {"transit_at": "entrance", "t_end": 20.0, "output_interval": 1.0, "step_extremes": False}
#: The meshes (µm): the paper's and two refinements by about 1.45 each (22, 32 and 46 membrane nodes).
LADDER = (2.3, 1.6, 1.1)
QUICK_LADDER = (QUICK.mesh_size,)
#: The bracket's width at which a bisection stops, relative to its upper end: two rounds of two runs
#: after the membrane-only ends, three after the poroelastic cell's first (each round narrows it
#: threefold); the runs closest to the threshold are the costliest.
TOLERANCE, QUICK_TOLERANCE = 0.025, 0.2
#: The first ends of the membrane-only bisections, relative to the exact threshold (the frictionless
#: body's error falls from about 12 % on the paper's mesh; the barrier's stays near a third).
MEMBRANE_ENDS = {"frictionless": (0.99, 1.2), "barrier": (1.25, 1.45)}
#: The poroelastic cell's first ends on the coarsest mesh (Pa), then each level's from the one before.
POROELASTIC_ENDS, POROELASTIC_NEXT = (28.0, 42.0), (0.92, 1.08)
#: How far an end that misses is moved out (comparisons.bisection.refine's ``widen``).
WIDEN = 1.15
#: The values a full report's bisection round tries at once: a constant, so that a bisection tries
#: the same drives, and gives the same bracket, on every machine (it was the core count).  Two keep
#: both of a two-core machine's workers busy on one bisection; the ladders run side by side
#: (:func:`ladders`), so more cores still have work.
PER_ROUND = 2


@dataclass(frozen=True)
class Threshold:
    """One bisection's outcome: the bracket, or the failure that stopped it.

    Attributes
    ----------
    params : CellChannelParams
        The runs' parameters but the drive.
    bracket : Bracket or None
        ``None`` when a run failed.
    upper_transit_min : float
        The bracket's upper end's passage time to the entrance's end (min; nan without a bracket).
    failure : str
        The failing run's drive and message, or "".
    """

    params: CellChannelParams
    bracket: Bracket | None
    upper_transit_min: float = math.nan
    failure: str = ""

    @property
    def value(self) -> float:
        return self.bracket.value if self.bracket is not None else math.nan

    @property
    def half_width(self) -> float:
        return self.bracket.half_width if self.bracket is not None else math.nan


def _base(quick: bool, mesh_size: float, body: dict, contact: str | None = None) -> CellChannelParams:
    base = QUICK if quick else FULL  # RUNS sets t_end
    return replace(base, mesh_size=mesh_size, **body, **RUNS, **({"contact": contact} if contact else {}))


def threshold(base: CellChannelParams, lower: float, upper: float, quick: bool,
              rel_tol: float | None = None, stop: threading.Event | None = None) -> Threshold:
    """The bisection of ``base``'s drive from ``[lower, upper]`` (widened if it misses) to ``rel_tol``
    (the section's :data:`TOLERANCE` by default), its runs through the report's cache and pool
    (:func:`comparisons.studies.channel.run_all`); once ``stop`` is set, no new round starts."""
    runs: dict[float, dict] = {}

    def passes(values):
        if stop is not None and stop.is_set():
            raise _Abandoned("the section ended before this bisection")
        for value, run in zip(values, run_all([replace(base, pressure_drop=v) for v in values], quick)):
            if "failure" in run:
                raise _Failed(f"ΔP = {value:g} Pa: {run['failure'].split(';')[0]}")
            runs[value] = run
        return [runs[v]["extra"]["status"] == "passed" for v in values]

    try:
        if rel_tol is None:
            rel_tol = QUICK_TOLERANCE if quick else TOLERANCE
        bracket = refine(passes, lower, upper, rel_tol=rel_tol, per_round=1 if quick else PER_ROUND, widen=WIDEN)
    except (_Failed, BracketError) as reason:
        return Threshold(base, None, failure=str(reason))
    return Threshold(base, bracket, float(runs[bracket.upper]["extra"]["transit_time_min"]))


class _Failed(RuntimeError):
    """A bisection's run ended in a numerical failure: it neither passed nor lodged."""


class _Abandoned(RuntimeError):
    """A bisection running beside others was told to stop: the section failed or was interrupted."""


def exact_threshold(p: CellChannelParams) -> float:
    """The membrane-only body's exact Laplace threshold on ``p``'s mesh, with the barrier's film (Pa)."""
    return float(membrane_only_threshold(p, barrier_film(p)).pressure)


def _membrane_bisections(quick: bool) -> list[tuple[CellChannelParams, float, float, float]]:
    """Each membrane-only bisection as ``(params, exact, lower, upper)``: the frictionless contact on
    every mesh of the ladder, the barrier on the coarsest (module doc), ends from the exact value."""
    ladder = QUICK_LADDER if quick else LADDER
    bisections = []
    for contact, meshes in (("frictionless", ladder), ("barrier", () if quick else ladder[:1])):
        for mesh in meshes:
            p = _base(quick, mesh, MEMBRANE_ONLY, contact)
            exact = exact_threshold(p)
            bisections.append((p, exact, *(f * exact for f in MEMBRANE_ENDS[contact])))
    return bisections


def membrane_ladder(quick: bool, apply: Callable = map, stop: threading.Event | None = None
                    ) -> dict[str, list[tuple[Threshold, float]]]:
    """The membrane-only body's thresholds with their exact values, by contact; ``apply`` maps the
    bisections (``map``, or an executor's, to run them side by side), ``stop`` as for :func:`threshold`."""
    bisections = _membrane_bisections(quick)
    thresholds = apply(lambda b: threshold(b[0], b[2], b[3], quick, stop=stop), bisections)
    found: dict[str, list[tuple[Threshold, float]]] = {}
    for (p, exact, _, _), t in zip(bisections, thresholds):
        found.setdefault(p.contact, []).append((t, exact))
    return found


def ladders(quick: bool) -> tuple[dict[str, list[tuple[Threshold, float]]], list[Threshold]]:
    """:func:`membrane_ladder` and :func:`poroelastic_ladder`; in a full report side by side.

    A bisection is a chain of rounds, each waiting for its slowest run, and a
    lone chain leaves a worker idle while the round's other run finishes (a
    lodged run takes its whole ``t_end``, a passing one less).  The
    membrane-only bisections and the poroelastic ladder do not depend on one
    another, so each runs in its own thread of the report's process, its
    rounds queued in the report's pool with the others': a worker a round
    leaves idle takes another chain's run.  Every chain tries the values its
    own outcomes decide (:data:`PER_ROUND` a round), so the brackets are
    those of the chains one after another, whatever the order the runs end in.
    The quick report, whose runs are serial in the test suite, runs them in turn.
    """
    if quick:
        return membrane_ladder(quick), poroelastic_ladder(quick)
    from concurrent.futures import ThreadPoolExecutor

    stop = threading.Event()
    threads = ThreadPoolExecutor()  # at least five threads, one a chain: the default is the cores + 4
    try:
        poroelastic = threads.submit(poroelastic_ladder, quick, stop)  # the longest chain: its rounds first
        membrane = membrane_ladder(quick, threads.map, stop)
        return membrane, poroelastic.result()
    finally:
        # After a failure or an interrupt the other chains start no new round, and nothing waits for
        # them: the report's pool, stopped on the way out, ends the rounds they wait on.
        stop.set()
        threads.shutdown(wait=False, cancel_futures=True)


def transit_points(quick: bool) -> list[tuple[CellChannelParams, bool]]:
    """The first runs of every bisection whose ends are known before any run (the report's pool
    starts them early): both ends of each membrane-only ladder's and the poroelastic cell's first."""
    if quick:
        return []
    points = [replace(p, pressure_drop=rounded(end)) for p, _, *ends in _membrane_bisections(quick) for end in ends]
    p = _base(quick, LADDER[0], POROELASTIC)
    points += [replace(p, pressure_drop=rounded(v)) for v in POROELASTIC_ENDS]
    return [(p, False) for p in points]


def poroelastic_ladder(quick: bool, stop: threading.Event | None = None) -> list[Threshold]:
    """Table 1's poroelastic cell's thresholds, coarsest mesh first, each level's ends from the one before
    (``stop`` as for :func:`threshold`)."""
    found: list[Threshold] = []
    lower, upper = POROELASTIC_ENDS
    for mesh in QUICK_LADDER if quick else LADDER:
        found.append(threshold(_base(quick, mesh, POROELASTIC), lower, upper, quick, stop=stop))
        if np.isfinite(found[-1].value):
            lower, upper = (f * found[-1].value for f in POROELASTIC_NEXT)
    return found


def best_reading_check(quick: bool, bisection: Threshold) -> tuple[str, list[dict]]:
    """The best reading's poroelastic cell (:mod:`comparisons.studies.readings`, on the closed membrane)
    at the two ends of ``bisection``'s bracket, its ``t_end`` scaled by its μ over the bisection's (module
    doc: only the times scale): ``(name, [run at the lower end, run at the upper end])``, no runs without
    a bracket."""
    from comparisons.studies.converged import closed
    from comparisons.studies.readings import READINGS, best_reading, run_readings

    name = closed(best_reading(run_readings(quick)))
    if bisection.bracket is None:
        return name, []
    p = replace(bisection.params, **READINGS[name])
    scale = p.mu / bisection.params.mu
    p = replace(p, t_end=p.t_end * scale, output_interval=p.output_interval * scale)
    ends = (bisection.bracket.lower, bisection.bracket.upper)
    return name, run_all([replace(p, pressure_drop=v) for v in ends], quick)


def _best_reading_text(name: str, runs: list[dict], bisection: Threshold) -> str:
    """The check's paragraph: whether the best reading lodges and passes where the printed one does."""
    if not runs:
        return f"**The best reading** ({name}) was not checked: the printed reading's bisection failed."
    lower, upper = (r["extra"]["status"] if "extra" in r else "failed" for r in runs)
    same = lower == "did_not_pass" and upper == "passed"
    t_end = runs[0]["params"].t_end
    return (f"**The best reading** ({name}) at the ends of the {bisection.params.mesh_size:g} µm mesh's "
            f"poroelastic bracket, its t_end "
            f"{t_end:g} min ({number(t_end / bisection.params.t_end, 3)} times the bisection's: its μ over Table "
            f"1's): at {bisection.bracket.lower:.6g} Pa {lower.replace('_', ' ')}, at "
            f"{bisection.bracket.upper:.6g} Pa {upper.replace('_', ' ')}"
            + (f" in {number(runs[1]['extra']['transit_time_min'], 3)} min" if upper == "passed" else "")
            + (": its threshold is the printed reading's, as the module doc derives for every reading with "
               "Table 1's law." if same else ": not the printed reading's bracket."))


def _command(t: Threshold, lower: float, upper: float, quick: bool) -> str:
    """The sweep that runs the bisection of ``t`` alone (the report's first ends; a widening may differ)."""
    p, default = t.params, CellChannelParams()
    settings = " ".join(f"--set {k}={getattr(p, k):g}" if isinstance(getattr(p, k), float)
                        else f"--set {k}={getattr(p, k)}"
                        for k in ("mesh_size", "wall_spacing", "relaxation_time", "shear_modulus", "bulk_modulus",
                                  "contact", "transit_at", "t_end")
                        if getattr(p, k) != getattr(default, k))
    return (f"pvcell sweep channel --bisect pressure_drop={lower:.4g},{upper:.4g} --tolerance "
            f"{QUICK_TOLERANCE if quick else TOLERANCE:g} {settings} --out DIR")


def _cells(t: Threshold) -> list[str]:
    if t.bracket is None:
        return ["failed: " + t.failure, "", ""]
    return [f"{t.value:.4g} ± {t.half_width:.2g}", str(len(t.bracket.tried)), number(t.upper_transit_min)]


def _figure(out: Path, membrane: dict, poroelastic: list[Threshold], extrapolation: Extrapolation | None) -> str:
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    for contact, marker in (("frictionless", "o-"), ("barrier", "s")):
        rows = membrane.get(contact, [])
        h = [membrane_spacing(t.params) for t, _ in rows]
        error = [t.value / exact - 1.0 for t, exact in rows]
        left.errorbar(h, error, yerr=[t.half_width / exact for t, exact in rows], fmt=marker,
                      label=f"contact={contact}", capsize=3)
    left.axhline(0.05, color="k", ls=":", lw=0.8, label="5 %")
    left.set_xscale("log")
    left.set_yscale("log")
    left.set_xlabel("membrane segment length h (µm)")
    left.set_ylabel("ΔPc / exact Laplace - 1")
    left.set_title("membrane-only body")
    left.legend(fontsize=8)
    h = [membrane_spacing(t.params) for t in poroelastic]
    right.errorbar(h, [t.value for t in poroelastic], yerr=[t.half_width for t in poroelastic], fmt="o-",
                   capsize=3, label="bisection")
    if extrapolation is not None and np.isfinite(extrapolation.limit):
        right.axhspan(extrapolation.limit - extrapolation.error, extrapolation.limit + extrapolation.error,
                      color="C1", alpha=0.3, label="extrapolated")
    right.set_xlabel("membrane segment length h (µm)")
    right.set_ylabel("ΔPc (Pa)")
    right.set_title("Table 1's poroelastic cell")
    right.legend(fontsize=8)
    return save_figure(fig, out, "blocking_pressure")


def _bias(t: Threshold) -> float:
    """The saddle-node bound on how far below the threshold a run that needs longer than ``t_end``
    lies, relative to the threshold (module doc); nan without a bracket."""
    if t.bracket is None:
        return math.nan
    width = t.bracket.upper - t.bracket.lower
    return width * (t.upper_transit_min / t.params.t_end) ** 2 / t.value


def _membrane_summary(membrane: dict[str, list[tuple[Threshold, float]]]) -> tuple[str, str]:
    """The membrane-only rows' paragraph and the finding's half: the frictionless body's error against
    Laplace on the ladder (its fitted order) and the barrier's ratio."""
    frictionless = [(membrane_spacing(t.params), t.value / exact - 1.0) for t, exact in membrane["frictionless"]]
    finest = frictionless[-1][1]
    fitted = len(frictionless) >= 2 and all(np.isfinite(e) and e > 0.0 for _, e in frictionless)
    order = fit_order(*np.array(frictionless).T) if fitted else math.nan
    barrier = membrane.get("barrier", [])
    ratio = barrier[0][0].value / barrier[0][1] if barrier else math.nan
    trend = (f"its error falls as the membrane is refined, at order {number(order, 2)} in the segment length "
             f"(least squares over the {len(frictionless)} meshes), to {percent(finest)} on the finest mesh"
             if fitted else f"its threshold is {percent(finest)} above the exact value on the "
             f"{frictionless[-1][0]:.3g} µm mesh")
    friction = (f"; with the barrier it holds {number(ratio, 3)} times Laplace's value on the paper's mesh, the "
                "friction of its nodal forces at the corner (`lagrangian/contact.py`)" if barrier else "")
    text = f"**The membrane-only body.** With the frictionless contact {trend}{friction}."
    finding = (f"The membrane-only body's blocking pressure is {percent(finest)} above its exact Laplace value "
               f"with the frictionless contact on the finest mesh"
               + (f" (order {number(order, 2)})" if fitted else "")
               + (f", where the barrier's friction holds {number(ratio, 3)} times it" if barrier else ""))
    return text, finding


def _poroelastic_summary(poroelastic: list[Threshold], extrapolation: Extrapolation | None) -> tuple[str, str]:
    """The poroelastic rows' paragraph and the finding's half: the extrapolated threshold and ``G / ΔPc``."""
    G = CellChannelParams().shear_modulus
    value = extrapolation.limit if extrapolation is not None else poroelastic[-1].value
    if extrapolation is not None:
        limit = (f"{extrapolation.limit:.4g} ± {extrapolation.error:.2g} Pa (extrapolated at order "
                 f"{number(extrapolation.order)}; the finest refinement moved it by "
                 f"{percent(extrapolation.finest_change)})")
    else:
        limit = f"{number(value, 4)} Pa (one level, not extrapolated)"
    text = (f"**Table 1's poroelastic cell** is held at the entrance below {limit}: G / ΔPc = "
            f"{number(G / value, 3)}, where Table 1's drive (190 Pa) has G / ΔP = 0.75. Below it the poroelastic "
            "cell stays at the entrance; a relaxing network's stress decays on the scale of λ_T, so there only "
            "the relaxing cells can pass.")
    return text, f"Table 1's poroelastic cell is held below {number(value, 3)} Pa (G / ΔPc = {number(G / value, 2)})"


@section("blocking", "The blocking pressure: the drive below which the cell stops at the entrance", order=48)
def build(out: Path, quick: bool) -> SectionText:
    membrane, poroelastic = ladders(quick)
    values = [t.value for t in poroelastic]
    extrapolation = (extrapolate([membrane_spacing(t.params) for t in poroelastic], values)
                     if len(values) >= 2 and np.all(np.isfinite(values)) else None)
    rows, columns = [], {k: [] for k in ("body", "contact", "mesh_size", "h", "lower", "upper", "runs", "exact",
                                         "ratio", "upper_transit_min")}
    for body, t, exact in ([("membrane only", t, exact) for found in membrane.values() for t, exact in found]
                           + [("poroelastic", t, math.nan) for t in poroelastic]):
        p = t.params
        h = membrane_spacing(p)
        ratio = t.value / exact if np.isfinite(exact) else math.nan
        rows.append([body, p.contact, f"{p.mesh_size:g}", f"{h:.3g}", *_cells(t),
                     number(exact, 4), "—" if not np.isfinite(ratio) else f"{ratio:.3f}"])
        for key, value in zip(columns, [body, p.contact, p.mesh_size, h,
                                        t.bracket.lower if t.bracket else math.nan,
                                        t.bracket.upper if t.bracket else math.nan,
                                        len(t.bracket.tried) if t.bracket else 0, exact, ratio,
                                        t.upper_transit_min]):
            columns[key].append(value)
    table = save_table(out, "blocking_pressure", columns)
    png = _figure(out, membrane, poroelastic, extrapolation)

    best, best_runs = best_reading_check(quick, poroelastic[0])
    membrane_text, membrane_finding = _membrane_summary(membrane)
    poroelastic_text, poroelastic_finding = _poroelastic_summary(poroelastic, extrapolation)
    first, poro_first = membrane["frictionless"][0], poroelastic[0]
    biases = [_bias(t) for found in membrane.values() for t, _ in found] + [_bias(t) for t in poroelastic]
    bias = max((b for b in biases if np.isfinite(b)), default=math.nan)
    text = "\n\n".join([
        f"![{png}]({png})",
        "Each row is one bisection (`comparisons/bisection.py`): the largest drive at which the cell does not "
        "pass, as the bracket's middle ± half its width, after the runs counted, each to the entrance's end "
        "(`transit_at=entrance`: a rear past the corners' arcs has nothing left to hold it) or to t_end "
        f"= {poro_first.params.t_end:g} min. The exact value is the membrane-only body's Laplace threshold for "
        "the mesh's membrane polygon with the barrier's film (`comparisons/menisci.py`). The passage time is "
        "the bracket's upper end's, to the "
        "entrance's end: near the threshold it grows as (ΔP − ΔPc)^(-1/2), so a cell that would pass only after "
        f"t_end lies within w (t_u / t_end)² of the threshold (w the bracket's width), at most "
        f"{percent(bias, 2)} of it in this table (table: [{table}]({table})). The first row is "
        f"`{_command(first[0], *(f * first[1] for f in MEMBRANE_ENDS['frictionless']), quick)}`; "
        f"the poroelastic rows `{_command(poro_first, *POROELASTIC_ENDS, quick)}` with their mesh.",
        markdown_table(["body", "contact", "mesh (µm)", "h (µm)", "ΔPc (Pa)", "runs", "passage at the upper end "
                        "(min)", "exact (Pa)", "ΔPc / exact"], rows),
        membrane_text, poroelastic_text, _best_reading_text(best, best_runs, poroelastic[0]),
    ])
    finding = membrane_finding + "; " + poroelastic_finding + "."
    return SectionText(text, finding)
