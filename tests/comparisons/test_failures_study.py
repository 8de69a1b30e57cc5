"""The report's failure section: limits found by running past them."""

import math
from dataclasses import replace

from comparisons.studies import failures


def test_inversion_threshold_brackets_the_boundary_speed_that_inverts_a_triangle():
    p = replace(failures.INVERSION_BASE, relaxation_time=2.0)
    found = failures.inversion_threshold(p, 1.0, 1000.0, 0.05)
    assert found["u0_fail"] / found["u0_ok"] - 1 <= 0.05
    assert failures.expansion_outcome(replace(p, u0=found["u0_ok"]))[0] == "ok"
    assert found["message"].startswith("inverted triangle at t = ")
    # Measured 28.4 (strain 2.84): a stretch of a few radii, the scale at which the boundary
    # triangles of a mesh that cannot relax fold over. The band allows a different gmsh version.
    assert 10.0 < found["u0_fail"] < 80.0 and 1.0 < found["strain"] < 8.0


def test_short_relaxation_time_postpones_the_inversion():
    fast, slow = (failures.inversion_threshold(replace(failures.INVERSION_BASE, relaxation_time=lam), 1.0, 1000.0,
                                               0.05) for lam in (0.05, 2.0))
    assert math.isnan(fast["strain"]) or fast["strain"] > 2 * slow["strain"]


def test_a_failure_time_is_read_from_its_message():
    assert failures._failure_time("inverted triangle at t = 0.0325543: triangle 114") == 0.0325543
    assert math.isnan(failures._failure_time("no time here"))
