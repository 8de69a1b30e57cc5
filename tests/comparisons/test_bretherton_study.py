"""The film section's fit (comparisons.studies.bretherton)."""

import numpy as np
import pytest

from comparisons.scenes.bretherton import BRETHERTON, IMMOBILE_FACTOR, film_law
from comparisons.studies.bretherton import exponent


def test_the_fit_recovers_the_law_s_exponent_and_prefactor_at_every_ca():
    ca = np.geomspace(1e-3, 0.2, 6)
    n, prefactor = exponent(ca, film_law(ca))
    # h/(b - h) is the law's own variable, so the fit is exact to round-off even where the
    # meniscus correction bends h/b (X = 0.5 at Ca = 0.2).
    assert n == pytest.approx(2 / 3, abs=1e-12)
    assert prefactor == pytest.approx(IMMOBILE_FACTOR * BRETHERTON, rel=1e-12)


def test_the_fit_sees_a_film_that_does_not_thin_with_ca():
    ca = np.geomspace(1e-3, 1e-2, 4)
    n, _ = exponent(ca, np.full(4, 0.05))  # a gap held at a fixed size, as by a contact law
    assert abs(n) < 1e-12
