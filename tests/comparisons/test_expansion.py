"""The expansion scene: the paper's setting against the Appendix-A series, and the FEM reference."""

from dataclasses import replace

import numpy as np
import pytest

from comparisons import meshing
from comparisons.scenes.expansion import ExpansionParams, run_fem, run_lagrangian
from lagrangian.diagnostics import NumericalFailure
from lagrangian.elasticity import ForceKernel

P = ExpansionParams()


@pytest.fixture(scope="module")
def paper_run():
    """The paper's setting: ~256 nodes, forward Euler, dt = 1e-5, t = 0.1."""
    return run_lagrangian(P)


def test_particle_method_at_the_papers_setting_meets_the_error_targets(paper_run):
    assert paper_run.size["n_nodes"] == pytest.approx(256, abs=10)
    # Targets of issue 3 at t = 0.1; the floor is the O(1e-3) relative nonlinearity of the
    # particle method against the linearised series, so these bound discretisation too.
    assert paper_run.errors["U_r_L2_rel"] <= 1e-3
    assert paper_run.errors["U_r_Linf_rel"] <= 3e-3


def test_errors_agree_with_what_the_snapshots_and_series_give(paper_run):
    last = paper_run.extra["snapshots"][-1]
    assert last["t"] == pytest.approx(P.t_end)
    r0, U_r = np.asarray(last["r0"]), np.asarray(last["U_r"])
    exact = P.exact().velocity(r0, P.t_end)
    # The L∞ norm needs no weights: recomputed from the snapshot it must match to round-off.
    assert np.max(np.abs(U_r - exact)) / P.u0 == pytest.approx(paper_run.errors["U_r_Linf_rel"], rel=1e-12)
    # The L2 norm weights by the node areas of Eq. 13 on the (deterministic) gmsh mesh.
    mesh = meshing.disk(P.radius, P.mesh_size)
    np.testing.assert_allclose(np.linalg.norm(mesh.points, axis=1), r0, rtol=1e-15)
    weights = ForceKernel(mesh.triangles, mesh.n_nodes).node_areas(mesh.points)
    l2 = np.sqrt(np.sum(weights * (U_r - exact) ** 2) / np.sum(weights)) / P.u0
    assert l2 == pytest.approx(paper_run.errors["U_r_L2_rel"], rel=1e-12)


def test_snapshots_cover_every_output_time_and_start_at_rest(paper_run):
    snaps = paper_run.extra["snapshots"]
    np.testing.assert_allclose([s["t"] for s in snaps], np.linspace(0, 0.1, 11), atol=1e-12)
    assert np.all(np.asarray(snaps[0]["U_r"]) == 0.0)
    boundary = np.isclose(snaps[-1]["r0"], P.radius, atol=1e-9)
    # Boundary nodes move at U0 along their initial normal: exact to round-off.
    np.testing.assert_allclose(np.asarray(snaps[-1]["U_r"])[boundary], P.u0, rtol=1e-12)


def test_fem_reference_is_accurate_to_1e5():
    run = run_fem(P)
    assert run.errors["U_r_L2_rel"] <= 1e-5


def test_explicit_step_beyond_the_stability_bound_stops_with_a_clear_message():
    p = replace(P, dt=2e-3, t_end=0.1)
    with np.errstate(all="ignore"), pytest.raises(
        NumericalFailure, match=r"at t = .*triangle \d+ near .*likely cause: time step dt = 0.002 exceeds the explicit stability limit"
    ):
        run_lagrangian(p)
