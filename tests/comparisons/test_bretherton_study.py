"""The film section's fit (comparisons.studies.bretherton)."""

import numpy as np
import pytest

from comparisons.scenes.bretherton import AUSSILLOUS_QUERE, BRETHERTON, IMMOBILE_FACTOR, film_law
from comparisons.studies.bretherton import (MOVING_PREFACTOR, STRESS_FREE_PREFACTOR, Film, fit_law,
                                            separated)


def _law(ca, prefactor, coefficient, n=2 / 3):
    X = prefactor * (3.0 * ca) ** n
    return X / (1.0 + coefficient * X)


@pytest.mark.parametrize("coefficient", [1.0, 1.7, AUSSILLOUS_QUERE])
def test_the_fit_recovers_the_law_s_exponent_prefactor_and_coefficient_without_assuming_q(coefficient):
    ca = np.geomspace(2e-3, 0.1, 7)
    h = film_law(ca, coefficient=coefficient)
    error = 0.03 * h
    free = fit_law(ca, h, error)
    # An exact law: every parameter to the solver's tolerance, whatever Q (the former fit on
    # h/(b - h) assumed Q = 1 and gave n = 0.60 for Q = 2.5).
    assert free.exponent == pytest.approx(2 / 3, abs=1e-6)
    assert free.prefactor == pytest.approx(IMMOBILE_FACTOR * BRETHERTON, rel=1e-6)
    assert free.coefficient == pytest.approx(coefficient, abs=1e-5)
    held = fit_law(ca, h, error, exponent=2 / 3)
    assert held.exponent == 2 / 3 and held.exponent_error == 0.0
    assert held.agrees(MOVING_PREFACTOR) and not held.agrees(STRESS_FREE_PREFACTOR)


def test_films_of_a_stress_free_interface_select_it_and_reject_the_moving_one():
    ca = np.geomspace(2e-3, 0.1, 7)
    h = _law(ca, STRESS_FREE_PREFACTOR, 1.5) * (1 + 0.01 * np.sin(np.arange(7)))  # 1 % scatter
    held = fit_law(ca, h, 0.03 * h, exponent=2 / 3)
    assert held.agrees(STRESS_FREE_PREFACTOR) and not held.agrees(MOVING_PREFACTOR)
    assert held.distance(MOVING_PREFACTOR) > 5


def test_only_the_lower_films_can_tell_the_interface_conditions_apart():
    # At small Ca the two laws differ by the factor 2^(2/3) = 1.59, more than the band's width; at
    # Ca_f = 0.1 the moving band's lower edge (Q = 2.5) is below the stress-free law (Q = 1).
    assert separated(2e-3, 0.0) and separated(2e-3, 0.03 * float(film_law(2e-3)))
    assert not separated(0.1, 0.0)
    assert not separated(2e-3, 0.5 * float(film_law(2e-3)))  # an error as large as the gap between them


def _film(front_ca, h, error=0.0):
    return Film(0.0, {}, {"half_width": 1.0}, front_ca, h, error, h, 0.0)


def test_the_band_is_the_law_between_its_two_first_correction_coefficients():
    ca = 3e-3
    for q in (1.0, 1.7, AUSSILLOUS_QUERE):
        low, high = _film(ca, float(film_law(ca, coefficient=q))).band
        assert low - 1e-15 <= film_law(ca, coefficient=q) <= high + 1e-15
    # At Ca_f = 0.003 the band is 6 % wide (1.5 X/(1 + 2.5 X), X = 0.043): a film 10 % under the law
    # with the meniscus alone is outside it, and the extrapolation's error widens it.
    thin = 0.9 * float(film_law(ca))
    low, _ = _film(ca, thin).band
    assert thin < low
    assert _film(ca, thin, error=0.05 * thin).band[0] < thin
    assert _film(ca, float(film_law(ca))).tolerance == pytest.approx(
        1.5 * float(film_law(ca, corrected=False)) / (1 + 2.5 * float(film_law(ca, corrected=False))), rel=1e-12)


def _gap(mesh, wall, transit, median=0.4, smallest=0.2):
    return {"mesh_size": mesh, "wall_spacing": wall, "epsilon": wall, "transit_min": transit, "gap_median": median,
            "gap_min": smallest, "delta_w": 0.05}


def test_the_findings_say_whether_eq_60_acts_on_the_finer_meshes_and_how_the_paper_s_gap_follows_eps():
    from comparisons.studies.bretherton import _resolution_findings

    gaps = [_gap(2.3, 0.4, 0.033, 0.11, 0.03), _gap(2.3, 0.2, 0.032, 0.057, 0.025),
            _gap(1.2, 0.2, 0.027, 0.47, 0.2), _gap(0.8, 0.1, 0.026, 0.41, 0.04)]
    text = _resolution_findings(gaps)
    assert "median is 0.41 to 0.47 µm" in text
    assert "smallest 0.8 δ_w (Eq. 60 acts in the narrow section)" in text  # 0.04 µm against δ_w = 0.05
    assert "0.11 µm at ε = 0.4, 0.057 µm at 0.2" in text


def test_without_a_finer_mesh_the_findings_claim_nothing():
    from comparisons.studies.bretherton import _resolution_findings

    assert _resolution_findings([_gap(2.3, 0.4, 0.033, 0.1, 0.03)]) == ""


def test_every_resolution_of_the_cell_is_a_run_of_its_own():
    from comparisons.studies.bretherton import FULL_RESOLUTIONS, QUICK_RESOLUTIONS, _cell_cases

    for quick, resolutions in ((True, QUICK_RESOLUTIONS), (False, FULL_RESOLUTIONS)):
        cases = _cell_cases(quick)
        assert len(cases) == len(resolutions) + 1  # and the negligible network
        assert {(p.mesh_size, p.wall_spacing) for p in cases.values()} >= set(resolutions)


def test_the_cell_rows_share_the_converged_ladder_s_printed_runs():
    # The film section's finer rows are the converged section's λ_T = 2 min runs of the printed reading, so
    # the full report computes them once.
    from comparisons.studies import converged
    from comparisons.studies.bretherton import _cell_cases

    shared = set(converged.ladder_params(converged.AS_PRINTED_CLOSED, 2.0, quick=False))
    assert shared and shared <= set(_cell_cases(False).values())
