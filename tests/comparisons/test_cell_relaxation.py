"""The cell-relaxation scene: the exact membrane-only rate, the particle method, the linearised FEM."""

import numpy as np
import pytest

from comparisons import meshing
from comparisons.params import InputError, resolve
from comparisons.registry import SCENES
from comparisons.scenes.cell_relaxation import (
    CellRelaxationParams, discrete_membrane_amplitude, fit_decay_rate, membrane_only_rate, mode_amplitude,
    radial_velocity_factor, run_fem, run_lagrangian, start_map)
from comparisons.convergence import fit_order
from lagrangian import membrane
from lagrangian.cell import boundary_loop

MEMBRANE_ONLY = {"shear_modulus": 0.0, "bulk_modulus": 0.0, "membrane_stiffness": 0.0}


def params(method, **values):
    return resolve(CellRelaxationParams, method, values, scene="cell-relaxation")


# --- the exact rate against its own derivation ------------------------------------------------

@pytest.mark.parametrize("n", [2, 3, 4, 6])
def test_stream_function_solution_has_the_closed_form_velocity(n):
    # A 4x4 solve of the interface conditions: round-off only.
    assert radial_velocity_factor(n, radius=3.0, mu=0.7) == pytest.approx(n / (4 * (n * n - 1)), rel=1e-12)


@pytest.mark.parametrize("n", [2, 3])
def test_closed_form_velocity_is_the_singular_stokeslet_line_integral(n):
    # u(x) = ∮ S(x - y) F cos nθ e_r ds / (4πμ) by the midpoint rule, the target midway between
    # two points: the log singularity makes the rule's error O(1/N) (measured 1e-4 at N = 20 000).
    R, mu, F, N = 2.0, 0.3, 1.0, 20_000
    theta = (np.arange(N) + 0.5) * 2 * np.pi / N
    y = R * np.column_stack([np.cos(theta), np.sin(theta)])
    f = F * np.cos(n * theta)[:, None] * y / R
    d = np.array([R, 0.0]) - y
    r2 = (d * d).sum(axis=1)
    u = (-0.5 * np.log(r2)[:, None] * f + d * ((d * f).sum(axis=1) / r2)[:, None]).sum(axis=0)
    u *= 2 * np.pi * R / N / (4 * np.pi * mu)
    assert u[0] / (F * R / mu) == pytest.approx(n / (4 * (n * n - 1)), rel=1e-3)


@pytest.mark.parametrize("n", [2, 4])
def test_eq58_force_of_the_mode_is_the_curvature_term(n):
    # The membrane force (Eq. 58, T = γ) on a fine polygon r = R(1 + a cos nθ): its radial mode n per
    # unit length is -γ(n²-1)a/R.  Tolerance 1e-3: O(a) = 1e-4 nonlinearity and O(1/N²) differencing.
    R, gamma, a, N = 8.0, 400.0, 1e-4, 4000
    theta = 2 * np.pi * np.arange(N) / N
    X = (R * (1 + a * np.cos(n * theta)))[:, None] * np.column_stack([np.cos(theta), np.sin(theta)])
    lengths = membrane.segment_lengths(X)
    density = membrane.forces(X, lengths, gamma, 0.0) / membrane.node_lengths(lengths)[:, None]
    e_r = X / np.linalg.norm(X, axis=1)[:, None]
    coefficient = np.sum((density * e_r).sum(axis=1) * np.cos(n * theta)) * (2 / N)
    assert coefficient == pytest.approx(-gamma * (n * n - 1) * a / R, rel=1e-3)


def test_exact_rate_with_table_1_values():
    assert membrane_only_rate(2, 400.0, 0.5, 8.0) == pytest.approx(50.0, rel=1e-15)


# --- the amplitude ------------------------------------------------------------------------------

def test_mode_amplitude_of_the_start_is_a_and_blind_to_sliding_the_nodes():
    mesh = meshing.disk(8.0, 2.3)
    loop = boundary_loop(mesh.points, mesh.boundary)
    X = start_map(mesh.points, 8.0, 2, 1e-3)[loop]
    a, centroid = mode_amplitude(X, 8.0, 2)
    # The start is r = R(1 + a cos 2θ) + O(a²): the coefficient to O(a²) relative.
    assert a == pytest.approx(1e-3, rel=5e-3)
    assert np.linalg.norm(centroid) < 1e-12
    # Sliding every node along the circle by δθ = 1e-3 sin 2θ (a tangential displacement, which the
    # flow makes) changes the r/R0 - 1 form at second order only (a n δθ ~ 2e-3 a); the sum of
    # r/R0 cos nθ itself would move by ~δθ, as much as a.
    angle = np.arctan2(X[:, 1], X[:, 0])
    slid_angle = angle + 1e-3 * np.sin(2 * angle)
    slid = np.linalg.norm(X, axis=1)[:, None] * np.column_stack([np.cos(slid_angle), np.sin(slid_angle)])
    assert abs(mode_amplitude(slid, 8.0, 2)[0] - a) < 5e-3 * a


def test_fitted_rate_of_an_exponential_is_exact():
    t = np.linspace(0, 0.1, 11)
    assert fit_decay_rate(t, 2e-3 * np.exp(-37.0 * t)) == pytest.approx(37.0, rel=1e-12)


# --- the particle method in the membrane-only limit --------------------------------------------

#: The paper's membrane as printed, at the blob size that keeps its leak small (scene doc).
AS_PRINTED = {"membrane": "nodes", "epsilon_ratio": 1.0}


def test_particle_run_follows_its_own_linearised_operator_at_66_nodes():
    p = params("lagrangian", **MEMBRANE_ONLY, **AS_PRINTED, t_end=0.04, n_outputs=8)
    result = run_lagrangian(p)
    own = np.array(result.extra["discrete_membrane_only"])
    # Measured 1.34e-4 a at a = 1e-3 and at 1e-4 alike: not the nonlinearity but the rest polygon's
    # slow uniform shrinkage by the residual leak (area drift 1.4e-3 over the run at ε/h = 1, scene
    # doc), which the operator linearised at t = 0 does not follow; the integrator adds ~1e-7.
    assert np.max(np.abs(result.series["amplitude"] - own)) < 2e-4 * p.amplitude
    assert result.size["n_nodes"] == 66
    # The discretisation's own error at the paper's mesh: rate 41.8/s against 50/s (measured -16 %,
    # the blobs' O(ε) smoothing of the single layer with ε = the 2.28 µm spacing).
    exact = membrane_only_rate(2, p.gamma, p.mu, p.radius)
    assert result.errors["decay_rate_rel"] == pytest.approx(abs(result.extra["decay_rate_s"] - exact) / exact)
    assert 0.10 < result.errors["decay_rate_rel"] < 0.22
    assert result.extra["centroid_drift_max_um"] < 1e-9


def test_particle_membrane_only_rate_converges_to_the_exact_one():
    # The linearised operator (what the run follows, test above) at four meshes and fixed ε/h = 1.
    # Measured rate errors 8.2, 4.5, 2.6, 1.3 /s: order 1.6-1.8.  Band [1.3, 2.2] and a ceiling.
    t = np.linspace(0.0, 0.04, 9)
    spacing, error = [], []
    for mesh_size in (2.3, 1.6, 1.15, 0.8):
        mesh = meshing.disk(8.0, mesh_size)
        rest = mesh.points[boundary_loop(mesh.points, mesh.boundary)]
        h = float(np.mean(membrane.segment_lengths(rest)))
        rate = fit_decay_rate(t, discrete_membrane_amplitude(rest, 2, 1e-3, 400.0, 0.5, h, t))
        spacing.append(h)
        error.append(abs(rate - 50.0) / 50.0)
    assert 1.3 < fit_order(spacing, error) < 2.2
    assert error[-1] < 0.04


def test_the_channel_blob_size_leaks_the_laplace_pressure_between_the_nodes():
    # ε = 0.4 µm (ε/h = 0.175, the channel's): the rest polygon's inward forces γ/R drive a flow
    # through the gaps between the blobs; measured area loss 13 % in 0.04 s (scene doc).
    p = params("lagrangian", **MEMBRANE_ONLY, t_end=0.04, n_outputs=4, membrane="nodes", epsilon_ratio=0.175)
    assert run_lagrangian(p).extra["area_drift"] > 0.05


@pytest.mark.parametrize("mode, bound", [(2, 0.03), (3, 0.05)])
def test_the_default_membrane_gives_the_exact_rate_at_the_papers_66_nodes(mode, bound):
    # segments+correction at the channel's ε = 0.4 µm (lagrangian.spreading).  What is left is the
    # paper's second-order differencing of Eq. 58, which loses sinc²(nπ/N) of the mode on N = 22
    # nodes (2.7 % and 6.0 %), offset by the blobs' response; measured 0.8 % (n = 2) and 4.7 %
    # (n = 3), the bounds of the issue that asked for the closed membrane.  The run follows its own
    # linearised operator as the printed one does, and the area holds to round-off.
    p = params("lagrangian", **MEMBRANE_ONLY, mode=mode, t_end=0.04, n_outputs=8)
    result = run_lagrangian(p)
    assert result.size["n_nodes"] == 66 and result.extra["n_membrane_nodes"] == 22
    assert result.errors["decay_rate_rel"] < bound
    own = np.array(result.extra["discrete_membrane_only"])
    assert np.max(np.abs(result.series["amplitude"] - own)) < 2e-4 * p.amplitude
    assert result.extra["area_drift"] < 1e-10


# --- the FEM -----------------------------------------------------------------------------------

def test_fem_membrane_only_rate_with_its_truncation_error():
    # Coarse (h = 2 µm, BDF2 2.5e-4 s, 20 ms).  The no-slip disk's part of the rate error goes like
    # (R/R∞)^1.9 (report: 1.16e-2, 6.6e-4, 6.0e-5 at R∞/R = 16, 64, 256 against 1024), above the h = 2
    # mesh's own ~5e-4.  Measured here: 1.21e-2 and 1.10e-3; the bar at 64 leaves 35 % room, the ratio
    # band brackets 11 (the law's 14 blunted by the mesh's floor).
    errors = {}
    for ratio in (16.0, 64.0):
        p = params("fem", **MEMBRANE_ONLY, t_end=0.02, n_outputs=4, fem_mesh_size=2.0, fem_outer_ratio=ratio,
                   fem_dt=2.5e-4)
        errors[ratio] = run_fem(p).errors["decay_rate_rel"]
    assert errors[64.0] < 1.5e-3
    assert 8.0 < errors[16.0] / errors[64.0] < 20.0     # 16 for the (R/R∞)² law


# --- the whole model: particle method against the FEM ------------------------------------------

#: Three particle meshes (66, 123, 211 nodes), the quick report's two and the next finer; and an FEM
#: reference finer than the quick report's (h = 2 µm and BDF2 at 6.25e-5 s: 1e-4 a0 from h = 1.4 µm at
#: 3.1e-5 s, against 3e-4 a0 for the quick h = 2.8 µm, which is most of the finest particle error).
CONVERGENCE_MESHES = (2.3, 1.6, 1.15)
CONVERGENCE_REFERENCE = {"fem_mesh_size": 2.0, "fem_outer_ratio": 64.0, "fem_dt": 6.25e-5}
#: Measured max |a - a_FEM| / a0 on the finest mesh: 1.03e-3 without relaxation, 4.0e-4 with it;
#: the ceilings are half as much again (a deterministic run: room for other BLAS and gmsh builds).
FINEST_CEILING = {float("inf"): 1.5e-3, 1e-4: 6e-4}


def test_particle_history_converges_to_the_fem_at_second_order_with_and_without_relaxation():
    from comparisons.studies.cell_relaxation import particle_convergence

    rates = {}
    for lam in (float("inf"), 1e-4):
        conv = particle_convergence(True, lam, meshes=CONVERGENCE_MESHES, reference=CONVERGENCE_REFERENCE)
        h, error = np.array(conv["spacing"]), np.array(conv["error"])
        assert np.all(np.diff(error) < 0)
        pairwise = [fit_order(h[i:i + 2], error[i:i + 2]) for i in range(len(h) - 1)]
        spread = max(pairwise) - min(pairwise)
        # The paper's differencing is second order (the membrane-only section measures it), but
        # these meshes are not yet asymptotic: the local order still drifts from pair to pair
        # (measured 2.29 then 1.87 without relaxation, 2.43 then 2.19 with it), so no bound on it
        # closer than that drift is honest.  The finest pair, the nearest the asymptote, must be
        # within one drift of 2 (0.2 at least, for pairs that happen to agree); the least-squares
        # fit, which averages the pairs, within two.  Pairs a whole order apart are not converging
        # at any one order.
        drift = max(spread, 0.2)
        assert spread < 1.0, pairwise
        assert abs(pairwise[-1] - 2.0) <= drift, pairwise
        assert abs(conv["order"] - 2.0) <= 2 * drift, (conv["order"], pairwise)
        assert error[-1] < FINEST_CEILING[lam]
        rates[lam] = (conv["runs"][0].extra["decay_rate_s"], conv["fem"].extra["decay_rate_s"])
    # λ_T = 6 ms, comparable to the 5 ms decay: the network's restoring stress relaxes away and the
    # decay slows toward the membrane's, in both methods.  Over the quick 10 ms the fitted rate falls
    # from ~185 to ~92 /s (over the full 25 ms, 190 to 47 /s): factor 1.5 as the bar.
    for method in (0, 1):
        assert rates[float("inf")][method] > 1.5 * rates[1e-4][method]


# --- input -------------------------------------------------------------------------------------

@pytest.mark.parametrize("values, message", [
    ({"mode": 1}, "mode 1 is a translation"),
    ({"gamma": -1.0}, "gamma must be >= 0"),
    ({"amplitude": 0.7}, "not small"),
    ({"law": "neo"}, "must be one of"),
    ({"relaxation": "nodal"}, "must be one of"),
])
def test_bad_input_is_one_line(values, message):
    with pytest.raises(InputError, match=message):
        params("lagrangian", **values)


def test_fem_refuses_the_prestressed_law():
    with pytest.raises(InputError, match="law=standard"):
        params("fem", law="paper")
    params("lagrangian", law="paper")


def test_scene_is_registered_with_both_methods():
    assert set(SCENES["cell-relaxation"].methods) == {"lagrangian", "fem"}


@pytest.mark.parametrize("relaxation", ["element", "ucm"])
def test_per_triangle_relaxations_decay_like_node_when_the_reference_is_frozen(relaxation):
    # λ_T = inf freezes every reference, so the three strategies are the same model: the
    # amplitude histories agree to the adaptive tolerance (rtol 1e-9 of the 1e-3 amplitude).
    from dataclasses import replace

    from comparisons.scenes.cell_relaxation import CellRelaxationParams, run_lagrangian

    p = CellRelaxationParams(mesh_size=4.0, t_end=0.005, n_outputs=5)
    node, other = run_lagrangian(p), run_lagrangian(replace(p, relaxation=relaxation))
    np.testing.assert_allclose(other.series["amplitude"], node.series["amplitude"], rtol=0, atol=1e-8)
    assert node.series["amplitude"][-1] < 0.5 * node.series["amplitude"][0]  # it did decay
