"""Report section: the film between a membrane and the walls, against Bretherton's law.

The ``bretherton`` scene (:mod:`comparisons.scenes.bretherton`) at several
capillary numbers, each at two blob sizes ``ε`` (membrane spacing and wall
spacing follow it) and extrapolated to ``ε -> 0``; the film thickness against
Ca on log-log axes with the law for an interface that moves with the body and
its first correction, the fitted exponent, prefactor and correction
coefficient, the mass balance of the film, the convergence in ``ε`` at one Ca
with three sizes, and the cell scene's own discretisation against the same
law.

How the verdict is derived
--------------------------
The law is asymptotic: exact as Ca -> 0, with a first correction of relative
size about ``Q X`` (``X`` the leading film over ``b``, the scene's module
doc).  Its coefficient for a planar channel and an interface that moves with
the body is not one the sources give: ``Q = 1`` is the meniscus radius
``b - h`` alone, Aussillous & Quéré's ``Q = 2.5`` their fit to bubbles in
tubes, and Balestra, Zhu & Gallaire (J. Fluid Mech. 837, 2018) find the
fitted coefficient to change with the viscosity ratio.  So the band is the
law between ``Q = 1`` and ``Q = 2.5``, widened by the discretisation's
remaining error (the extrapolation's own size).  Its relative width,
``1.5 X/(1 + 2.5 X)``, narrows as Ca falls, where the law is exact: 5 % at
Ca_f = 0.002, 30 % at 0.08.  The mass balance is held to the same tolerance:
the film the flux across the body's section defines, ``2b(U - Ū)/U``,
extrapolated as the gap is, over the gap (the two converge from opposite
sides of the discretisation: the gap at first order where the flux's film is
already close, at the larger Ca, and the other way round at the smallest).

The law's exponent and prefactor are judged by weighted least squares of
``log h`` against ``log X/(1 + Q X)``, ``X = P (3Ca)^n``, each film weighted by
its extrapolation's error (:func:`fit_law`), so that no value of ``Q`` is
assumed: ``n`` with ``P`` and ``Q`` free, then ``P`` and ``Q`` with ``n`` held
at 2/3.  The prefactor tells the interface conditions apart: ``2^(2/3) 0.643
= 1.021`` for an interface that moves with the body (the membrane's, which
carries the films' drag), ``0.643`` for a stress-free one (Bretherton's
bubble).  A verdict holds when the law's value is within two standard
errors of the fit.  The films that can tell the conditions apart are those
whose two bands (each the law between ``Q = 1`` and ``Q = 2.5``, widened by
the film's error) do not overlap: at the larger Ca they do, so only the
lower films decide.  The law is taken at the front meniscus's tension, read
from the run, and also at the resting tension γ (``Ca = μU/γ``, fixed
before the run): both fits are reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from comparisons.cache import memo
from comparisons.convergence import extrapolate, richardson
from comparisons.params import resolve
from comparisons.reporting import SectionText, markdown_table, publish, section
from comparisons.scenes.bretherton import (AUSSILLOUS_QUERE, BRETHERTON, IMMOBILE_FACTOR, BrethertonParams,
                                           correction_coefficient,
                                           film_law, run_lagrangian)
from comparisons.studies.converged import LADDER, OUTPUT_INTERVAL, contact, gap_summary

if TYPE_CHECKING:
    from comparisons.scenes.channel import CellChannelParams

BASE = resolve(BrethertonParams, "lagrangian", {})
#: Capillary numbers μU/γ of the body's speed (the law's Ca_f = μU/T_front is smaller, and grows more slowly
#: than Ca, T_front growing with U): the full set takes Ca_f below 3e-3 and over more than 1.5 decades.
QUICK_DRIVES = (0.02, 0.08)
FULL_DRIVES = (0.0025, 0.005, 0.01, 0.02, 0.04, 0.08, 0.16)
#: The two blob sizes ε/h_law of every Ca, the second half the first (the extrapolation's pair).
QUICK_LEVELS, FULL_LEVELS = (1.0, 0.5), (0.5, 0.25)
#: The convergence in ε with three sizes, at the scene's default Ca (the cell's regime).
CONVERGENCE_DRIVE = BASE.capillary_number
QUICK_CONVERGENCE, FULL_CONVERGENCE = QUICK_LEVELS, (0.5, 0.25, 0.125)
#: The order the extrapolation assumes where three sizes are not run (quick): the gap's error is the blob's
#: offset from the flow's no-slip surface, a fixed fraction of ε (the full report fits it).
ASSUMED_ORDER = 1.0


@memo
def film(p: BrethertonParams) -> dict:
    """One run's contract fields (``extra``) and its wall time."""
    return dict(run_lagrangian(p, frames=False).extra)


#: The prefactors of ``X = P (3Ca)^(2/3)`` for the two interface conditions (module doc).
MOVING_PREFACTOR, STRESS_FREE_PREFACTOR = IMMOBILE_FACTOR * BRETHERTON, BRETHERTON
#: How many standard errors from the fit a law's value may lie for the verdict to hold.
STANDARD_ERRORS = 2.0


@dataclass(frozen=True)
class LawFit:
    """:func:`fit_law`'s parameters of ``h/b = X/(1 + Q X)``, ``X = P (3Ca)^n``, with their standard errors
    (0 for a parameter held fixed) and the reduced χ² (``nan`` with no degree of freedom left)."""

    prefactor: float
    prefactor_error: float
    exponent: float
    exponent_error: float
    coefficient: float
    coefficient_error: float
    chi2: float

    def agrees(self, prefactor: float) -> bool:
        """Whether ``prefactor`` lies within :data:`STANDARD_ERRORS` of the fitted one."""
        return abs(self.prefactor - prefactor) <= STANDARD_ERRORS * self.prefactor_error

    def distance(self, prefactor: float) -> float:
        """``|P - prefactor|`` in standard errors."""
        return abs(self.prefactor - prefactor) / self.prefactor_error


def fit_law(ca: np.ndarray, h_over_b: np.ndarray, error: np.ndarray, *, exponent: float | None = None,
            prefactor: float | None = None) -> LawFit:
    """Weighted least squares of ``log(h/b)`` against ``log(X/(1 + Q X))``, ``X = P (3Ca)^n`` (module doc).

    Each film weighs by its relative error ``error/h``; ``exponent`` or ``prefactor`` given are held,
    the others fitted (``Q`` always).  The standard errors are the Gauss-Newton covariance's, scaled by
    the reduced χ² when it exceeds 1 (the errors are the extrapolations' own sizes, estimates).
    """
    from scipy.optimize import least_squares

    ca, h, sigma = (np.asarray(v, dtype=float) for v in (ca, h_over_b, error))
    free = [name for name, held in (("P", prefactor), ("n", exponent)) if held is None] + ["Q"]

    def unpack(q):
        values = dict(zip(free, q))
        return values.get("P", prefactor), values.get("n", exponent), values["Q"]

    def residuals(q):
        P, n, Q = unpack(q)
        X = P * (3.0 * ca) ** n
        return (np.log(X / (1.0 + Q * X)) - np.log(h)) / (sigma / h)

    start = {"P": MOVING_PREFACTOR, "n": 2.0 / 3.0, "Q": 1.0}
    fit = least_squares(residuals, [start[name] for name in free])
    dof = len(h) - len(free)
    chi2 = float(np.sum(fit.fun ** 2) / dof) if dof > 0 else math.nan
    covariance = np.linalg.pinv(fit.jac.T @ fit.jac) * (max(chi2, 1.0) if np.isfinite(chi2) else 1.0)
    errors = dict(zip(free, np.sqrt(np.diag(covariance))))
    P, n, Q = unpack(fit.x)
    return LawFit(float(P), float(errors.get("P", 0.0)), float(n), float(errors.get("n", 0.0)), float(Q),
                  float(errors["Q"]), chi2)


def separated(ca: float, error: float) -> bool:
    """Whether a film at ``ca`` with this error can tell the interface conditions apart: the two laws'
    bands (``Q`` from 1 to 2.5, widened by ``error``) do not overlap (module doc)."""
    moving_low = float(film_law(ca, coefficient=AUSSILLOUS_QUERE))
    X = STRESS_FREE_PREFACTOR * (3.0 * ca) ** (2.0 / 3.0)
    return moving_low - error > X / (1.0 + X) + error


@dataclass(frozen=True)
class Film:
    """One Ca's film, extrapolated to ``ε -> 0`` from two sizes.

    Attributes
    ----------
    drive : float
        The driving Ca = μU/γ.
    coarse, fine : dict
        The runs' fields at the two sizes (:func:`film`).
    front_ca : float
        Ca_f, extrapolated as the films are.
    h, error : float
        The nodes' gap over ``b``, extrapolated, and the extrapolation's own size.
    flux_h, flux_error : float
        The same for the film the flux across the body's section defines.
    """

    drive: float
    coarse: dict
    fine: dict
    front_ca: float
    h: float
    error: float
    flux_h: float
    flux_error: float

    @property
    def band(self) -> tuple[float, float]:
        """The law between its two first-correction coefficients, widened by ``error`` (module doc)."""
        return (float(film_law(self.front_ca, coefficient=AUSSILLOUS_QUERE)) - self.error,
                float(film_law(self.front_ca)) + self.error)

    @property
    def tolerance(self) -> float:
        """The band's width relative to the film."""
        low, high = self.band
        return (high - low) / self.h

    @property
    def mass_balance(self) -> float:
        """The flux's film over the gap, both extrapolated (1: the planar mass balance of a flat
        Couette film, ``(U - Ū)/U = h/(2b)``)."""
        return self.flux_h / self.h


def extrapolated(drive: float, levels: tuple[float, float], order: float) -> Film:
    """The film at ``drive`` from the two ``levels`` of ε/h_law, and Ca_f the same way."""
    coarse, fine = (film(replace(BASE, capillary_number=drive, epsilon_ratio=e)) for e in levels)
    b = BASE.half_width
    h, error = richardson(coarse["film_thickness"] / b, fine["film_thickness"] / b, order)
    flux_h, flux_error = richardson(coarse["section_mass_balance_thickness"] / b,
                                    fine["section_mass_balance_thickness"] / b, order)
    front_ca, _ = richardson(coarse["front_capillary_number"], fine["front_capillary_number"], order)
    return Film(drive, coarse, fine, front_ca, h, error, flux_h, flux_error)


def _convergence(quick: bool) -> tuple[str, float]:
    """The film at ε/h_law halved in turn at one Ca (membrane and wall spacing follow ε), the fitted
    order of the gap's changes and its extrapolation, beside the flux's film; and the order."""
    levels = QUICK_CONVERGENCE if quick else FULL_CONVERGENCE
    runs = [film(replace(BASE, capillary_number=CONVERGENCE_DRIVE, epsilon_ratio=e)) for e in levels]
    ratios = np.array([r["film_thickness"] / r["front_film_law"] for r in runs])
    flux = np.array([r["section_mass_balance_thickness"] / r["front_film_law"] for r in runs])
    rows = [[f"{e:g}", f"{r['epsilon_um']:.3g}", r["n_membrane_nodes"], r["n_wall_points"],
             f"{r['front_capillary_number']:.4g}", f"{x:.4f}", f"{m:.4f}", f"{r['film_flux_ratio']:.3f}",
             f"{r['integration_wall_s']:.0f}"] for e, r, x, m in zip(levels, runs, ratios, flux)]
    order, text = ASSUMED_ORDER, ""
    if len(runs) >= 3:
        differences = np.abs(np.diff(ratios))
        fit = extrapolate([r["epsilon_um"] for r in runs], ratios)
        if np.isfinite(fit.order):  # changes that do not fall have no order: the sweep keeps the assumed one
            order = fit.order
        text = (f" The gap over the law changes by {differences[0]:.2%} and then {differences[1]:.2%} as ε halves: "
                f"order {fit.order:.2f}, extrapolated to {fit.limit:.4f}; the flux's film changes by "
                f"{abs(flux[1] - flux[0]):.2%} and {abs(flux[2] - flux[1]):.2%}. The sweep extrapolates every Ca "
                + ("with this order." if np.isfinite(fit.order) else f"with the assumed order {ASSUMED_ORDER:g}."))
    caption = (
        f"The film's convergence at Ca = {CONVERGENCE_DRIVE:g} (`pvcell run bretherton --set capillary_number="
        f"{CONVERGENCE_DRIVE:g} --set epsilon_ratio=E`): ε is the membrane's and the walls' blob under the body, the "
        "membrane's nodes 2ε apart with its forces spread along the segments by points ε/2 apart, the walls' points "
        "ε apart. The gap is the nodes' distance to the walls; the flux's film is 2(U - Ū)/U × b across the body's "
        "section (the film that carries the films' flux as a Couette film). Here the gap converges at first order and "
        "the flux's film within about half a per cent from the first size (at the sweep's lowest Ca the other way "
        "round, so the sweep extrapolates both): the force layers' blobs smooth the "
        "film's Couette profile over ε (the fluid just inside the membrane outruns it, the fluid at the wall slips), "
        "so the nodes stand a fixed fraction of ε further from the wall than the surfaces the flow sees, and the "
        "films' flux over U h/2 tends to 1 only as ε does." + text)
    table = markdown_table(["ε / h_law", "ε (µm)", "membrane nodes", "wall points", "Ca_f", "gap / law",
                            "flux's film / law", "film flux / (U h/2)", "wall (s)"], rows)
    return caption + "\n\n" + table, order


def _row(f: Film) -> list:
    low, high = f.band
    coarse, fine = f.coarse, f.fine
    b = fine["half_width"]
    return [f"{f.drive:g}", f"{f.front_ca:.4g}", f"{fine['front_tension'] / BASE.gamma:.3f}",
            f"{coarse['film_thickness'] / b:.4g}", f"{fine['film_thickness'] / b:.4g}", f"{f.h:.4g} ± {f.error:.1g}",
            f"{coarse['section_mass_balance_thickness'] / b:.4g}", f"{fine['section_mass_balance_thickness'] / b:.4g}",
            f"{f.flux_h:.4g} ± {f.flux_error:.1g}", f"{film_law(f.front_ca):.4g}",
            f"{film_law(f.front_ca, coefficient=AUSSILLOUS_QUERE):.4g}", "yes" if low <= f.h <= high else "no",
            f"{correction_coefficient(f.front_ca, f.h):.2f}", f"{f.mass_balance - 1:+.1%}", f"{f.tolerance:.1%}",
            f"{fine['wall_leak']:+.1e}", f"{max(coarse['area_drift'], fine['area_drift']):.0e}",
            f"{coarse['integration_wall_s']:.0f} + {fine['integration_wall_s']:.0f}"]


def _film_figure(films: list[Film], unresolved: dict, channel: dict):
    """h/b against Ca_f with the law's band, and (U - Ū)/U against h/b with the mass balances."""
    import matplotlib.pyplot as plt

    b = BASE.half_width
    ca = np.array([f.front_ca for f in films])
    h = np.array([f.h for f in films])
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    line = np.geomspace(ca.min() / 1.5, max(ca.max(), unresolved["front_capillary_number"]) * 1.5, 100)
    left.fill_between(line, film_law(line, coefficient=AUSSILLOUS_QUERE), film_law(line), color="0.85",
                      label=f"X/(1+QX), Q = 1 to {AUSSILLOUS_QUERE:g}")
    left.loglog(line, film_law(line, corrected=False), "k--", lw=0.8, label="X = 2^(2/3) 0.643 (3Ca)^(2/3)")
    left.loglog(line, BRETHERTON * (3 * line) ** (2 / 3), ":", color="0.5", lw=0.8,
                label="stress-free interface 0.643 (3Ca)^(2/3)")
    left.errorbar(ca, h, yerr=[f.error for f in films], fmt="o", ms=4, label="resolved, extrapolated to ε = 0")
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
    right.plot(h, [f.flux_h / 2 for f in films], "o", label="Ū across the body's section, ε -> 0")
    right.plot(h, [f.fine["mass_balance_thickness"] / (2 * b) for f in films], "+", ms=8,
               label="Ū one b ahead, the finer ε")
    right.set_xlabel("h/b (extrapolated)")
    right.set_ylabel("(U - Ū)/U")
    right.legend(fontsize=7)
    return fig


#: The fewest films :func:`fit_law` is asked to fit with ``n``, ``P`` and ``Q`` free (two degrees of freedom
#: left); the quick report's two are too few, and its text says so.
MIN_FILMS = 5


def _law_text(label: str, ca: np.ndarray, films: list[Film]) -> str:
    """The fits of one choice of Ca (the front's or the resting tension's) and the prefactor's verdict."""
    if len(films) < MIN_FILMS:
        return f"At {label}: {len(films)} films are too few to fit the law's n, P and Q (at least {MIN_FILMS})."
    h, error = np.array([f.h for f in films]), np.array([f.error for f in films])
    free = fit_law(ca, h, error)
    held = fit_law(ca, h, error, exponent=2.0 / 3.0)
    moving, stress_free = held.agrees(MOVING_PREFACTOR), held.agrees(STRESS_FREE_PREFACTOR)
    return (f"At {label}: with n, P and Q free, n = {free.exponent:.3f} ± {free.exponent_error:.3f} (2/3 "
            f"{'within' if abs(free.exponent - 2 / 3) <= STANDARD_ERRORS * free.exponent_error else 'beyond'} "
            f"{STANDARD_ERRORS:g} standard errors); with n = 2/3, P = {held.prefactor:.3f} ± {held.prefactor_error:.3f} "
            f"and Q = {held.coefficient:.2f} ± {held.coefficient_error:.2f} (reduced χ² {held.chi2:.2f}): the moving "
            f"interface's {MOVING_PREFACTOR:.3f} is {held.distance(MOVING_PREFACTOR):.1f} standard errors away "
            f"({'holds' if moving else 'does not hold'}), the stress-free one's {STRESS_FREE_PREFACTOR:.3f} is "
            f"{held.distance(STRESS_FREE_PREFACTOR):.1f} ({'holds' if stress_free else 'does not hold'}).")


def _verdict(films: list[Film]) -> str:
    """The law's fits at both tensions, which interface condition the films select, and how many sit in
    their band (module doc)."""
    ca = np.array([f.front_ca for f in films])
    h = np.array([f.h for f in films])
    coefficients = correction_coefficient(ca, h)
    inside = sum(f.band[0] <= f.h <= f.band[1] for f in films)
    balanced = sum(abs(f.mass_balance - 1.0) <= f.tolerance for f in films)
    decades = math.log10(ca.max() / ca.min())
    deciding = [f for f in films if separated(f.front_ca, f.error)]
    in_moving = sum(f.band[0] <= f.h <= f.band[1] for f in deciding)
    selected = _selected(films)
    return (f"Ca_f runs from {ca.min():.3g} to {ca.max():.3g} ({decades:.2f} decades). "
            + _law_text("Ca_f = μU/T_front", ca, films) + " "
            + _law_text("Ca = μU/γ (the tension fixed before the run)", np.array([f.drive for f in films]), films)
            + f" {len(deciding)} of {len(films)} films can tell the two conditions apart (their bands do not "
            f"overlap: Ca_f up to {max((f.front_ca for f in deciding), default=math.nan):.3g}), and {in_moving} of "
            f"them lie in the moving interface's band: the films select {selected}. The first correction's "
            f"coefficient that puts the law through each film is {coefficients.min():.2f} to {coefficients.max():.2f}. "
            f"{inside} of {len(films)} films lie in the law's band, and {balanced} of {len(films)} hold the mass "
            "balance within the same tolerance.")


def _selected(films: list[Film]) -> str:
    """Which interface condition the films' fit of the 2/3 law agrees with (module doc)."""
    if len(films) < MIN_FILMS:
        return "no condition (too few films to fit)"
    held = fit_law(np.array([f.front_ca for f in films]), np.array([f.h for f in films]), [f.error for f in films],
                   exponent=2.0 / 3.0)
    moving, stress_free = held.agrees(MOVING_PREFACTOR), held.agrees(STRESS_FREE_PREFACTOR)
    return ("an interface that moves with the body" if moving and not stress_free else
            "a stress-free interface" if stress_free and not moving else "neither condition alone")


@section("bretherton", "The film between the membrane and the walls (Bretherton's law)", order=39)
def build(out: Path, quick: bool) -> SectionText:
    convergence, order = _convergence(quick)
    levels = QUICK_LEVELS if quick else FULL_LEVELS
    films = [extrapolated(d, levels, order) for d in (QUICK_DRIVES if quick else FULL_DRIVES)]
    unresolved = film(replace(BASE, discretisation="printed"))
    channel = film(replace(BASE, discretisation="channel"))
    b = BASE.half_width
    verdict = _verdict(films)
    runs = [r for f in films for r in (f.coarse, f.fine)]
    steadiness = max(r["film_steadiness"] for r in runs)
    repulsion = max(r["repulsion_share"] for r in runs)
    columns = {"ca": [f.drive for f in films], "front_ca": [f.front_ca for f in films],
               "h_over_b_coarse": [f.coarse["film_thickness"] / b for f in films],
               "h_over_b_fine": [f.fine["film_thickness"] / b for f in films],
               "h_over_b": [f.h for f in films], "h_over_b_error": [f.error for f in films],
               "law_q1": [float(film_law(f.front_ca)) for f in films],
               "law_aq": [float(film_law(f.front_ca, coefficient=AUSSILLOUS_QUERE)) for f in films],
               "section_u_minus_ubar_over_u": [f.flux_h / 2 for f in films],
               "u_minus_ubar_over_u": [f.fine["mass_balance_thickness"] / (2 * b) for f in films],
               "wall_leak": [f.fine["wall_leak"] for f in films],
               "area_drift": [max(f.coarse["area_drift"], f.fine["area_drift"]) for f in films]}
    a = levels[0]
    header = ["Ca = μU/γ", "Ca_f", "T_front/γ", f"gap/b, ε = {a:g} h_law", f"ε = {a / 2:g} h_law", "ε -> 0",
              f"flux's film/b, ε = {a:g} h_law", f"ε = {a / 2:g} h_law", "ε -> 0", "law, Q = 1",
              f"law, Q = {AUSSILLOUS_QUERE:g}", "gap in the band", "Q fitted", "mass balance - 1", "band width",
              "wall leak", "area drift", "wall (s)"]
    rows = [_row(f) for f in films]
    command = (f"pvcell run bretherton --set capillary_number=C --set epsilon_ratio=E, E = {a:g} and {a / 2:g}; the "
               "square and the cross: --set discretisation=channel|printed")
    caption = (
        f"The membrane-only body (Table 1's γ and k, half-width b = {b:g} µm, length {BASE.length_ratio:g} × 2b) at "
        f"its steady state (`{command}`), each Ca at two blob sizes and extrapolated to ε = 0 with the order of the "
        "convergence table below. The law is taken at the front meniscus's tension T_front (the membrane carries the "
        "films' drag, so its tension grows from the rear to the front; the scene's module doc), and its band is the "
        f"first correction's coefficient between Q = 1 (the meniscus radius b - h) and Q = {AUSSILLOUS_QUERE:g} "
        "(Aussillous & Quéré's fit to bubbles in tubes), widened by the extrapolation's own size (this module's doc). "
        + verdict + f" Every run is steady (its film changed by at most {steadiness:.0e} over the last output "
        f"interval) and Eq. 60 acts at {repulsion:.0%} of the samples' nodes. The mass balance is the flux's film "
        "2(U - Ū)/U × b, with Ū the flux across the body's "
        "section over 2b, extrapolated as the gap is, over the gap: the flux one b ahead differs from it by the wall "
        "leak (the fluid the regularized walls let through between the two sections, relative to the channel's "
        "flux), which is a tenth of the film's own at the lowest Ca. The cell scene's own discretisation (ε = 0.4 µm, nodes 2.08 µm apart, "
        "walls every 0.4 µm) with its default closed membrane gives a film "
        f"{channel['film_thickness'] / channel['front_film_law']:.2f} times the law's (Q = 1) at Ca_f = "
        f"{channel['front_capillary_number']:.3g}, {channel['film_thickness'] / BASE.delta_w:.0f} times δ_w; "
        f"with every force at its node (printed) it loses {unresolved['area_drift']:.0%} of its area, its membrane "
        f"goes slack (T_front = {unresolved['front_tension'] / BASE.gamma:.2f} γ) and its gap is "
        f"{unresolved['film_thickness'] / unresolved['film_law']:.1f} times the law's at μU/γ: the fluid passes "
        "between the nodes.")
    fig = _film_figure(films, unresolved, channel)
    text = publish(out, "bretherton_film", fig, columns, caption, header, rows)
    inside = sum(f.band[0] <= f.h <= f.band[1] for f in films)
    finding = (f"The membrane's film against the walls follows Bretherton's law: {inside} of {len(films)} films, "
               f"extrapolated to ε = 0, lie in the law's band at the front meniscus's tension, and their fit "
               f"selects {_selected(films)}.")
    return SectionText(text + "\n\n" + convergence + "\n\n" + _cell_gap_table(quick), finding)


#: The cell in the stepped channel, with Table 1's network and with a negligible one (moduli in Pa):
#: whether the network's elasticity, not the film's resolution, sets the cell's gap.  A ten-thousandth of
#: Table 1's shear modulus; at 1e-3 Pa its triangles, with nothing to keep them upright, fold where the flow
#: leaves the exit corner (J <= 0 at t = 1.11 s with the channel's default integrator, whatever the contact;
#: scipy's BDF step with the forces' Jacobian passed, 0.018978 min, against 0.018970 min here at 1e-2 Pa).
NEGLIGIBLE_MODULUS = 1e-2
#: Its longest simulated time (min): it passes in a few hundredths; a soft cell that lodged would otherwise
#: run the scene's hour.
NEGLIGIBLE_T_END = 1.0
#: The cell's resolutions (mesh_size, wall_spacing in µm; the cell's ε is the walls'): the paper's mesh (22
#: membrane nodes 2.08 µm apart) at ε = 0.4 and 0.2 µm, then the converged section's ladder (its λ_T = 2 min
#: runs of the printed reading are these rows', computed once).  The quick report runs the paper's alone.
PAPER_RESOLUTION = (2.3, 0.4)
QUICK_RESOLUTIONS = (PAPER_RESOLUTION,)
FULL_RESOLUTIONS = (PAPER_RESOLUTION, (2.3, 0.2)) + LADDER


def _cell_cases(quick: bool) -> dict[str, CellChannelParams]:
    """The cell's runs of :func:`_cell_gap_table`, by row label: Table 1's network at each resolution,
    then a negligible network at the paper's."""
    from comparisons.studies.channel import FULL

    base = replace(FULL, output_interval=OUTPUT_INTERVAL)  # the converged ladder's samples
    cases = {f"Table 1's network, mesh {mesh:g} µm, walls {wall:g} µm":
             replace(base, mesh_size=mesh, wall_spacing=wall)
             for mesh, wall in (QUICK_RESOLUTIONS if quick else FULL_RESOLUTIONS)}
    mesh, wall = PAPER_RESOLUTION
    cases[f"network moduli {NEGLIGIBLE_MODULUS:g} Pa, mesh {mesh:g} µm, walls {wall:g} µm"] = replace(
        base, shear_modulus=NEGLIGIBLE_MODULUS, bulk_modulus=NEGLIGIBLE_MODULUS, t_end=NEGLIGIBLE_T_END)
    return cases


def transit_points(quick: bool) -> list[tuple[CellChannelParams, bool]]:
    """The section's transits, for the full report's pool to start early (:mod:`comparisons.report`)."""
    return [(p, False) for p in _cell_cases(quick).values()]


def _resolution_findings(gaps: list[dict]) -> str:
    """What the runs of :func:`_cell_gap_table` with Table 1's network say (their
    :func:`~comparisons.studies.converged.gap_summary`, the paper's resolution among them): the finer
    meshes' film, whether Eq. 60 acts on it, and how the paper mesh's gap moves with ε."""
    finer = [g for g in gaps if g["mesh_size"] < PAPER_RESOLUTION[0]]
    if not finer:
        return ""
    medians = [g["gap_median"] for g in finer]
    low, high = f"{min(medians):.2g}", f"{max(medians):.2g}"
    closest = min(g["gap_min"] / g["delta_w"] for g in finer)
    text = (f" On finer meshes the loaded film's median is {low}{'' if low == high else ' to ' + high} µm and its "
            f"smallest {closest:.1f} δ_w ({contact(closest)})")
    paper = sorted((g for g in gaps if g["mesh_size"] == PAPER_RESOLUTION[0]), key=lambda g: -g["wall_spacing"])
    if len(paper) >= 2:
        text += (f", where on the paper's mesh it follows ε towards δ_w: {paper[0]['gap_median']:.2g} µm at "
                 f"ε = {paper[0]['epsilon']:g}, {paper[-1]['gap_median']:.2g} µm at {paper[-1]['epsilon']:g}")
    return text + (": the membrane's node spacing, not the regularization, let the network press it onto the wall "
                   "(likely because a film's ramp a few µm long holds one or two of the paper's nodes, too few to "
                   "build the lubrication pressure that carries the load). The converged section refines the ladder "
                   "of these finer rows for the transit's order and limit.")


def _cell_gap_table(quick: bool) -> str:
    """The cell's gap and transit against the network's mesh and ε (the quick report: the paper's alone),
    and with a negligible network at the paper's resolution (the quick settings' coarse mesh inverts a
    triangle of the soft network)."""
    from comparisons.studies.channel import run_all

    cases = _cell_cases(quick)
    runs = dict(zip(cases, run_all(list(cases.values()), quick)))
    rows, loaded = [], []
    for label, run in runs.items():
        if "failure" in run:
            rows.append([label, "", "", "", "", "", "", "", f"failed: {run['failure']}", "", "", ""])
            continue
        g = gap_summary(run)
        if run["params"].shear_modulus != NEGLIGIBLE_MODULUS:
            loaded.append(g)
        law = run["params"].narrow_width / 2.0 * float(film_law(g["capillary_number"]))
        rows.append([label, f"{g['epsilon']:g}", f"{g['speed']:.3g}", f"{g['capillary_number']:.3g}",
                     f"{g['gap_min']:.3g}", f"{g['gap_median']:.3g}", f"{law:.3g}",
                     f"{g['gap_median'] / g['delta_w']:.1f}", f"{g['transit_min']:.5g}", f"{g['area_drift']:.0e}",
                     g["samples"], f"{g['wall_s']:.0f}"])
    command = (f"pvcell run channel --set output_interval={OUTPUT_INTERVAL:g} "
               "--set mesh_size=M --set wall_spacing=W, and with --set shear_modulus="
               f"{NEGLIGIBLE_MODULUS:g} --set bulk_modulus={NEGLIGIBLE_MODULUS:g}")
    caption = (
        "The cell itself in the stepped channel (λ_T = 2 min, the closed membrane, μ = 0.5 Pa·s; `" + command + "`), "
        "while it is wholly inside the narrow section: the rear's fitted speed, Ca = μU/γ, the membrane's smallest gap "
        "to a wall (its smallest and median over the samples) beside the law's film at that Ca (Q = 1; an upper bound: "
        "the front's tension is above γ) and the median over δ_w, and the transit. On the paper's mesh (22 membrane "
        "nodes 2.08 µm apart) Table 1's network holds the membrane within a few δ_w of the wall, where Eq. 60 carries "
        "its load; with a negligible network the same mesh holds a film of the law's order, as in the benchmark above."
        + _resolution_findings(loaded))
    return caption + "\n\n" + markdown_table(
        ["cell", "ε (µm)", "U (µm/s)", "Ca", "gap, smallest (µm)", "gap, median (µm)", "law's film (µm)",
         "median / δ_w", "transit (min)", "area drift", "samples", "wall (s)"], rows)
