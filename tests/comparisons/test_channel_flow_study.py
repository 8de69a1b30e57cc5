"""The channel-flow report section's measurements."""

import numpy as np

from comparisons.studies import channel_flow as study


def test_wall_leak_falls_and_wall_shift_grows_with_the_blob_size():
    data = study.regularization_map((1.6,), (0.5, 1.0, 2.0), reference_flow_rate=1019.1)
    # Leak between points (wall slip) falls monotonically as ε/h grows: measured
    # ~0.11, 0.04, 0.003 at h = 1.6.
    assert np.all(np.diff(data["stepped_wall_slip"]) < 0)
    # The 0.3 ε offset is calibrated at ε/h = 1: the straight channel's u_max error is
    # smallest there (its size at ε/h = 0.5 and 2 is set by leak and shift respectively).
    errors = np.abs(data["straight_u_max_rel"])
    assert errors[1] < errors[0] and errors[1] < errors[2]
    assert errors[1] < 5e-3  # measured 1.3e-3 at h = 1.6: 0.5 % leaves room for mesh luck


def test_fem_reference_changes_shrink_under_refinement():
    data = study.fem_convergence(study.BASE, study.QUICK_FEM_MESHES)
    change = np.abs(np.diff(data["u_max"]))
    # Graded P2/P1 (order 3.5-4 with 1e-3 µm corners): u_max changes by < 0.1 % between the
    # quick meshes and the change shrinks.
    assert change[-1] < change[0] and change[-1] < 1e-3 * data["u_max"][-1]
