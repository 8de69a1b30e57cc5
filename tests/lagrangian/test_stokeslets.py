"""Regularized Stokeslets (Cortez 2001) and the channel system of Eqs. 64-67."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lagrangian.stokeslets import (
    ChannelStokeslets,
    blob,
    gauss_line,
    graded_points_on_segments,
    pressure,
    pressure_matrix,
    points_on_segments,
    velocity,
    velocity_matrix,
)

MU, EPS = 0.7, 0.3
F = np.array([[1.3, -0.4]])
ORIGIN = np.zeros((1, 2))


def _stencil(field, x, h):
    """Central-difference Laplacian, gradient and (for vector fields) divergence at points x."""
    lap, grad, div = 0.0, [], 0.0
    for d in range(2):
        e = np.zeros(2)
        e[d] = h
        plus, minus, centre = field(x + e), field(x - e), field(x)
        lap = lap + (plus - 2 * centre + minus) / h**2
        grad.append((plus - minus) / (2 * h))
        if centre.ndim == 2:
            div = div + grad[-1][:, d]
    return lap, np.stack(grad, axis=-1), div


def test_blob_integrates_to_one():
    # ∫ φ 2πr dr on [0, ∞) in closed form is 1; the quadrature's tail beyond 1e4 ε is 1e-12.
    r = np.geomspace(1e-6, 1e4, 200001) * EPS
    assert np.trapezoid(blob(r**2, EPS) * 2 * math.pi * r, r) == pytest.approx(1.0, rel=1e-6)


def test_regularized_stokeslet_solves_forced_stokes_equations():
    """μΔu − ∇p + f φ_ε = 0 and ∇·u = 0, checked by finite differences at random points."""
    rng = np.random.default_rng(0)
    x = rng.uniform(-1.0, 1.0, (25, 2))
    h = 1e-4
    lap_u, _, div_u = _stencil(lambda y: velocity(y, ORIGIN, F, EPS, MU), x, h)
    _, grad_p, _ = _stencil(lambda y: pressure(y, ORIGIN, F, EPS), x, h)
    forcing = F * blob(np.sum(x**2, axis=1), EPS)[:, None]
    residual = MU * lap_u - grad_p + forcing
    # Second differences with h = 1e-4: truncation ~h² u'''' ~ 1e-8 and round-off
    # ~1e-16 |u| / h² ~ 1e-8, against a forcing of order 1.
    assert np.abs(residual).max() < 1e-6 * np.abs(forcing).max()
    assert np.abs(div_u).max() < 1e-7


def test_far_field_is_the_singular_stokeslet():
    x = np.array([[30.0, 5.0], [-12.0, 40.0], [0.0, -25.0]])
    r2 = np.sum(x**2, axis=1)
    singular_u = (-F * 0.5 * np.log(r2)[:, None] + (x @ F[0])[:, None] * x / r2[:, None]) / (4 * math.pi * MU)
    singular_p = (x @ F[0]) / (2 * math.pi * r2)
    # The regularization error decays like (ε/r)²: ~1e-4 at r ≥ 25 with ε = 0.3.
    np.testing.assert_allclose(velocity(x, ORIGIN, F, EPS, MU), singular_u, rtol=0, atol=1e-4 * np.abs(singular_u).max())
    np.testing.assert_allclose(pressure(x, ORIGIN, F, EPS), singular_p, rtol=2e-4)


def test_matrices_are_the_kernels_applied_to_each_force():
    rng = np.random.default_rng(1)
    targets, sources, forces = rng.normal(size=(7, 2)), rng.normal(size=(5, 2)), rng.normal(size=(5, 2))
    M, P = velocity_matrix(targets, sources, EPS, MU), pressure_matrix(targets, sources, EPS)
    expected_u = sum(velocity(targets, sources[k:k + 1], forces[k:k + 1], EPS, MU) for k in range(5))
    expected_p = sum(pressure(targets, sources[k:k + 1], forces[k:k + 1], EPS) for k in range(5))
    np.testing.assert_allclose((M @ forces.ravel()).reshape(-1, 2), expected_u, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(P @ forces.ravel(), expected_p, rtol=1e-12, atol=1e-14)


def test_velocity_matrix_is_symmetric_on_one_point_set():
    # The regularized Stokeslet tensor S(x - y) is symmetric and even: M is symmetric.
    points = np.random.default_rng(2).normal(size=(9, 2))
    M = velocity_matrix(points, points, EPS, MU)
    np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-13)


def test_points_on_segments_respect_the_spacing_and_share_corners():
    segments = np.array([[[0.0, 0.0], [1.0, 0.0]], [[1.0, 0.0], [1.0, 0.35]]])
    points = points_on_segments(segments, 0.3)
    assert len(points) == 5 + 2  # 4 gaps on the first, 2 on the second, shared corner once
    gaps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    assert gaps.max() <= 0.3 + 1e-12


@pytest.fixture(scope="module")
def straight():
    """A straight channel 2R = 10, length 30; coarse enough to build in a fraction of a second."""
    R, x0, x1 = 5.0, 0.0, 30.0
    walls = np.array([[[x0, -R], [x1, -R]], [[x1, R], [x0, R]]])
    return ChannelStokeslets.from_walls(walls, x0, x1, R, wall_spacing=0.25, epsilon=0.125, mu=0.5,
                                        pressure_inset=R / 2)


def test_computed_mean_pressure_drop_equals_the_imposed_one(straight):
    ring = np.array([[10.0, 1.0], [12.0, -1.0]])
    solution = straight.solve(40.0, ring, np.array([[3.0, 1.0], [-1.0, 2.0]]))
    # The constraint row evaluated afresh from the solved forces: round-off of the LU solve.
    assert straight.mean_pressure_drop(solution) == pytest.approx(40.0, rel=1e-10)


def test_straight_channel_gives_plane_poiseuille(straight):
    solution = straight.solve(40.0)
    exact = 40.0 * 5.0**2 / (2 * 0.5 * 30.0)
    # Coarse walls (spacing R/20, ε = spacing/2): the regularized wall sits slightly off the
    # line and leaks slightly between points; 1 % of u_max bounds both here.
    assert solution.u_max == pytest.approx(exact, rel=1e-2)
    y = np.linspace(-4.0, 4.0, 9)
    u = straight.velocity(solution, np.column_stack([np.full(9, 15.0), y]))
    np.testing.assert_allclose(u[:, 0], solution.u_max * (1 - (y / 5.0) ** 2), rtol=0, atol=2e-2 * exact)
    np.testing.assert_allclose(u[:, 1], 0.0, atol=1e-3 * exact)


def test_reused_factorisation_gives_the_same_answer_as_a_fresh_system(straight):
    points, forces = np.array([[8.0, 0.5], [20.0, -2.0]]), np.array([[5.0, 0.0], [0.0, -3.0]])
    reused = straight.solve(40.0, points, forces)
    fresh = ChannelStokeslets(
        straight.points[:straight.n_wall], straight.points[straight.n_wall:straight.n_wall + straight.n_inlet],
        straight.points[straight.n_wall + straight.n_inlet:], half_height=5.0, epsilon=0.125, mu=0.5,
        inlet_line=straight.inlet_line, outlet_line=straight.outlet_line,
    ).solve(40.0, points, forces)
    # Same matrix, same right-hand side: only LU round-off, relative to the largest force.
    np.testing.assert_allclose(reused.forces, fresh.forces, rtol=0, atol=1e-9 * np.abs(fresh.forces).max())
    assert reused.u_max == pytest.approx(fresh.u_max, rel=1e-12)


def test_wall_velocity_vanishes_at_wall_points(straight):
    solution = straight.solve(40.0, np.array([[10.0, 0.0]]), np.array([[2.0, 1.0]]))
    wall = straight.points[:straight.n_wall]
    # Imposed by the system's rows: LU round-off times the kernel's size.
    assert np.abs(straight.velocity(solution, wall)).max() < 1e-9 * solution.u_max


def test_mobility_maps_any_force_set_to_the_velocities_of_a_solve(straight):
    rng = np.random.default_rng(1)
    X = np.column_stack([rng.uniform(5.0, 25.0, 12), rng.uniform(-3.0, 3.0, 12)])
    F = rng.normal(size=X.shape)
    u = straight.velocity(straight.solve(0.0, X, F), X).ravel()
    # Linear algebra on the same factorisation: equal to round-off.
    np.testing.assert_allclose(straight.mobility(X) @ F.ravel(), u, atol=1e-12 * np.abs(u).max())


def test_points_on_an_arc_are_spread_by_arc_length():
    theta = np.linspace(0.0, 0.5 * np.pi, 17)
    arc = np.column_stack([np.cos(theta), np.sin(theta)])
    segments = np.stack([arc[:-1], arc[1:]], axis=1)
    points = points_on_segments(segments, 0.4)
    # Sixteen chords turning 5.6° each are one piece: ceil(1.5607 / 0.4) = 4 gaps, not 16.
    gaps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    assert len(points) == 5 and gaps.max() <= 0.4 and np.ptp(gaps) < 1e-3


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("force_epsilon", [0.125, 0.3])
def test_velocity_at_forces_equals_a_solve_and_an_evaluation(straight, backend, force_epsilon):
    channel = ChannelStokeslets(
        straight.points[:straight.n_wall], straight.points[straight.n_wall:straight.n_wall + straight.n_inlet],
        straight.points[straight.n_wall + straight.n_inlet:], half_height=5.0, epsilon=0.125, mu=0.5,
        inlet_line=straight.inlet_line, outlet_line=straight.outlet_line, force_epsilon=force_epsilon,
        backend=backend,
    )
    rng = np.random.default_rng(2)
    X = np.column_stack([rng.uniform(5.0, 25.0, 9), rng.uniform(-4.9, 4.9, 9)])  # some near the walls
    F = rng.normal(size=X.shape)
    solution = channel.solve(40.0, X, F)
    U, fused = channel.velocity_at_forces(40.0, X, F)
    expected = channel.velocity(solution, X)
    # The same sums in another order (and, with numba, another evaluation of the kernel):
    # round-off, relative to the largest velocity.
    np.testing.assert_allclose(U, expected, rtol=0, atol=1e-12 * np.abs(expected).max())
    assert fused.u_max == pytest.approx(solution.u_max, rel=1e-12)


def test_an_unknown_stokeslet_backend_is_refused(straight):
    with pytest.raises(ValueError, match="unknown backend 'fortran'"):
        ChannelStokeslets(straight.points[:4], straight.points[4:6], straight.points[6:8], half_height=5.0,
                          epsilon=0.125, mu=0.5, inlet_line=straight.inlet_line,
                          outlet_line=straight.outlet_line, backend="fortran")


def test_compiled_stokeslet_sums_equal_the_numpy_kernel():
    from lagrangian.compiled import stokeslet_sum, stokeslet_sum_back

    rng = np.random.default_rng(3)
    targets, sources = rng.uniform(-2, 2, (40, 2)), rng.uniform(-2, 2, (7, 2))
    forces, back = rng.normal(size=(7, 2)), rng.normal(size=(40, 2))
    iso, dyad, out = np.empty((40, 7)), np.empty((40, 7)), np.empty((40, 2))
    stokeslet_sum(targets, sources, forces, EPS, iso, dyad, out)
    scale = 4.0 * math.pi * MU
    # Term for term the numpy formulas: round-off.
    np.testing.assert_allclose(out / scale, velocity(targets, sources, forces, EPS, MU), rtol=1e-12, atol=1e-14)
    out_back = np.empty((7, 2))
    stokeslet_sum_back(targets, sources, back, iso, dyad, out_back)
    np.testing.assert_allclose(out_back / scale, velocity(sources, targets, back, EPS, MU), rtol=1e-12,
                               atol=1e-14)


def test_the_compiled_self_sum_is_the_numpy_kernel_on_one_point_set():
    from lagrangian.compiled import stokeslet_self_sum

    rng = np.random.default_rng(4)
    points, forces = rng.uniform(-2, 2, (60, 2)), rng.normal(size=(60, 2))
    out = np.empty((60, 2))
    stokeslet_self_sum(points, forces, EPS, out)
    # Each pair's coefficients once for both points, summed in another order: round-off.
    np.testing.assert_allclose(out / (4.0 * math.pi * MU), velocity(points, points, forces, EPS, MU), rtol=1e-12,
                               atol=1e-14)


@pytest.mark.parametrize("loaded", [(0,), (1,), (0, 2), ()])
def test_a_force_set_of_zeros_has_no_own_flow_and_the_others_keep_theirs(straight, loaded):
    channel = _channel_like(straight, 0.125, 0.3)
    rng = np.random.default_rng(12)
    X = np.column_stack([rng.uniform(2.5, 27.5, 12), rng.uniform(-2.9, 2.9, 12)])
    sets = np.zeros((3, len(X), 2))
    for j in loaded:
        sets[j] = rng.normal(size=(len(X), 2))
    drops = np.array([0.0, 1.0, 3.0])
    together = channel.velocity_at_force_sets(drops, X, sets)
    for j in range(3):
        alone, _ = channel.velocity_at_forces(drops[j], X, sets[j])
        # Alone, a set of zeros takes the general path; together, the one loaded set takes the self
        # sum: the same sums in another order, round-off only.
        np.testing.assert_allclose(together[j], alone, rtol=0, atol=1e-12 * max(np.abs(alone).max(), 1.0))


def test_single_precision_mobility_keeps_the_digits_a_jacobian_needs(straight):
    rng = np.random.default_rng(5)
    X = np.column_stack([rng.uniform(5.0, 25.0, 12), rng.uniform(-4.5, 4.5, 12)])
    double, single = straight.mobility(X), straight.mobility(X, single=True)
    # Factors and right-hand sides rounded to float32 (eps 6e-8) times this channel's
    # condition number; measured 3.3e-6 here. A Jacobian needs a few digits; a wrong solve
    # would be off by order one.
    assert np.linalg.norm(single - double) / np.linalg.norm(double) < 1e-4


# The far-field exchange (FarFieldExchange) and the per-point blob sizes it and the graded
# walls need.

def _channel_like(straight, epsilon, force_epsilon, backend="numba"):
    return ChannelStokeslets(
        straight.points[:straight.n_wall], straight.points[straight.n_wall:straight.n_wall + straight.n_inlet],
        straight.points[straight.n_wall + straight.n_inlet:], half_height=5.0, epsilon=epsilon, mu=0.5,
        inlet_line=straight.inlet_line, outlet_line=straight.outlet_line, force_epsilon=force_epsilon,
        backend=backend,
    )


def _exact_and_compressed(straight, force_epsilon, rng):
    """The channel with the exact exchange and with the far field, and 20 forces in the corridor."""
    exact = _channel_like(straight, 0.125, force_epsilon)
    compressed = _channel_like(straight, 0.125, force_epsilon)
    # Corridor |y| <= 3 of the channel's |y| < 5, 2 from the inlet and outlet: the walls at
    # |y| = 5 and the inlet and outlet lines are the far points.
    compressed.compress_far_field((2.0, 28.0, -3.0, 3.0), 2.0, 1e-10)
    X = np.column_stack([rng.uniform(2.5, 27.5, 20), rng.uniform(-2.9, 2.9, 20)])
    return exact, compressed, X, rng.normal(size=X.shape)


@pytest.mark.parametrize("force_epsilon", [0.125, 0.3])
def test_far_field_exchange_equals_the_exact_one_inside_its_corridor(straight, force_epsilon):
    exact, compressed, X, F = _exact_and_compressed(straight, force_epsilon, np.random.default_rng(7))
    U_exact, solution = exact.velocity_at_forces(40.0, X, F)
    U, reduced = compressed.velocity_at_forces(40.0, X, F)
    far = compressed.far_field
    assert far.n_far > 0 and far.rank < 2 * far.n_far  # something was compressed
    # The decomposition's relative tolerance 1e-10 times the amplification of the solve:
    # measured 1e-10 to 2e-9 of the largest velocity on this channel and the cell's.
    np.testing.assert_allclose(U, U_exact, rtol=0, atol=1e-8 * np.abs(U_exact).max())
    assert reduced.u_max == pytest.approx(solution.u_max, rel=1e-8)
    M_exact, M = exact.mobility(X), compressed.mobility(X)
    assert np.linalg.norm(M - M_exact) / np.linalg.norm(M_exact) < 1e-8


def test_forces_outside_the_corridor_take_the_exact_exchange(straight):
    exact = _channel_like(straight, 0.125, 0.125)
    compressed = _channel_like(straight, 0.125, 0.125)
    compressed.compress_far_field((2.0, 28.0, -3.0, 3.0), 2.0, 1e-10)
    X, F = np.array([[10.0, 0.0], [12.0, 4.0]]), np.array([[1.0, 0.5], [-0.3, 2.0]])  # one at |y| = 4 > 3
    U_exact, _ = exact.velocity_at_forces(40.0, X, F)
    U, solution = compressed.velocity_at_forces(40.0, X, F)
    np.testing.assert_array_equal(U, U_exact)  # the same code path: bit for bit
    assert compressed.far_field is not None and not np.isnan(solution.forces).any()


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_one_blob_size_per_point_equals_the_sum_of_separate_kernels(straight, backend):
    rng = np.random.default_rng(8)
    n = len(straight.points)
    eps = rng.uniform(0.1, 0.4, n)
    channel = _channel_like(straight, eps, 0.2, backend)
    X = np.column_stack([rng.uniform(5.0, 25.0, 6), rng.uniform(-4.0, 4.0, 6)])
    F = rng.normal(size=X.shape)
    U, _ = channel.velocity_at_forces(40.0, X, F)
    solution = channel.solve(40.0, X, F)
    # The velocity of the channel's forces point by point, each with its own ε.
    expected = velocity(X, X, F, 0.2, 0.5) + sum(
        velocity(X, channel.points[[k]], solution.forces[[k]], eps[k], 0.5) for k in range(n))
    np.testing.assert_allclose(U, expected, rtol=0, atol=1e-10 * np.abs(expected).max())
    u = channel.velocity(solution, X).ravel()
    np.testing.assert_allclose(channel.mobility(X) @ F.ravel() + 0.0, u - channel.velocity(
        channel.solve(40.0), X).ravel(), rtol=0, atol=1e-10 * np.abs(u).max())


def test_one_blob_size_per_point_needs_the_forces_own():
    with pytest.raises(ValueError, match="force_epsilon is required"):
        ChannelStokeslets(np.array([[0.0, 0.0], [1.0, 0.0]]), np.zeros((0, 2)), np.zeros((0, 2)), half_height=1.0,
                          epsilon=np.array([0.1, 0.2]), mu=1.0, inlet_line=gauss_line(0.0, 1.0, 0.5),
                          outlet_line=gauss_line(2.0, 1.0, -0.5))


def test_graded_points_follow_the_spacing_field_and_move_by_their_offset():
    segments = np.array([[[0.0, 0.0], [10.0, 0.0]], [[10.0, 0.0], [10.0, 4.0]]])

    def spacing(x):
        return 0.2 + 0.1 * np.atleast_2d(x)[:, 0]  # 0.2 at x = 0 to 1.2 at x = 10

    points, h = graded_points_on_segments(segments, spacing)
    bottom = points[points[:, 1] == 0.0]
    gaps = np.diff(bottom[:, 0])
    # Equal steps of ∫ ds/h: each gap within a few per cent of h at its middle (h varies by
    # 0.1 per unit length), the ends exact, the shared corner once.
    np.testing.assert_allclose(gaps, spacing(np.column_stack([bottom[:-1, 0] + 0.5 * gaps, 0 * gaps])),
                               rtol=0.05)
    assert bottom[0, 0] == 0.0 and bottom[-1, 0] == 10.0 and np.sum(np.all(points == [10.0, 0.0], axis=1)) == 1
    np.testing.assert_allclose(h, spacing(points))
    moved, _ = graded_points_on_segments(segments, spacing, offset=lambda x: 0.5 * spacing(x))
    # Outward is -y on the bottom, +x on the right side; the corner moves along both.
    np.testing.assert_allclose(moved[1:len(bottom) - 1, 1], -0.5 * h[1:len(bottom) - 1])
    corner = int(np.flatnonzero(np.all(points == [10.0, 0.0], axis=1))[0])
    np.testing.assert_allclose(moved[corner], [10.0 + 0.5 * h[corner], -0.5 * h[corner]])


def test_compiled_pair_kernels_equal_the_numpy_kernel_with_one_size_per_target():
    from lagrangian.compiled import stokeslet_matrix_pair, stokeslet_sum_back, stokeslet_sum_pair

    rng = np.random.default_rng(9)
    targets, sources = rng.uniform(-2, 2, (30, 2)), rng.uniform(-2, 2, (5, 2))
    own = rng.uniform(0.1, 0.5, 30)
    own[:10] = EPS  # equal sizes take the shared branch
    forces, back = rng.normal(size=(5, 2)), rng.normal(size=(30, 2))
    shape = (30, 5)
    iso, dyad, iso_b, dyad_b = (np.empty(shape) for _ in range(4))
    out = np.empty((30, 2))
    stokeslet_sum_pair(targets, own, sources, forces, EPS, iso, dyad, iso_b, dyad_b, out)
    scale = 4.0 * math.pi * MU
    np.testing.assert_allclose(out / scale, velocity(targets, sources, forces, EPS, MU), rtol=1e-12, atol=1e-14)
    out_back = np.empty((5, 2))
    stokeslet_sum_back(targets, sources, back, iso_b, dyad_b, out_back)
    np.testing.assert_allclose(out_back / scale, velocity(sources, targets, back, own, MU), rtol=1e-12,
                               atol=1e-14)
    to, from_ = np.empty((60, 10)), np.empty((60, 10))
    stokeslet_matrix_pair(targets, own, sources, EPS, 1.0 / scale, to, from_)
    np.testing.assert_allclose(to, velocity_matrix(targets, sources, EPS, MU), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(from_.T, velocity_matrix(sources, targets, own, MU), rtol=1e-12, atol=1e-14)


def test_compiled_mean_pressure_equals_the_numpy_kernel():
    from lagrangian.compiled import stokeslet_pressure_mean

    rng = np.random.default_rng(10)
    line = gauss_line(0.0, 2.0, 0.5)
    sources, forces = rng.uniform(1.0, 3.0, (6, 2)), rng.normal(size=(6, 2))
    expected = line.weights @ pressure(line.points, sources, forces, EPS)
    assert stokeslet_pressure_mean(line.points, line.weights, sources, forces, EPS) == pytest.approx(expected,
                                                                                                     rel=1e-12)


def test_a_corridor_with_nothing_far_from_it_keeps_the_exact_exchange(straight):
    channel = _channel_like(straight, 0.125, 0.125)
    channel.compress_far_field((2.0, 28.0, -3.0, 3.0), 20.0, 1e-10)  # every point within 20 of it
    X, F = np.array([[10.0, 0.0]]), np.array([[1.0, 0.5]])
    channel.velocity_at_forces(40.0, X, F)
    assert channel.far_field is None
    channel.compress_far_field((2.0, 28.0, 3.0, -3.0), 1.0, 1e-10)  # empty box
    channel.velocity_at_forces(40.0, X, F)
    assert channel.far_field is None


# Several force sets in one exchange, and the mobility seen through a gathering matrix (the
# membrane's segments, lagrangian.spreading).

def _compressed_or_exact(straight, compressed, backend="numba", force_epsilon=0.125):
    channel = _channel_like(straight, 0.125, force_epsilon, backend)
    if compressed:
        channel.compress_far_field((2.0, 28.0, -3.0, 3.0), 2.0, 1e-10)
    return channel


@pytest.mark.parametrize("compressed, backend, force_epsilon",
                         [(False, "numba", 0.125), (False, "numba", 0.3), (False, "numpy", 0.3), (True, "numba", 0.125),
                          (True, "numba", 0.3)])
def test_force_sets_give_each_sets_own_velocities(straight, compressed, backend, force_epsilon):
    channel = _compressed_or_exact(straight, compressed, backend, force_epsilon)
    rng = np.random.default_rng(11)
    X = np.column_stack([rng.uniform(2.5, 27.5, 15), rng.uniform(-2.9, 2.9, 15)])
    sets = rng.normal(size=(3, len(X), 2))
    drops = np.array([40.0, 0.0, -7.0])
    together = channel.velocity_at_force_sets(drops, X, sets)
    for j in range(3):
        alone, _ = channel.velocity_at_forces(drops[j], X, sets[j])
        # The coefficients are shared, the sums and the solve are the same: round-off only.
        np.testing.assert_allclose(together[j], alone, rtol=0, atol=1e-12 * np.abs(alone).max())


@pytest.mark.parametrize("compressed, backend, single",
                         [(False, "numba", False), (False, "numba", True), (False, "numpy", False), (True, "numba", False)])
def test_a_gathered_mobility_is_the_gathering_times_the_mobility(straight, compressed, backend, single):
    import scipy.sparse as sp

    channel = _compressed_or_exact(straight, compressed, backend)
    rng = np.random.default_rng(12)
    X = np.column_stack([rng.uniform(2.5, 27.5, 18), rng.uniform(-2.9, 2.9, 18)])
    gather = sp.random(10, 2 * len(X), density=0.3, random_state=5, format="csr")
    M = channel.mobility(X, single=single)
    G = channel.mobility(X, single=single, gather=gather)
    assert G.shape == (10, 2 * len(X))
    # The adjoint solve (trans=1) against the direct one: the same factors, round-off in double;
    # in single precision both carry the factors' rounding (the mobility's own test: < 1e-4).
    tolerance = 1e-4 if single else 1e-10
    expected = gather @ M
    assert np.linalg.norm(G - expected) / np.linalg.norm(expected) < tolerance


@pytest.mark.parametrize("far_field", [False, True])
def test_flow_jacobian_is_the_derivative_of_velocity_at_forces_and_its_mobility_the_mobility(straight, far_field):
    channel = _channel_like(straight, 0.125, 0.3)
    if far_field:
        channel.compress_far_field((2.0, 28.0, -3.0, 3.0), 2.0, 1e-10)
    rng = np.random.default_rng(11)
    X = np.column_stack([rng.uniform(5.0, 25.0, 7), rng.uniform(-2.5, 2.5, 7)])
    F = rng.normal(size=X.shape)
    mobility, derivative, velocity = channel.flow_jacobian(40.0, X, F)
    U = channel.velocity_at_forces(40.0, X, F)[0]
    np.testing.assert_allclose(velocity, U, rtol=0, atol=1e-9 * np.abs(U).max())
    assert np.linalg.norm(mobility - channel.mobility(X)) <= 1e-8 * np.linalg.norm(mobility)
    h = 1e-6
    fd = np.empty_like(derivative)
    for j in range(X.size):
        e = np.zeros(X.size)
        e[j] = h
        plus = channel.velocity_at_forces(40.0, X + e.reshape(X.shape), F)[0]
        minus = channel.velocity_at_forces(40.0, X - e.reshape(X.shape), F)[0]
        fd[:, j] = (plus - minus).ravel() / (2 * h)
    # Central differences at h = 1e-6 on kernels that vary over ε = 0.3: truncation ~ (h/ε)² and
    # round-off ~ 1e-16 |u| / h, both far below 1e-6 of the derivative (measured about 1e-9; the
    # far field's own tolerance is 1e-10).
    assert np.linalg.norm(derivative - fd) <= 1e-6 * np.linalg.norm(fd)
    # Moving the points changes the flow: the derivative is no round-off term.
    assert np.linalg.norm(fd) > 1e-2 * np.linalg.norm(mobility) * np.abs(F).max()


@pytest.mark.parametrize("far_field", [False, True])
def test_the_flow_jacobian_s_products_are_its_matrices_times_the_right_factor(straight, far_field):
    import scipy.sparse as sp

    from lagrangian.stokeslets import SPARSE_FIRST

    channel = _channel_like(straight, 0.125, 0.3)
    if far_field:
        channel.compress_far_field((2.0, 28.0, -3.0, 3.0), 2.0, 1e-10)
    rng = np.random.default_rng(5)
    X = np.column_stack([rng.uniform(5.0, 25.0, 9), rng.uniform(-2.5, 2.5, 9)])
    F = rng.normal(size=X.shape)
    gather = sp.random(10, X.size, density=0.3, random_state=1, format="csr")
    parts = channel.flow_jacobian_parts(40.0, X, F, gather)
    mobility, derivative = parts.mobility_times(), parts.derivative_times()
    # A sparse factor on each side of SPARSE_FIRST (the two orders of the product), a dense one, a vector.
    factors = [sp.random(X.size, 6, density=d, random_state=2, format="csr") for d in (SPARSE_FIRST / 2, 0.5)]
    for B in factors + [rng.normal(size=(X.size, 4)), rng.normal(size=X.size)]:
        dense = B.toarray() if sp.issparse(B) else B
        # Round-off: the same products, associated the other way.
        np.testing.assert_allclose(parts.mobility_times(B), mobility @ dense, rtol=0,
                                   atol=1e-12 * np.abs(mobility).max() * np.abs(dense).sum(axis=0).max())
        np.testing.assert_allclose(parts.derivative_times(B), derivative @ dense, rtol=0,
                                   atol=1e-12 * np.abs(derivative).max() * np.abs(dense).sum(axis=0).max())


@pytest.mark.parametrize("force_epsilon", [0.125, 0.3])
def test_the_flow_field_through_the_far_field_is_the_exact_flow_inside_its_corridor(straight, force_epsilon):
    rng = np.random.default_rng(13)
    exact, compressed, X, F = _exact_and_compressed(straight, force_epsilon, rng)
    inside = np.column_stack([rng.uniform(2.0, 28.0, 50), rng.uniform(-3.0, 3.0, 50)])
    outside = np.array([[15.0, 4.5], [1.0, 0.0]])
    u_exact = exact.velocity(exact.solve(40.0, X, F), np.concatenate([inside, outside]))
    flow = compressed.flow_field(40.0, X, F)
    assert compressed.far_field is not None
    # The exchange's tolerance (test above: the decomposition's 1e-10 amplified by the solve).
    np.testing.assert_allclose(flow(inside), u_exact[:50], rtol=0, atol=1e-8 * np.abs(u_exact).max())
    # A target the skeleton does not stand for the far points at gets the exact flow.
    np.testing.assert_allclose(flow(np.concatenate([inside, outside])), u_exact, rtol=0,
                               atol=1e-12 * np.abs(u_exact).max())
    assert np.abs(flow(inside) - u_exact[:50]).max() > 0.0  # the compressed path was taken, not the exact one


def test_the_compiled_system_is_numpy_s_to_round_off_and_solves_the_same_channel():
    R = 5.0
    walls = np.array([[[0.0, -R], [30.0, -R]], [[30.0, R], [0.0, R]]])
    built = {backend: ChannelStokeslets.from_walls(walls, 0.0, 30.0, R, wall_spacing=0.5, epsilon=0.25, mu=0.5,
                                                   pressure_inset=R / 2, backend=backend)
             for backend in ("numba", "numpy")}
    rows = {backend: channel._system_rows(np.arange(len(channel.points))) for backend, channel in built.items()}
    # The same entries but for the order of the kernel's floating-point operations (a few ulps of the
    # largest entry, the blob's value at a point itself).
    np.testing.assert_allclose(rows["numba"], rows["numpy"], rtol=0, atol=1e-14 * np.abs(rows["numpy"]).max())
    # The compiled kernel writes a strided view in place, as the system's rows ask.
    targets, sources = built["numba"].points[:7], built["numba"].points[3:40]
    out = np.zeros((2 * len(targets) + 1, 2 * len(sources) + 1))
    built["numba"].kernel_matrix(targets, sources, 0.25, out=out[:-1, :-1])
    expected = velocity_matrix(targets, sources, 0.25, 0.5)
    np.testing.assert_allclose(out[:-1, :-1], expected, rtol=0, atol=1e-14 * np.abs(expected).max())
    assert not out[-1].any() and not out[:, -1].any()
    # A blob of no physical size overflows as numpy's kernel does (the CLI's exit 2), not into NaN.
    for channel in built.values():
        with pytest.raises(OverflowError):
            channel.kernel_matrix(targets, sources, 1e300)
    points, forces = np.array([[8.0, 0.5], [20.0, -2.0]]), np.array([[5.0, 0.0], [0.0, -3.0]])
    a, b = (built[backend].solve(40.0, points, forces) for backend in ("numba", "numpy"))
    np.testing.assert_allclose(a.forces, b.forces, rtol=0, atol=1e-9 * np.abs(b.forces).max())
