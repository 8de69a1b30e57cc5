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
    # Regression values, not derived: measured u0_fail = 28.4 and strain 2.84 (the stretch at which
    # the boundary triangles of a mesh that hardly relaxes, t_end/λ_T = 0.05, fold over) on this
    # fixed gmsh mesh (mesh_size 0.26). Which triangle folds, and when, depends on the mesh, so there
    # is no closed form to derive a band from; the band is about ±20 %, four times the bisection's 5 %.
    # The threshold depends only weakly on the elastic force (measured with G scaled: x0.5 gives
    # u0_fail 35.2, +24 %, outside; x2 gives 24.8, -13 %, and x4 22.9, -19 %, inside), so this band
    # catches a halved force, not a doubled one. A new gmsh version that moves the mesh may need
    # the values re-measured.
    assert 0.8 * 28.4 < found["u0_fail"] < 1.2 * 28.4
    assert 0.8 * 2.84 < found["strain"] < 1.2 * 2.84


def test_short_relaxation_time_postpones_the_inversion():
    top = 1000.0
    fast, slow = (failures.inversion_threshold(replace(failures.INVERSION_BASE, relaxation_time=lam), 1.0, top,
                                               0.05) for lam in (0.05, 2.0))
    # The long relaxation time must invert (else the comparison below would hold with neither
    # case inverting): its strain is finite, its u0 bracketed.
    assert math.isfinite(slow["strain"]) and math.isfinite(slow["u0_fail"])
    # The short one inverts only past twice that boundary speed and strain (measured 198 against
    # 28.4, strain 7.92 against 2.84), or not at all (then u0_ok is the bracket's top).
    assert fast["u0_ok"] > 2 * slow["u0_fail"]
    if fast["u0_ok"] < top:
        # It inverted inside the bracket, so its failure time was read and its strain must be a
        # number: a NaN here is a lost measurement, not "no inversion".
        assert math.isfinite(fast["u0_fail"]) and math.isfinite(fast["strain"])
        assert fast["strain"] > 2 * slow["strain"]
    else:
        assert math.isnan(fast["strain"])


def test_a_failure_time_is_read_from_its_message():
    assert failures._failure_time("inverted triangle at t = 0.0325543: triangle 114") == 0.0325543
    assert math.isnan(failures._failure_time("no time here"))
