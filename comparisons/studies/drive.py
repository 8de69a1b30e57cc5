r"""Report section: the transit against the drive, from Table 1's 190 Pa down past the blocking pressure.

Table 1's drive (190 Pa) beats the network: G/ΔP = 0.75, and every model of
Fig. 9 passes in about two seconds, too fast for any λ_T to matter (the
channel section).  The paper's mechanism needs a network that holds the cell,
a drive near or below the poroelastic cell's blocking pressure ΔPc (the
blocking-pressure section, :mod:`comparisons.studies.blocking`).  Here the four
models of Fig. 9 (λ_T = ∞, 17, 5 and 2 min) run on the paper's mesh from
190 Pa down to below ΔPc (:data:`DRIVES`), each to its exit or to ``t_end``.

The saddle-node above ΔPc
    Just above ΔPc the poroelastic cell passes the entrance through the
    bottleneck left by the merger of its lodged state with an unstable one.
    The slow coordinate ``a`` there obeys ``ȧ = δ + b a²`` (``δ = ΔP − ΔPc``
    in the drive's units), so the time spent in the bottleneck is
    ``π / √(b δ)``: the passage time diverges as ``δ^{-1/2}`` (Strogatz,
    *Nonlinear Dynamics and Chaos*, Section 4.3; Zheng, Ye, Komura and Doi,
    arXiv:2210.08991, for a vesicle through a pore).  The section fits
    ``t = c (ΔP − ΔPc)^{-β}`` to the poroelastic cell's passage to the
    entrance's end (``transit_at = entrance``) at the drives of
    :data:`FIT_OFFSETS` above the bisection's bracket, with ΔPc free inside the
    bracket (the bisection proves it there: a run lodged at its lower end, one
    passed at its upper), and gives ``β`` against the law's 1/2 with its fit
    range, and the local exponent between successive drives.  The travel
    outside the bottleneck adds a regular part that makes the effective ``β``
    smaller than 1/2 far from ΔPc, and only there: the local exponents then
    rise toward 1/2 as the drive nears the threshold.

    Where they do not (a ``β`` near 1/3 at every δ measured, on the paper's
    mesh with the frictionless contact), the bottleneck's normal form is not
    the generic one: ``ȧ = δ + b|a|^p`` takes ``t ∝ δ^{1/p - 1}``, and
    ``β = 1/3`` is ``p = 3/2``.  Readings of that, none yet measured: the
    barrier's energy is C² only at ``d = δ_w`` (its stiffness jumps there,
    :mod:`lagrangian.contact`); the corner's arcs meet the straight walls with
    a jump in curvature; the frictionless projection's tangent turns at a
    node as the contact moves from one segment to the next; the membrane's
    nodes pass the corner one at a time, each a bottleneck of its own, and
    the asymptotic regime of the last one lies below the δ reached.  Each is
    a run away: ``delta_w``, ``corner_radius`` (0 for a sharp corner),
    ``contact=barrier`` and ``mesh_size`` on the fit's drives.  With the fit, the
    drive at which the poroelastic transit is the paper's 30 min is ``δ_30 =
    (c / 30 min)^{1/β}`` above ΔPc: the section gives the width of the window
    of drives in which the poroelastic transit lies between 15 and 60 min.

The relaxing cell below ΔPc: a liquid of viscosity G λ_T
    Eq. 35 relaxes the reference toward the current configuration at the rate
    ``1/λ_T``.  Linearised, the network's stress obeys Maxwell's law
    ``σ̇ + σ/λ_T = 2G ε̇`` (the shear section): on time scales longer than
    λ_T it is a liquid of viscosity ``η = G λ_T``, on shorter ones a solid
    of modulus G.  A cell held below ΔPc stops; its stress then decays as
    ``e^{-t/λ_T}`` while the drive holds the strain, until the stress left no
    longer holds the cell against the drive, and the cell deforms at the
    rate ``ε̇ ~ (ΔP − ΔP_m)/(G λ_T)`` that the excess of the drive over what
    the membrane alone holds (ΔP_m, the membrane-only threshold) gives a
    liquid of that viscosity.  Both the hold and the creep scale with λ_T;
    the cell's travel to the entrance and through the narrow section once
    released do not (they take seconds, as above ΔPc).  So below ΔPc

    .. math:: t_{transit}(λ_T) \approx t_0 + k(ΔP)\, λ_T ,

    with ``k`` growing as ΔP falls toward ΔP_m, and above ΔPc the relaxing
    cell differs from the poroelastic one by a relative ``O(t_p / λ_T)``
    (``t_p`` the poroelastic transit: the relaxation it had time for), so
    their ratio tends to 1 as the drive grows and diverges as the drive
    falls to ΔPc, where ``t_p → ∞`` and the relaxing transit stays finite.
    The section fits ``t_0`` and ``k`` to the three relaxing cells at each
    drive below ΔPc and gives the fit's largest residual: the check of this
    derivation.

Fig. 9 where its mechanism lives
    The paper's λ_T = 2 min cell takes about 3 min (a tenth of the
    poroelastic cell's 30).  :data:`FIG9_DRIVE` is the map's drive at which
    this project's λ_T = 2 min cell takes the paper's 3 min; there the
    section gives Fig. 9's rear positions, the order of the transits, the
    strain energy and the gap of Fig. 9's explanation (the poroelastic gap is
    the smaller), each read while the cell is held at the entrance (front in
    the narrow section, rear behind it), since the poroelastic cell never
    gets further.  The order's uncertainty is the relaxing transits' change
    on the once-refined mesh (:data:`CHECK_MESH`, :data:`CHECK_CASES`).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from comparisons.bisection import rounded
from comparisons.reporting import (UNMEASURED, SectionText, claim, markdown_table, number, ordering_verdict,
                                   percent, save_figure, save_table, section)
from comparisons.scenes.channel import CellChannelParams
from comparisons.studies import blocking
from comparisons.studies.channel import (CASES, FULL, QUICK, QUICK_CASES, _label, plot_rear_positions, run_all,
                                        transit_time)

#: The drives of the map (Pa): Table 1's, two between it and the blocking pressure, one just above it
#: (the paper's mesh's ΔPc is about 34.5 Pa; the fit's runs are closer) and two below it.
DRIVES = (190.0, 60.0, 45.0, 38.0, 30.0, 25.0)
QUICK_DRIVES = (190.0, 30.0)
#: The map's runs: the whole transit (to the exit, as Fig. 9), sampled every 0.1 min (the transit is
#: the event's, not a sample's); a cell that has not passed by t_end = 60 min is reported lodged.
MAP_RUNS = {"output_interval": 0.1, "step_extremes": False, "t_end": 60.0}
QUICK_MAP_RUNS = {"output_interval": 0.1, "step_extremes": False, "t_end": 1.0}
#: The saddle-node fit's bracket: the blocking section's bisection on the paper's mesh, narrowed on to this
#: share of its upper end (a few more rounds from the section's own runs), so that the fit's drives reach
#: within a few hundredths of a Pa of the threshold, where the law is asymptotic.
FIT_TOLERANCE = 0.002
QUICK_FIT_TOLERANCE = blocking.QUICK_TOLERANCE  # quick: the section's own bracket, no more runs
#: The fit's drives above that bracket, in units of its width (the runs of
#: :data:`comparisons.studies.blocking.RUNS`, poroelastic, on the paper's mesh), beside the bisections'
#: own passing runs.
FIT_OFFSETS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0)
QUICK_FIT_OFFSETS = (0.25, 0.5, 1.0)
#: The fit keeps the passing drives within this share of ΔPc above it (the bottleneck's regime).
FIT_RANGE, QUICK_FIT_RANGE = 0.1, 0.5
#: The paper's poroelastic transit (min) and the window around it whose drives the section measures.
PAPER_POROELASTIC_MIN, WINDOW_MIN = 30.0, (15.0, 60.0)
#: The paper's λ_T = 2 min transit (min): a tenth of its poroelastic one.
PAPER_FAST_MIN = 3.0
#: The drive of Fig. 9 where its mechanism lives (Pa): the map's drive at which the λ_T = 2 min cell
#: takes the paper's 3 min (module doc), the mesh of its check (µm) and the models checked there (the two
#: fastest: λ_T = 17 min's hold costs as much again).
FIG9_DRIVE, CHECK_MESH, CHECK_CASES = 30.0, 1.6, (5.0, 2.0)


def _map_base(quick: bool) -> CellChannelParams:
    return replace(QUICK if quick else FULL, **(QUICK_MAP_RUNS if quick else MAP_RUNS))


def map_points(quick: bool) -> list[CellChannelParams]:
    """Every run of the map, the drives' largest cost first (the lowest drives creep longest)."""
    base = _map_base(quick)
    return [replace(base, pressure_drop=P, relaxation_time=lam)
            for P in sorted(QUICK_DRIVES if quick else DRIVES) for lam in (QUICK_CASES if quick else CASES)]


def check_points(quick: bool) -> list[CellChannelParams]:
    """:data:`CHECK_CASES` at :data:`FIG9_DRIVE` on :data:`CHECK_MESH` (the order's uncertainty)."""
    if quick:
        return []
    base = replace(_map_base(quick), pressure_drop=FIG9_DRIVE, mesh_size=CHECK_MESH)
    return [replace(base, relaxation_time=lam) for lam in CHECK_CASES]


def transit_points(quick: bool) -> list[tuple[CellChannelParams, bool]]:
    """The runs known before any result, for the report's pool (the fit's wait for the bisection)."""
    return [] if quick else [(p, False) for p in map_points(quick) + check_points(quick)]


def saddle_node_fit(drives: np.ndarray, times: np.ndarray, bracket: tuple[float, float],
                    beta: float | None = None) -> dict:
    """``t = c (ΔP − ΔPc)^{-β}`` fitted in logarithms with ΔPc inside ``bracket`` (module doc), ``β``
    free or held at ``beta``.

    Returns ``{"beta", "beta_error", "threshold", "threshold_error", "c", "n"}`` (the errors one
    standard deviation from the fit's covariance, ``beta_error`` 0 for a held ``β``); nan entries with
    fewer points than one more than the unknowns."""
    from scipy.optimize import curve_fit

    drives, times = np.asarray(drives, float), np.asarray(times, float)
    nan = {"beta": math.nan, "beta_error": math.nan, "threshold": math.nan, "threshold_error": math.nan,
           "c": math.nan, "n": len(drives)}
    if len(drives) < (4 if beta is None else 3):
        return nan
    lower, upper = bracket
    upper = min(upper, drives.min()) * (1 - 1e-12)  # ΔPc below every drive that passed

    def model(P, log_c, b, threshold):
        return log_c - b * np.log(np.maximum(P - threshold, 1e-300))

    middle = min(max(0.5 * (lower + upper), lower), upper)
    if beta is None:
        f, start, low, high = model, (math.log(np.median(times)), 0.5, middle), [-np.inf, 0.0, lower], \
            [np.inf, 5.0, upper]
    else:
        def f(P, log_c, threshold):
            return model(P, log_c, beta, threshold)
        start, low, high = (math.log(np.median(times)), middle), [-np.inf, lower], [np.inf, upper]
    try:
        values, covariance = curve_fit(f, drives, np.log(times), p0=start, bounds=(low, high))
    except (RuntimeError, ValueError):
        return nan
    errors = np.sqrt(np.diag(covariance)) if np.all(np.isfinite(covariance)) else np.full(len(values), math.nan)
    if beta is not None:
        values, errors = np.insert(values, 1, beta), np.insert(errors, 1, 0.0)
    return {"beta": float(values[1]), "beta_error": float(errors[1]), "threshold": float(values[2]),
            "threshold_error": float(errors[2]), "c": float(math.exp(values[0])), "n": len(drives)}


def local_exponents(drives: np.ndarray, times: np.ndarray, threshold: float) -> np.ndarray:
    """``-d log t / d log δ`` between successive drives (``δ = ΔP − threshold``), nearest first: how the
    effective exponent approaches the law's 1/2 as the drive nears the threshold."""
    order = np.argsort(drives)
    delta, t = np.asarray(drives, float)[order] - threshold, np.asarray(times, float)[order]
    return -np.diff(np.log(t)) / np.diff(np.log(delta))


def window(fit: dict, times: tuple[float, float] = WINDOW_MIN) -> tuple[float, float]:
    """How far above ΔPc (Pa) the drives lie at which the fitted poroelastic passage takes ``times`` (min),
    longest first: ``δ = (c / t)^{1/β}``, which needs no threshold (the window's width is the fit's ``c`` and
    ``β`` alone)."""
    return tuple((fit["c"] / t) ** (1.0 / fit["beta"]) for t in sorted(times, reverse=True))


def window_width(fit: dict, times: tuple[float, float] = WINDOW_MIN) -> float:
    """The width (Pa) of :func:`window`'s drives; nan for a fit that failed (its entries are nan)."""
    low, high = window(fit, times)
    return high - low


def linear_in_relaxation_time(lams: list[float], times: list[float]) -> tuple[float, float, float]:
    """``t = t_0 + k λ_T`` by least squares: ``(t_0, k, largest |residual| / t)`` (nan with fewer than
    three finite transits)."""
    pairs = [(l, t) for l, t in zip(lams, times) if np.isfinite(t)]
    if len(pairs) < 3:
        return math.nan, math.nan, math.nan
    lam, t = np.array(pairs).T
    k, t0 = np.polyfit(lam, t, 1)
    return float(t0), float(k), float(np.max(np.abs(t0 + k * lam - t) / t))


def _held(run: dict, corner_radius: float) -> np.ndarray:
    """The samples at which the cell is held at the entrance: front past the corners, rear behind x = 0."""
    tr = run["extra"]["trajectory"]
    front, rear = np.asarray(tr["front_x"]), np.asarray(tr["rear_x"])
    return (front > corner_radius) & (rear < 0.0)


def held_median(run: dict, key: str, corner_radius: float) -> float:
    """The median of trajectory ``key`` over the samples at which the cell is held (nan if none)."""
    if "extra" not in run:
        return math.nan
    held = _held(run, corner_radius)
    values = np.asarray(run["extra"]["trajectory"][key])[held]
    return float(np.median(values)) if len(values) else math.nan


def _map_figure(out: Path, drives: list[float], cases: tuple, times: dict, threshold: float) -> str:
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    for lam in cases:
        t = np.array([times[P, lam] for P in drives])
        x = np.array(drives) / threshold
        left.plot(x, t, "o-" if math.isinf(lam) else "s--", label=_label(lam),
                  color="grey" if math.isinf(lam) else None)
    left.axvline(1.0, color="k", ls=":", lw=0.8, label="ΔPc (poroelastic)")
    left.set_xscale("log")
    left.set_yscale("log")
    left.set_xlabel("ΔP / ΔPc")
    left.set_ylabel("transit time (min)")
    left.set_title("transit against the drive (lodged: not drawn)")
    left.legend(fontsize=8)
    fast = min(cases)
    ratio = [times[P, math.inf] / times[P, fast] for P in drives]
    right.plot(np.array(drives) / threshold, ratio, "o-")
    right.axhline(10.0, color="C3", ls=":", label="the paper's ratio, about 10")
    right.axvline(1.0, color="k", ls=":", lw=0.8)
    right.set_xscale("log")
    right.set_yscale("log")
    right.set_xlabel("ΔP / ΔPc")
    right.set_ylabel(f"poroelastic / {_label(fast)} transit")
    right.set_title("the ratio of Fig. 9 (lodged poroelastic: not drawn)")
    right.legend(fontsize=8)
    for ax in (left, right):
        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xticks([0.7, 1.0, 2.0, 3.0, 5.0])
    return save_figure(fig, out, "drive_map")


def _fig9_figure(out: Path, runs: list[dict], drive: float) -> str:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4))
    plot_rear_positions(ax, runs, runs[0]["params"].transit_x)
    ax.set_title(f"Fig. 9 at ΔP = {drive:g} Pa")
    return save_figure(fig, out, "drive_fig9")


def _outcome(run: dict) -> str:
    if "failure" in run:
        return "failed: " + run["failure"].split(";")[0]
    t = transit_time(run)
    return number(t, 4) if np.isfinite(t) else f"lodged (> {run['params'].t_end:g})"


def _fit(quick: bool) -> tuple[blocking.Threshold, list[tuple[float, float]], dict]:
    """The paper mesh's poroelastic bisection, the passing ``(drive, passage)`` pairs within
    :data:`FIT_RANGE` of it (its own and the fit's runs) and the saddle-node fit."""
    section = blocking.poroelastic_ladder(quick)[0]
    if section.bracket is None:
        return section, [], saddle_node_fit([], [], (math.nan, math.nan))
    bisection = blocking.threshold(section.params, section.bracket.lower, section.bracket.upper, quick,
                                   rel_tol=QUICK_FIT_TOLERANCE if quick else FIT_TOLERANCE)
    if bisection.bracket is None:
        return bisection, [], saddle_node_fit([], [], (math.nan, math.nan))
    b = bisection.bracket
    offsets = QUICK_FIT_OFFSETS if quick else FIT_OFFSETS
    tried = {v for v, passed in b.tried + section.bracket.tried if passed}
    width = b.upper - b.lower
    # An offset's drive next to one the bisections ran adds a run and no information (and two drives a
    # rounding apart make a local exponent of noise): it is left out.
    drives = sorted(tried | {P for P in (rounded(b.upper + f * width) for f in offsets)
                             if min((abs(P - v) for v in tried), default=math.inf) > 0.1 * width})
    runs = run_all([replace(bisection.params, pressure_drop=P) for P in drives], quick)
    reach = (1 + (QUICK_FIT_RANGE if quick else FIT_RANGE)) * bisection.value
    pairs = [(P, transit_time(r)) for P, r in zip(drives, runs) if np.isfinite(transit_time(r)) and P <= reach]
    fit = saddle_node_fit(*np.array(pairs).T, (b.lower, b.upper)) if len(pairs) >= 4 else \
        saddle_node_fit([], [], (b.lower, b.upper))
    return bisection, pairs, fit


def _fig9_claims(runs: list[dict], checks: list[dict], corner_radius: float, t_end: float) -> str:
    """Fig. 9's order and Fig. 9 a-c's strain energy at :data:`FIG9_DRIVE`, with the gap (module doc);
    returns the paragraph that states them."""
    by_lam = {r["params"].relaxation_time: r for r in runs}
    checked = {r["params"].relaxation_time: r for r in checks}
    relaxing = [lam for lam in CASES if math.isfinite(lam)]
    times = [transit_time(by_lam[lam]) for lam in relaxing]
    spread = max((abs(transit_time(checked[lam]) / transit_time(by_lam[lam]) - 1.0) for lam in relaxing
                  if lam in checked), default=math.nan)
    poroelastic = by_lam[math.inf]
    lodged = "extra" in poroelastic and not np.isfinite(transit_time(poroelastic))
    verdict, steps = ordering_verdict(times, spread)
    if not lodged and np.isfinite(transit_time(poroelastic)):
        verdict, steps = ordering_verdict([transit_time(poroelastic)] + times, spread)
    elif not lodged or not (times[0] < t_end):
        verdict = "does not hold"
    first = f"lodged (> {t_end:g} min)" if lodged else number(transit_time(poroelastic), 4) + " min"
    measured = (f"poroelastic {first}; 17, 5, 2 min: " + ", ".join(number(t, 4) for t in times)
                + " min, each over the next " + ", ".join(f"{s:.3f}" for s in steps)
                + f", against ±{spread:.2g} (the largest change of λ_T = "
                + ", ".join(f"{lam:g}" for lam in CHECK_CASES) + f" min's on the {CHECK_MESH:g} µm mesh)")
    command = (f"pvcell run channel --set pressure_drop={FIG9_DRIVE:g} --set relaxation_time=inf|17|5|2 "
               "--set output_interval=0.1")
    claim("Fig. 9", f"transit time falls with λ_T at ΔP = {FIG9_DRIVE:g} Pa (below ΔPc, where λ_T = 2 min "
          "takes the paper's 3 min)", "ordered", measured, command, verdict)
    energy = [held_median(by_lam[lam], "max_strain_energy", corner_radius) for lam in CASES]
    energy_spread = max((abs(held_median(checked[lam], "max_strain_energy", corner_radius)
                             / held_median(by_lam[lam], "max_strain_energy", corner_radius) - 1.0)
                         for lam in relaxing if lam in checked), default=math.nan)
    verdict, steps = ordering_verdict(energy, energy_spread)
    claim("Fig. 9 a-c", f"lower strain energy for smaller λ_T at ΔP = {FIG9_DRIVE:g} Pa, read while the cell "
          "is held at the entrance", "colour fades with λ_T",
          "median over the hold of the largest W: " + ", ".join(number(e, 4) for e in energy)
          + " Pa (poroelastic, 17, 5, 2); each over the next " + ", ".join(f"{s:.3f}" for s in steps)
          + f", against ±{energy_spread:.2g} (as the transits' on the {CHECK_MESH:g} µm mesh)", command, verdict)
    gaps = [held_median(by_lam[lam], "min_gap", corner_radius) for lam in CASES]
    return (f"**Fig. 9 at ΔP = {FIG9_DRIVE:g} Pa.** The λ_T = 2 min cell takes {number(times[-1], 3)} min, the "
            f"paper's {PAPER_FAST_MIN:g}; the poroelastic cell is {first}. While each is held at the entrance "
            "(front past the corners, rear behind x = 0) the median of its largest strain energy density is "
            + ", ".join(number(e, 3) for e in energy) + " Pa and of its smallest gap to the walls "
            + ", ".join(number(g, 3) for g in gaps) + " µm (poroelastic, 17, 5, 2 min): Fig. 9's explanation, "
            "the poroelastic gap the smaller, "
            + ("holds there" if all(g > gaps[0] for g in gaps[1:]) else "does not hold there") + ".")


def _saddle_node_text(fit: dict, pairs: list[tuple[float, float]], bisection: blocking.Threshold) -> str:
    """The fit's paragraph: β against the law's 1/2, ΔPc, the local exponents and the 30-min window."""
    low, high = window(fit)
    width = high - low
    deltas = [P - fit["threshold"] for P, _ in pairs]
    law = saddle_node_fit(*np.array(pairs).T, (bisection.bracket.lower, bisection.bracket.upper), beta=0.5)
    law_width = window_width(law)
    slopes = local_exponents(*np.array(pairs).T, fit["threshold"])
    return (
        f"**The saddle-node.** The poroelastic cell's passage to the entrance's end at {fit['n']} drives from "
        f"{min(P for P, _ in pairs):.4g} to {max(P for P, _ in pairs):.4g} Pa (δ = ΔP − ΔPc from "
        f"{min(deltas):.2g} to {max(deltas):.2g} Pa) fits t = c δ^(−β) with β = {fit['beta']:.3f} ± "
        f"{fit['beta_error']:.2g} ("
        + ("the generic saddle-node's 1/2" if abs(fit["beta"] - 0.5) <= 2 * fit["beta_error"] else
           "not the generic saddle-node's 1/2: the module doc lists the readings")
        + f") and ΔPc = {fit['threshold']:.4g} ± "
        f"{fit['threshold_error']:.2g} Pa, inside the bisection's bracket "
        f"[{bisection.bracket.lower:.6g}, {bisection.bracket.upper:.6g}] Pa; the exponent between successive "
        "drives, nearest first, is " + ", ".join(f"{x:.2f}" for x in slopes) + ". By the fit, the poroelastic "
        f"transit is between {WINDOW_MIN[0]:g} and {WINDOW_MIN[1]:g} min (the paper's {PAPER_POROELASTIC_MIN:g}) "
        f"only for drives from {low:.2g} to {high:.2g} Pa above ΔPc (extrapolated from δ ≥ {min(deltas):.2g} "
        f"Pa): a window {width:.2g} Pa wide ({number(law_width, 2)} Pa with the law's β = 1/2 fitted to the same "
        f"runs), {width / fit['threshold']:.1e} of the drive. Below the window the cell lodges; above it, it "
        "passes in a minute or less.")


@section("drive", "The transit against the drive: where Fig. 9's mechanism lives", order=49)
def build(out: Path, quick: bool) -> SectionText:
    cases = QUICK_CASES if quick else CASES
    drives = sorted(QUICK_DRIVES if quick else DRIVES, reverse=True)
    points = map_points(quick)
    runs = run_all(points, quick)
    by_point = {(r["params"].pressure_drop, r["params"].relaxation_time): r for r in runs}
    times = {key: transit_time(r) for key, r in by_point.items()}
    bisection, pairs, fit = _fit(quick)
    threshold = bisection.value if np.isfinite(bisection.value) else FULL.pressure_drop
    png = _map_figure(out, drives, cases, times, threshold)
    columns = {"pressure_drop": [], "relaxation_time": [], "transit_min": [], "status": []}
    for (P, lam), r in sorted(by_point.items(), key=lambda kv: (-kv[0][0], -kv[0][1])):
        columns["pressure_drop"].append(P)
        columns["relaxation_time"].append(lam)
        columns["transit_min"].append(times[P, lam])
        columns["status"].append("failed" if "failure" in r else r["extra"]["status"])
    table = save_table(out, "drive_map", columns)
    rows = [[f"{P:g}", number(P / threshold, 3)] + [_outcome(by_point[P, lam]) for lam in cases]
            + [number(times[P, math.inf] / times[P, min(cases)], 3)] for P in drives]
    below = [P for P in drives if P < threshold]
    relaxing = [lam for lam in cases if math.isfinite(lam)]
    linear = {P: linear_in_relaxation_time(relaxing, [times[P, lam] for lam in relaxing]) for P in below}
    failed = sum("failure" in r for r in runs)
    parts = [
        f"![{png}]({png})",
        f"The models on the {points[0].mesh_size:g} µm mesh (table: [{table}]({table})), each run to the exit of "
        f"the narrow section or to t_end = {points[0].t_end:g} min: `pvcell sweep channel --grid pressure_drop="
        + ",".join(f"{P:g}" for P in drives) + " --grid relaxation_time=inf,17,5,2 --set output_interval=0.1 "
        "--out DIR`. ΔPc is the blocking-pressure section's bisection on the same mesh, "
        f"{bisection.value:.4g} ± {bisection.half_width:.2g} Pa. "
        + (f"{failed} run(s) failed." if failed else "Every run passed or lodged; none failed."),
        markdown_table(["ΔP (Pa)", "ΔP / ΔPc"] + [f"{_label(lam)} (min)" for lam in cases]
                       + [f"poroelastic / {_label(min(cases))}"], rows),
    ]
    if np.isfinite(fit["beta"]):
        parts.append(_saddle_node_text(fit, pairs, bisection))
    if any(np.isfinite(k) for _, k, _ in linear.values()):
        parts.append(
            "**Below ΔPc** only the relaxing cells pass. Their transits fit t = t₀ + k λ_T (module doc: the "
            "relaxed network is a liquid of viscosity G λ_T): "
            + "; ".join(f"at {P:g} Pa t₀ = {number(t0, 3)} min, k = {number(k, 3)}, largest residual "
                        f"{percent(res)}" for P, (t0, k, res) in linear.items()) + ".")
    if not quick:
        check_runs = run_all(check_points(quick), quick)
        fig9_runs = [by_point[FIG9_DRIVE, lam] for lam in CASES]
        fig9_png = _fig9_figure(out, fig9_runs, FIG9_DRIVE)
        parts += [f"![{fig9_png}]({fig9_png})", _fig9_claims(fig9_runs, check_runs, FULL.corner_radius,
                                                             points[0].t_end)]
        _window_claim(fit, bisection, times, [P for P, _ in pairs])
    width = window_width(fit)
    ratio_max = max((times[P, math.inf] / times[P, min(cases)] for P in drives
                     if np.isfinite(times[P, math.inf] / times[P, min(cases)])), default=math.nan)
    finding = (f"Above the poroelastic cell's blocking pressure ({number(threshold, 3)} Pa) every model passes "
               f"in about a minute or less and the poroelastic / {_label(min(cases))} ratio is at most "
               f"{number(ratio_max, 3)}; below it the poroelastic cell lodges and the relaxing cells creep "
               "through in a time that grows with λ_T"
               + (f". A poroelastic transit of 15–60 min needs a drive within a window {number(width, 2)} Pa wide "
                  "above the threshold" if np.isfinite(fit["beta"]) else "") + ".")
    return SectionText("\n\n".join(parts), finding)


def _window_claim(fit: dict, bisection: blocking.Threshold, times: dict, drives: list[float]) -> None:
    """Section 4.4's poroelastic transit of about 30 min, decided by the width of the drives that give it."""
    if not np.isfinite(fit["beta"]):
        claim("Section 4.4", "a poroelastic transit of about 30 min", "≈ 30 min", "no saddle-node fit",
              "pvcell report", UNMEASURED)
        return
    width = window_width(fit)
    verdict = "holds" if width > bisection.half_width else "holds in part"
    claim("Section 4.4", "a poroelastic transit of about 30 min, λ_T = 2 min's an order of magnitude shorter",
          "≈ 30 min and ≈ 3 min",
          f"a poroelastic transit of {WINDOW_MIN[0]:g}–{WINDOW_MIN[1]:g} min only for drives in a window "
          f"{width:.2g} Pa wide above ΔPc = {fit['threshold']:.4g} Pa (saddle-node fit, β = {fit['beta']:.2f}), "
          f"against the threshold's own ±{bisection.half_width:.2g} Pa; at {FIG9_DRIVE:g} Pa, where λ_T = 2 min "
          f"takes {number(times[FIG9_DRIVE, 2.0], 3)} min, the poroelastic cell lodges",
          "pvcell sweep channel --grid pressure_drop=" + ",".join(f"{P:g}" for P in drives)
          + " --set relaxation_time=inf --set transit_at=entrance --set t_end=20 --out DIR",
          verdict)
