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
    # Targets of issue 3 at t = 0.1.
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


def test_ros2_reaches_the_papers_accuracy_with_a_hundred_times_larger_step(paper_run):
    run = run_lagrangian(replace(P, integrator="ros2", dt=1e-3))
    assert run.n_steps == 100
    # At dt = 1e-3 the time error of ROS2 is ~1e-5 U0 (the paper's Euler at 1e-5 is
    # itself space-limited), so both norms stay within 3 % of the paper run's.
    for key in ("U_r_L2_rel", "U_r_Linf_rel"):
        assert run.errors[key] == pytest.approx(paper_run.errors[key], rel=3e-2)


def test_linearly_implicit_run_is_stable_far_beyond_the_explicit_bound():
    # dt = 1e-2 is 11x the forward-Euler limit on this mesh (8.8e-4); 10 steps.
    run = run_lagrangian(replace(P, integrator="rosenbrock-euler", dt=1e-2))
    # First order at dt = 1e-2 against a solution that relaxes on λ_T = 0.05: a few
    # per cent of U0, not a blow-up (which would be >> 1).
    assert run.errors["U_r_Linf_rel"] < 5e-2


def test_numpy_and_compiled_backends_give_the_same_run():
    short = replace(P, t_end=0.01, output_dt=0.01, dt=1e-4, mesh_size=0.26)
    a, b = run_lagrangian(short), run_lagrangian(replace(short, backend="numpy"))
    # The velocity is the small remainder of the prestress forces G h / (ξ dA) ~ 1/h ≈ 4,
    # which cancel at interior nodes: summed in another order their round-off is ~1e-15 of
    # that per evaluation (5e-14 seen after 100 steps); 1e-9 U0 = 1e-11 bounds it with margin
    # and still catches any real difference between the kernels.
    np.testing.assert_allclose(a.extra["snapshots"][-1]["U_r"], b.extra["snapshots"][-1]["U_r"],
                               rtol=0, atol=1e-9 * P.u0)


def test_coupled_model_keeps_the_fluid_at_rest_and_the_network_velocity_unchanged():
    run = run_fem(replace(P, model="coupled"))
    # Targets of issue 3: the exact fluid velocity is 0 and the exact network velocity the
    # uncoupled one; Taylor-Hood with grad-div gamma = 1e4 mu gives 1e-8 and 1.2e-9 here.
    assert run.errors["fluid_speed_max_rel"] < 1e-6
    assert run.errors["U_vs_uncoupled_rel"] < 1e-6
    assert run.errors["U_r_L2_rel"] <= 1e-5


@pytest.mark.parametrize("relaxation", ["element", "ucm"])
def test_per_triangle_relaxations_meet_the_papers_targets_and_differ_from_node_at_second_order(relaxation):
    """ros2 at dt = 1e-3 (its time error is far below the mesh's) on the paper's mesh."""
    runs = {}
    for u0 in (1e-2, 1e-3):
        for name in ("node", relaxation):
            runs[name, u0] = run_lagrangian(replace(P, relaxation=name, u0=u0, integrator="ros2", dt=1e-3))
    assert runs[relaxation, 1e-2].errors["U_r_L2_rel"] <= 1e-3  # the targets of the node-level test
    assert runs[relaxation, 1e-2].errors["U_r_Linf_rel"] <= 3e-3
    # Linearised, the three are the same filter of the displacement (lagrangian.relaxation),
    # so their difference is O(strain^2): relative to U0 it falls with U0 at slope 1.
    gap = {u0: np.abs(runs[relaxation, u0].extra["snapshots"][-1]["U_r"]
                      - runs["node", u0].extra["snapshots"][-1]["U_r"]).max() / u0 for u0 in (1e-2, 1e-3)}
    slope = np.log10(gap[1e-2] / gap[1e-3])
    assert 0.95 < slope < 1.05  # measured 1.000 (element) and 0.996 (ucm)
    assert 1e-6 < gap[1e-2] < 1e-3  # measured 8.8e-5 and 3.4e-5 of U0: present, and below the error
