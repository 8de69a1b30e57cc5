"""Report section: the film between a membrane and the walls, against Bretherton's law.

The ``bretherton`` scene (:mod:`comparisons.scenes.bretherton`) at several
capillary numbers, resolved at the film's scale, and once with the
cell scene's own discretisation; the film thickness against Ca on log-log
axes with the law for an interface that moves with the body, the fitted
exponent and prefactor, the mass balance of the film, and the convergence of
the film in the blob size ``ε`` (membrane spacing and wall spacing follow it).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from comparisons.cache import memo
from comparisons.convergence import fit_order
from comparisons.params import resolve
from comparisons.reporting import markdown_table, publish, section
from comparisons.scenes.bretherton import BRETHERTON, BrethertonParams, film_law, run_lagrangian

BASE = resolve(BrethertonParams, "lagrangian", {})
#: Capillary numbers μU/γ of the body's speed (the law's Ca_f = μU/T_front is smaller).
QUICK_DRIVES = (0.02, 0.08)
FULL_DRIVES = (0.003, 0.006, 0.012, 0.024, 0.048, 0.096)
#: The sweep's ε over the law's film: it follows the film, so its bias (the convergence table) is about
#: the same at every Ca and the fitted exponent does not see it; h_law/4 at Ca = 0.003 is 1,940 nodes,
#: whose dense Newton matrix BDF factorises at every step.
SWEEP_EPSILON_RATIO = 0.5
#: The convergence in ε, at the scene's default Ca (the cell's regime).
CONVERGENCE_DRIVE = BASE.capillary_number
QUICK_CONVERGENCE, FULL_CONVERGENCE = (1.0, 0.5), (0.5, 0.25, 0.125)


@memo
def film(p: BrethertonParams) -> dict:
    """One run's contract fields (``extra``) and its wall time."""
    return dict(run_lagrangian(p, frames=False).extra)


def _row(drive: float, r: dict, label: str = "") -> list:
    b = r["half_width"]
    return [f"{drive:g}" + (f", {label}" if label else ""), f"{r['front_tension'] / BASE.gamma:.3f}",
            f"{r['front_capillary_number']:.4g}", f"{r['film_thickness'] / b:.4g}",
            f"{r['front_film_law'] / b:.4g}", f"{r['film_thickness'] / r['front_film_law'] - 1:+.1%}",
            f"{r['neck_thickness'] / b:.4g}", f"{(r['speed'] - r['mean_flow_speed']) / r['speed']:.4g}",
            f"{r['film_flux_ratio']:.3f}", f"{r['area_drift']:.1e}", f"{r['film_steadiness']:.0e}",
            f"{r['repulsion_share']:.2f}", r["n_membrane_nodes"], f"{r['integration_wall_s']:.0f}"]


def exponent(ca: np.ndarray, h_over_b: np.ndarray) -> tuple[float, float]:
    """Least-squares ``h/(b - h) = P (3Ca)^n`` in log-log: ``(n, P)``.

    ``h/(b - h)`` is the law's own variable (the meniscus radius is ``b - h``,
    :mod:`comparisons.scenes.bretherton`), so ``n = 2/3`` and ``P = 2^(2/3) 0.643``
    hold at every Ca of the law, not only as Ca -> 0.
    """
    x = np.log(3.0 * np.asarray(ca))
    y = np.log(np.asarray(h_over_b) / (1.0 - np.asarray(h_over_b)))
    n, log_p = np.polyfit(x, y, 1)
    return float(n), float(math.exp(log_p))


#: The cell in the stepped channel, with Table 1's network and with a negligible one (moduli in Pa):
#: whether the network's elasticity, not the film's resolution, sets the cell's gap.
NEGLIGIBLE_MODULUS = 1e-3
#: The walls' spacing (and so ε, the cell's blob being the walls') halved: whether the gap follows ε.
FINE_WALL_SPACING = 0.2
#: Samples of the transit for the gap (min): 0.03 s, a tenth of a µm of the rear's travel at 30 µm/s.
GAP_OUTPUT_INTERVAL, GAP_T_END = 0.0005, 1.0


@memo
def cell_gap(p) -> dict:
    """The cell's speed and its gap to the walls while it is wholly inside the narrow section
    (``channel`` scene): the rear's speed fitted over those samples, Ca = μU/γ, and the smallest and
    the median of the trajectory's ``min_gap`` there."""
    from comparisons.scenes.channel import run_lagrangian as run_channel

    run = run_channel(p, frames=False)
    trajectory = run.extra["trajectory"]
    t = np.asarray(trajectory["t_min"]) * 60.0
    rear, front, gap = (np.asarray(trajectory[k]) for k in ("rear_x", "front_x", "min_gap"))
    inside = (rear > 0.0) & (front < p.narrow_length)
    speed = float(np.polyfit(t[inside], rear[inside], 1)[0]) if inside.sum() >= 2 else math.nan
    return {"speed": speed, "capillary_number": p.mu * speed / p.gamma, "gap_min": float(gap[inside].min()),
            "gap_median": float(np.median(gap[inside])), "samples": int(inside.sum()),
            "epsilon": p.cell_epsilon, "transit_min": run.extra["transit_time_min"]}


def _cell_gap_table(quick: bool) -> str:
    """The cell's gap with and without its network, at the paper's resolution in both report modes (two
    transits of seconds each; the quick settings' coarse mesh inverts a triangle of the soft network),
    and, in the full report, with walls twice as fine."""
    from comparisons.studies.channel import FULL

    base = replace(FULL, output_interval=GAP_OUTPUT_INTERVAL, t_end=GAP_T_END)
    cases = {"Table 1's network": base,
             f"network moduli {NEGLIGIBLE_MODULUS:g} Pa": replace(base, shear_modulus=NEGLIGIBLE_MODULUS,
                                                                  bulk_modulus=NEGLIGIBLE_MODULUS)}
    if not quick:
        cases[f"Table 1's network, walls every {FINE_WALL_SPACING:g} µm"] = replace(base,
                                                                                 wall_spacing=FINE_WALL_SPACING)
    rows = []
    for name, p in cases.items():
        g = cell_gap(p)
        law = p.narrow_width / 2.0 * float(film_law(g["capillary_number"]))
        rows.append([name, f"{g['speed']:.3g}", f"{g['capillary_number']:.3g}", f"{g['gap_min']:.3g}",
                     f"{g['gap_median']:.3g}", f"{law:.3g}", f"{g['gap_median'] / p.delta_w:.1f}",
                     f"{g['epsilon']:g}", g["samples"]])
    command = (f"pvcell run channel --set output_interval={GAP_OUTPUT_INTERVAL:g} --set t_end={GAP_T_END:g}, "
               f"with --set wall_spacing={FINE_WALL_SPACING:g}, and with --set shear_modulus={NEGLIGIBLE_MODULUS:g} "
               f"--set bulk_modulus={NEGLIGIBLE_MODULUS:g}")
    caption = (
        "The cell itself in the stepped channel (λ_T = 2 min, the closed membrane; `" + command + "`), while it "
        "is wholly inside the narrow section: the rear's fitted speed, Ca = μU/γ, and the membrane's smallest gap "
        "to a wall (its smallest and median over the samples), beside the law's film at that Ca (an upper bound: "
        "the front's tension is above γ) and the median over δ_w. With Table 1's network the gap sits within a "
        "few δ_w of the wall, and (full report) it thins with ε: the film under the network's load is set by the "
        "regularization, not resolved (a gap below ε, which smooths away the lubrication pressure that resists "
        "its drainage). With a "
        "negligible network the same discretisation holds a film of the law's order, as in the benchmark above: "
        "the network's elasticity presses the membrane onto the wall.")
    return caption + "\n\n" + markdown_table(
        ["cell", "U (µm/s)", "Ca", "gap, smallest (µm)", "gap, median (µm)", "law's film (µm)", "median / δ_w",
         "ε (µm)", "samples"], rows)


def _film_figure(ca: np.ndarray, h: np.ndarray, relative: np.ndarray, ratio: float, unresolved: dict,
                 channel: dict):
    """h/b against Ca_f with the laws, and (U - Ū)/U against h/b with the mass balances."""
    import matplotlib.pyplot as plt

    b = BASE.half_width
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    line = np.geomspace(ca.min() / 1.5, max(ca.max(), unresolved["front_capillary_number"]) * 1.5, 100)
    left.loglog(line, film_law(line, corrected=False), "k--", lw=0.8, label="2^(2/3) 0.643 (3Ca)^(2/3)")
    left.loglog(line, film_law(line), "k-", lw=0.8, label="with the meniscus b - h (X/(1+X))")
    left.loglog(line, BRETHERTON * (3 * line) ** (2 / 3), ":", color="0.5", lw=0.8,
                label="stress-free interface 0.643 (3Ca)^(2/3)")
    left.loglog(ca, h, "o", label=f"resolved, ε = {ratio:g} h_law")
    left.loglog([unresolved["front_capillary_number"]], [unresolved["film_thickness"] / b], "x", ms=9,
                label="the cell scene's, membrane=nodes (printed)")
    left.loglog([channel["front_capillary_number"]], [channel["film_thickness"] / b], "s", mfc="none", ms=8,
                label="the cell scene's default (segments+correction)")
    left.set_xlabel("Ca_f = μU/T_front")
    left.set_ylabel("h/b")
    left.legend(fontsize=7)
    grid = np.linspace(0.0, 1.1 * h.max(), 50)
    right.plot(grid, grid / 2, "k-", lw=0.8, label="h/(2b): flat film, interface moving with the body")
    right.plot(grid, grid, ":", color="0.5", lw=0.8, label="h/b: stress-free interface")
    right.plot(h, relative, "o", label="resolved")
    right.set_xlabel("h/b")
    right.set_ylabel("(U - Ū)/U")
    right.legend(fontsize=7)
    return fig


def _convergence_block(quick: bool) -> str:
    """The film over the law at ε/h_law halved in turn (membrane and wall spacing follow ε), the fitted
    order of the changes and the extrapolated ratio."""
    conv_ratios = QUICK_CONVERGENCE if quick else FULL_CONVERGENCE
    conv = [film(replace(BASE, capillary_number=CONVERGENCE_DRIVE, epsilon_ratio=e)) for e in conv_ratios]
    ratios = np.array([r["film_thickness"] / r["front_film_law"] for r in conv])
    epsilons = np.array([r["epsilon_um"] for r in conv])
    rows = [[f"{e:g}", f"{r['epsilon_um']:.3g}", r["n_membrane_nodes"], r["n_wall_points"],
             f"{r['front_capillary_number']:.4g}", f"{x:.4f}", f"{r['integration_wall_s']:.0f}"]
            for e, r, x in zip(conv_ratios, conv, ratios)]
    order_text = ""
    if len(conv) >= 3:
        differences = np.abs(np.diff(ratios))
        order = fit_order(epsilons[1:], differences)
        limit = ratios[-1] + (ratios[-1] - ratios[-2]) / (2.0 ** order - 1.0)
        order_text = (f" The film over the law's changes by {differences[0]:.2%} and then {differences[1]:.2%} as ε "
                      f"halves: order {order:.2f}, and the extrapolation h/h_law = {limit:.4f}.")
    caption = (f"The film's convergence at Ca = {CONVERGENCE_DRIVE:g} (`pvcell run bretherton --set "
               f"capillary_number={CONVERGENCE_DRIVE:g} --set epsilon_ratio=E`): ε is the membrane's "
               "and the walls' blob under the body, the node spacing half of it, the wall spacing ε." + order_text)
    return caption + "\n\n" + markdown_table(
        ["ε / h_law", "ε (µm)", "membrane nodes", "wall points", "Ca_f", "h / law at Ca_f", "wall (s)"], rows)


@section("bretherton", "The film between the membrane and the walls (Bretherton's law)", order=39)
def build(out: Path, quick: bool) -> str:
    ratio = SWEEP_EPSILON_RATIO
    drives = QUICK_DRIVES if quick else FULL_DRIVES
    runs = [film(replace(BASE, capillary_number=d, epsilon_ratio=ratio)) for d in drives]
    unresolved = film(replace(BASE, discretisation="printed"))
    channel = film(replace(BASE, discretisation="channel"))
    b = BASE.half_width
    # The law holds at the front meniscus's tension (the scene's module doc).
    ca = np.array([r["front_capillary_number"] for r in runs])
    h = np.array([r["film_thickness"] for r in runs]) / b
    relative = np.array([(r["speed"] - r["mean_flow_speed"]) / r["speed"] for r in runs])

    lowest = ca <= 10.0 * ca.min() * (1 + 1e-12)
    if np.count_nonzero(lowest) < 2:  # quick mode's two points span more than a decade
        lowest[:2] = True
    n_low, p_low = exponent(ca[lowest], h[lowest])
    n_all, p_all = exponent(ca, h)
    raw_low = float(np.polyfit(np.log(ca[lowest]), np.log(h[lowest]), 1)[0])

    columns = {"ca": [r["capillary_number"] for r in runs], "front_ca": ca.tolist(),
               "h_over_b": h.tolist(), "law_h_over_b": [r["front_film_law"] / b for r in runs],
               "neck_over_b": [r["neck_thickness"] / b for r in runs], "u_minus_ubar_over_u": relative.tolist(),
               "film_flux_ratio": [r["film_flux_ratio"] for r in runs], "area_drift": [r["area_drift"] for r in runs]}
    header = ["Ca = μU/γ", "T_front/γ", "Ca_f = μU/T_front", "h/b", "law at Ca_f", "h/law - 1",
              "neck/b", "(U-Ū)/U", "film flux / (Uh/2)", "area drift", "steadiness", "repulsion share", "nodes",
              "wall (s)"]
    rows = [_row(d, r) for d, r in zip(drives, runs)] + [
        _row(BASE.capillary_number, channel, "the cell scene's default"),
        _row(BASE.capillary_number, unresolved, "printed (nodes)")]
    command = (f"pvcell run bretherton --set capillary_number=C --set epsilon_ratio={ratio:g}; the square "
               "and the cross: --set discretisation=channel|printed")
    caption = (
        f"The membrane-only body (Table 1's γ and k, half-width b = {b:g} µm, length {BASE.length_ratio:g} × 2b) at "
        f"its steady state (`{command}`). The law is taken at the front meniscus's tension T_front (the membrane "
        "carries the films' drag, so its tension grows from the rear to the front; the scene's module doc). "
        f"Over the lowest decade of Ca_f the fit of h/(b-h) = P (3Ca)^n gives "
        f"n = {n_low:.3f} and P = {p_low:.3f} (the law: 2/3 and {2 ** (2 / 3) * BRETHERTON:.3f}); over all, "
        f"n = {n_all:.3f}, P = {p_all:.3f}; h/b itself has slope {raw_low:.3f} over the lowest decade, the "
        "meniscus correction bending it below 2/3. The cell scene's own discretisation (ε = 0.4 µm, nodes "
        "2.08 µm apart, walls every 0.4 µm) with its default closed membrane gives a film "
        f"{channel['film_thickness'] / channel['front_film_law']:.2f} times the law's at Ca_f = "
        f"{channel['front_capillary_number']:.3g}, {channel['film_thickness'] / BASE.delta_w:.0f} times δ_w; "
        f"with every force at its node (printed) it loses {unresolved['area_drift']:.0%} of its area, its membrane "
        f"goes slack (T_front = {unresolved['front_tension'] / BASE.gamma:.2f} γ) and its gap is "
        f"{unresolved['film_thickness'] / unresolved['film_law']:.1f} times the law's at μU/γ: the fluid passes "
        "between the nodes. The film's flux at the centroid over U h/2 is 1 for a flat Couette film; above 1 the film "
        "carries a forward pressure-driven flow there too: it is not flat (its neck, near the rear, is thinner "
        "than its middle, as in Bretherton's rear meniscus), which is why (U - Ū)/U falls below h/(2b).")
    fig = _film_figure(ca, h, relative, ratio, unresolved, channel)
    text = publish(out, "bretherton_film", fig, columns, caption, header, rows)
    return text + "\n\n" + _convergence_block(quick) + "\n\n" + _cell_gap_table(quick)
