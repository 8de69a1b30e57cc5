"""The film benchmark (comparisons.scenes.bretherton) against Bretherton's law."""

import numpy as np
import pytest

from comparisons.params import resolve
from comparisons.scenes.bretherton import BrethertonParams, film_law, run_lagrangian


def test_the_law_is_bretherton_s_for_an_interface_that_moves_with_the_body():
    ca = np.array([1e-4, 1e-3, 1e-2])
    pure = film_law(ca, corrected=False)
    # 0.643 (3Ca)^(2/3) thickened by 2^(2/3); the meniscus correction X/(1+X) vanishes as Ca -> 0.
    np.testing.assert_allclose(pure, 2 ** (2 / 3) * 0.643 * (3 * ca) ** (2 / 3), rtol=1e-15)
    np.testing.assert_allclose(film_law(ca), pure / (1 + pure), rtol=1e-15)
    assert film_law(1e-8) / film_law(1e-8, corrected=False) > 1 - 1e-4


@pytest.fixture(scope="module")
def resolved():
    return run_lagrangian(resolve(BrethertonParams, "lagrangian", {}), frames=False)


def test_a_resolved_film_is_steady_closed_and_within_the_band_of_bretherton_s_law(resolved):
    extra = resolved.extra
    # Steady: the film changed by less than 0.1 % over the last output interval (a decaying
    # transient: 2 % three intervals before the end).
    assert extra["film_steadiness"] < 1e-3
    assert extra["area_drift"] < 1e-3  # the resolved membrane holds its area (Section 4.1)
    assert extra["repulsion_share"] == 0.0  # the film is ten δ_w thick: Eq. 60 never acts
    ca = extra["capillary_number"]
    assert ca == pytest.approx(0.02, rel=1e-9)  # driven at its speed: the pressure drop is solved for
    # The law at the front meniscus's tension (module doc).  The band: the law is asymptotic in
    # Ca, and its first correction (the meniscus radius b - h, module doc) is X = 15 % here; the
    # terms it leaves out are taken as large as that correction again, and the discretisation at
    # ε = h_law/4 adds what it moves by when ε is halved (a few per cent, the report's
    # convergence).  15 % in all, and the film must thin with Ca as the law does (below).
    assert extra["film_thickness"] == pytest.approx(extra["front_film_law"], rel=0.15)
    assert extra["front_tension"] > extra["rear_tension"]  # the films' drag, carried by the tension


def test_the_printed_nodes_only_discretisation_lands_outside_the_band():
    p = resolve(BrethertonParams, "lagrangian", {"discretisation": "printed"})
    extra = run_lagrangian(p, frames=False).extra
    # Nodes 2 µm apart with ε = 0.4 µm: the fluid passes between them, the body loses most of its
    # area, its membrane goes slack (the front's tension falls far below γ, so the law at the
    # front's Ca measures nothing) and its gap is far outside the band of the law at μU/γ.
    assert extra["area_drift"] > 0.1
    assert extra["front_tension"] < 0.5 * resolve(BrethertonParams, "lagrangian", {}).gamma
    assert abs(extra["film_thickness"] / extra["film_law"] - 1.0) > 0.15


def test_the_resolved_film_thins_with_ca_as_the_law_does(resolved):
    faster = run_lagrangian(resolve(BrethertonParams, "lagrangian", {"capillary_number": 0.06}),
                            frames=False).extra
    slow = resolved.extra
    assert faster["front_capillary_number"] > 2 * slow["front_capillary_number"]
    # The same band as above on the ratio of two films (each within it, so their ratio is within
    # about twice it at worst; measured within a few per cent): a gap held at a fixed size by a
    # contact law, or a film set by ε, does not thin with Ca.
    measured = faster["film_thickness"] / slow["film_thickness"]
    law = faster["front_film_law"] / slow["front_film_law"]
    assert measured == pytest.approx(law, rel=0.15)


def test_the_cell_scene_s_closed_membrane_holds_the_film_of_a_membrane_only_body():
    """The channel scene's default discretisation (ε = 0.4 µm, segments+correction) against the law."""
    extra = run_lagrangian(resolve(BrethertonParams, "lagrangian", {"discretisation": "channel"}),
                           frames=False).extra
    # The band of the resolved film above: at Ca_f ≈ 0.017 the film is twice ε and sixteen δ_w,
    # which that discretisation resolves; the cell's thin gap in the channel is not this film's.
    assert extra["film_thickness"] == pytest.approx(extra["front_film_law"], rel=0.15)
    assert extra["area_drift"] < 1e-3 and extra["repulsion_share"] == 0.0
