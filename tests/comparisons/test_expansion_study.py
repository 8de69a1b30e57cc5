"""The report's expansion section: stability bisection, convergence orders, Pareto front, files.

Quick settings throughout (the section's own QUICK_ constants), so these check what
``pvcell report --quick`` shows.
"""

import csv
import re
from dataclasses import replace

import numpy as np
import pytest

from comparisons.convergence import fit_order
from comparisons.report import SECTIONS
from comparisons.studies import expansion as study

P = study.BASE


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_bisected_stability_limit_is_within_a_factor_1_5_of_the_prediction(integrator):
    p = replace(P, mesh_size=0.26)  # 78 nodes: the coarsest mesh of the study
    limit = study.largest_stable_dt(p, integrator)
    assert limit.unstable / limit.stable - 1 <= study.STABILITY_RTOL
    # Issue 3's acceptance band for the C ξ h²/G bound (measured 1.24 here, 1.20-1.34 over
    # the report's meshes: the lattice κ overestimates the unstructured mesh's spectral radius).
    assert 1 / 1.5 <= limit.ratio <= 1.5
    # The exact linear limit β/ρ(W) of this mesh; the bisection must find it to its own
    # 2 % tolerance plus 1 % for 400 steps not quite revealing a mode that grows by < 1 % a step.
    assert limit.stable == pytest.approx(study.spectral_dt_limit(p, integrator), rel=0.03)


def test_step_past_the_measured_limit_is_unstable_and_below_it_stable():
    p = replace(P, mesh_size=0.26)
    exact = study.spectral_dt_limit(p, "euler")
    # 10 % either side of the exact linear limit: far outside the bisection's tolerance.
    assert study.is_stable(p, "euler", 0.9 * exact)
    assert not study.is_stable(p, "euler", 1.1 * exact)


def test_particle_method_converges_at_second_order_in_mesh_size():
    data = study.lagrangian_convergence(
        P, study.QUICK_CONVERGENCE_MESHES, study.CONVERGENCE_INTEGRATOR, study.QUICK_CONVERGENCE_DT
    )
    l2 = fit_order(data["mean_edge"], data["U_r_L2_rel"])
    linf = fit_order(data["mean_edge"], data["U_r_Linf_rel"])
    # Measured 2.21 (L2) and 1.95 (L∞) on 78-255 nodes, 2.28 / 1.91 on 78-1898; the paper
    # reports 1. The band excludes first order and allows the unstructured meshes' scatter
    # in local order (1.9-2.3 between successive meshes).
    assert 1.6 <= l2 <= 2.6
    assert 1.5 <= linf <= 2.5
    # The paper's mesh (255 nodes) must meet issue 3's targets at t = 0.1 (measured 5.97e-4, 1.96e-3).
    assert data["n_nodes"][-1] == pytest.approx(256, abs=10)
    assert data["U_r_L2_rel"][-1] <= 1e-3
    assert data["U_r_Linf_rel"][-1] <= 3e-3


def test_fem_reference_converges_at_third_order_in_space_and_second_in_time():
    space = study.fem_mesh_convergence(P, study.QUICK_FEM_MESHES, study.QUICK_FEM_MESH_DT)
    order = fit_order(space["h_nodes"], space["U_r_L2_rel"])
    # P2 elements: 3 in L2. gmsh meshes are not self-similar, so local orders scatter
    # (3.1-3.5 measured); ±0.5 still excludes order 2.
    assert abs(order - 3) <= 0.5
    # Finest quick mesh (fem_mesh_size 0.1) measured 1.85e-5.
    assert space["U_r_L2_rel"][-1] <= 3e-5
    steps = study.fem_step_convergence(P, study.QUICK_FEM_STEP_MESH, study.QUICK_FEM_STEPS, study.QUICK_FEM_REF_DT)
    time_order = fit_order(steps["fem_dt"], steps["time_Linf_rel"])
    # BDF2 after one backward-Euler step: 2, approached from above at these steps (local
    # orders 2.74, 2.23 measured; pvfem.expansion's docstring table shows the same).
    assert 1.8 <= time_order <= 2.8


EXPECTED = [
    "expansion_profiles", "expansion_relaxation_time", "expansion_lagrangian_convergence",
    "expansion_fem_convergence", "expansion_stability", "expansion_speed_accuracy",
]


def test_quick_section_writes_every_figure_and_table(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    assert "expansion" in SECTIONS
    text = SECTIONS["expansion"].build(tmp_path, True)
    for name in EXPECTED:
        assert (tmp_path / f"{name}.png").stat().st_size > 0
        assert f"]({name}.png)" in text and f"]({name}.csv)" in text
    for link in re.findall(r"\]\(([^)]+\.(?:png|csv))\)", text):
        assert (tmp_path / link).stat().st_size > 0, link
    for table in tmp_path.glob("*.csv"):
        with open(table) as handle:
            assert len(list(csv.reader(handle))) > 1, table.name
    with open(tmp_path / "expansion_speed_accuracy.csv") as handle:
        rows = list(csv.DictReader(handle))
    # Every registered particle integrator and the FEM appear on the speed chart.
    assert {r["integrator"] for r in rows} >= {"euler", "midpoint", "rk4", "rosenbrock-euler", "ros2", "bdf2"}
    assert any(r["on_pareto_front"] == "True" for r in rows)
