"""The cell's right-hand side in a coarse channel: it moves downstream and stays inside."""

import numpy as np
import pytest

from comparisons import meshing
from comparisons.geometry import ChannelGeometry
from lagrangian import membrane
from lagrangian.adaptive import integrate_adaptive
from lagrangian.cell import CellModel, boundary_loop
from lagrangian.elasticity import CompressibleNeoHookean, ForceKernel
from lagrangian.rates import NetworkRates
from lagrangian.stokeslets import ChannelStokeslets


@pytest.fixture(scope="module")
def cell():
    geometry = ChannelGeometry()
    channel = ChannelStokeslets.from_walls(
        geometry.wall_segments(), geometry.x_inlet, geometry.x_outlet, geometry.half_height,
        wall_spacing=1.6, epsilon=1.6, mu=0.5, pressure_inset=11.0, wall_offset=0.48,
    )
    mesh = meshing.disk(8.0, 4.0)
    points = mesh.points + np.array([-22.0, 0.0])
    kernel = ForceKernel(mesh.triangles, mesh.n_nodes)
    loop = boundary_loop(points, mesh.boundary)
    model = CellModel(
        rates=NetworkRates(kernel, CompressibleNeoHookean(142.5, 285.0), 120.0),
        loop=loop, membrane_lengths=membrane.segment_lengths(points[loop]), xi=0.5 / 0.0067,
        gamma=400.0, k=1600.0, k_repulsive=19e3, delta_w=0.05, channel=channel, pressure_drop=190.0,
        wall_distance=geometry.wall_distance, contains=geometry.contains,
    )
    return model, points, geometry


def test_boundary_loop_is_counter_clockwise(cell):
    model, points, _ = cell
    loop_points = points[model.loop]
    x, y = loop_points.T
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0


def test_fluid_forces_of_a_free_cell_cancel(cell):
    """Away from the walls every force is internal: the network's, the membrane's."""
    model, points, _ = cell
    forces, _, _ = model.fluid_forces(points, points)
    # Internal forces sum to zero (Eq. 9's prestress and the tension are internal);
    # round-off of sums of ~1e3 pN/µm terms.
    np.testing.assert_allclose(forces.sum(axis=0), 0.0, atol=1e-9 * np.abs(forces).max())


def test_a_short_run_moves_the_cell_downstream_inside_the_channel(cell):
    model, points, geometry = cell
    final = {}
    stats = integrate_adaptive(model, np.stack([points, points]), np.array([0.0, 0.2]), scheme="bdf",
                               rtol=1e-3, atol=1e-3, dt_min=1e-9, on_output=lambda t, y: final.update(y=y))
    X = final["y"][0]
    # Independent estimate: a cell centred on the axis is carried at about the axial speed of the
    # undisturbed flow. For this channel and pressure drop that is u_max = 34.73 µm/s at the
    # inlet (the amplitude of its Poiseuille profile; the Taylor-Hood FEM, converged to 5e-7,
    # comparisons/scenes/channel_flow.py), so 0.2 s carry it about 6.9 µm. The estimate is good
    # to about 10 %: averaged over the disk, the profile 1 - y²/R² is 3 % slower (a²/4R²), and the
    # flow speeds up toward the step (the FEM's axis speed is 37.9 µm/s at x = -22, the cell's
    # centre, and 47 at x = -14, its front); the band is ±30 %. Measured 7.10 µm. A cell at
    # rest, or one driven by a third of the pressure drop (measured 2.24 µm), falls outside. The
    # mean shift of a free cell does not depend on the drag ξ (ξ/3: still inside).
    estimate = 34.73 * 0.2
    shift = X[:, 0].mean() - points[:, 0].mean()
    assert abs(shift / estimate - 1.0) < 0.3, shift
    assert np.all(geometry.contains(X[model.loop]))
    assert stats.n_accepted > 0


def test_the_cell_jacobian_has_the_stiffness_of_the_full_one(cell):
    from lagrangian.adaptive import finite_difference_jacobian

    model, points, _ = cell
    y = np.stack([points + np.array([0.3, 0.0]), points])  # strained: the network pushes back
    J_full = finite_difference_jacobian(model, 0.0, y, model(0.0, y), 1e-3, 1e-4)
    J_full = J_full.toarray() if hasattr(J_full, "toarray") else np.asarray(J_full)
    J = model.jacobian(0.0, y).toarray()
    # It drops the mobility's and the pressure-driven flow's change with position (smooth on the
    # cell's scale): measured 10 % in the Frobenius norm on this 28-node cell, the stiffest
    # eigenvalue -278.5 against -285.0 /s (2.3 %); the bands are three and four times that.
    assert np.linalg.norm(J - J_full) / np.linalg.norm(J_full) < 0.3
    stiffest, stiffest_full = np.linalg.eigvals(J).real.min(), np.linalg.eigvals(J_full).real.min()
    assert stiffest == pytest.approx(stiffest_full, rel=0.1)


def _with_relaxation(cell, name):
    from dataclasses import replace

    from lagrangian.rates import NetworkRates

    model, points, geometry = cell
    rates = model.rates
    rates = NetworkRates(rates.kernel, rates.law, rates.relaxation_time, relaxation=name)
    return replace(model, rates=rates), points, geometry


@pytest.mark.parametrize("relaxation", ["node", "element", "ucm"])
def test_difference_groups_reach_disjoint_outputs(cell, relaxation):
    model, _, _ = _with_relaxation(cell, relaxation)
    pattern = model._differences.pattern
    columns = np.concatenate(model._differences.groups)
    assert sorted(columns.tolist()) == list(range(pattern.shape[1]))
    for group in model._differences.groups:
        reached = np.concatenate([pattern.indices[pattern.indptr[j]:pattern.indptr[j + 1]] for j in group])
        assert len(reached) == len(set(reached.tolist()))  # no row reached twice within a group
    # A greedy colouring needs at most one colour more than the largest number of columns
    # a column overlaps with; on this 28-node disk that is well below one evaluation per
    # column (the bound of the node-by-node grouping this replaced: 0.6 of them).
    overlap = (pattern.T.astype(float) @ pattern.astype(float)).tocsr()
    assert len(model._differences.groups) <= np.diff(overlap.indptr).max()
    assert len(model._differences.groups) <= 0.6 * pattern.shape[1]


@pytest.mark.parametrize("relaxation", ["node", "element", "ucm"])
def test_grouped_differences_give_the_column_by_column_jacobian(cell, relaxation):
    """Bit for bit, with a membrane node inside the repulsion layer and a strained network."""
    model, points, geometry = _with_relaxation(cell, relaxation)
    layout = model.rates.relaxation
    rng = np.random.default_rng(4)
    X = points + 0.2 * rng.normal(size=points.shape)
    top = model.loop[np.argmax(X[model.loop, 1])]
    X[top, 1] = geometry.half_height - 0.02  # 0.02 µm from the top wall: repulsion on
    y = layout.pack(X, layout.initial(points))
    n = len(X)
    forces, density, rate = model.fluid_forces(*layout.unpack(y))
    base = np.concatenate([forces.ravel(), density.ravel(), rate.ravel()])
    v = y.ravel()
    steps = np.sqrt(np.finfo(float).eps) * np.maximum(np.abs(v), 1.0)
    columns = np.empty((base.size, v.size))
    for j in range(v.size):
        w = v.copy()
        w[j] += steps[j]
        f, d, r = model.fluid_forces(*layout.unpack(w))
        columns[:, j] = (np.concatenate([f.ravel(), d.ravel(), r.ravel()]) - base) / steps[j]
    assert geometry.wall_distance(X[[top]])[0][0] < model.delta_w  # the repulsion is in it

    def local(v):
        return np.concatenate([np.ravel(part) for part in model.fluid_forces(*layout.unpack(v))])

    np.testing.assert_array_equal(model._differences(local, y).toarray(), columns)
    interior = np.repeat(~np.isin(np.arange(n), model.loop), 2)
    dU = model.channel.mobility(X, single=True) @ columns[: 2 * n]
    dU[interior] += columns[2 * n: 4 * n][interior] / model.xi
    J = model.jacobian(0.0, y)
    np.testing.assert_array_equal(J.sparse.toarray(), columns[4 * n:])
    # The product with the mobility runs over the stored entries only, in another order than
    # the dense one: round-off of sums of a few hundred terms.
    np.testing.assert_allclose(J.dense, dU, rtol=0, atol=1e-12 * np.abs(dU).max())



def test_the_jacobian_keeps_its_mobility_until_a_node_has_moved_mobility_refresh(cell):
    from dataclasses import replace

    base, points, _ = cell
    model = replace(base, mobility_refresh=1.0)
    layout = model.rates.relaxation
    y = layout.pack(points, layout.initial(points))
    first = model.jacobian(0.0, y)
    near = layout.pack(points + np.array([0.6, 0.0]), layout.initial(points))
    second = model.jacobian(0.0, near)  # every node 0.6 µm on: the same mobility
    assert model.n_mobilities == 1
    far = layout.pack(points + np.array([1.2, 0.0]), layout.initial(points))
    third = model.jacobian(0.0, far)
    assert model.n_mobilities == 2
    fresh = replace(base, mobility_refresh=0.0)
    # The fresh one is the third state's.
    np.testing.assert_array_equal(third.dense, fresh.jacobian(0.0, far).dense)
    # The reused one is the first state's mobility times the second state's force differences:
    # with the nodes' own mobility (no spreading, no closure to project) the dense rows are
    # M dF + P_int dD / ξ, linear in M, so it is the fresh Jacobian at ``near`` with its mobility
    # swapped.  Only "differs from the fresh one" would pass with any other wrong mobility.
    strategy, m = model.membrane, 2 * model.membrane.n_sources
    assert strategy.spreading_matrix(points) is None and strategy.closure_direction(points, None) is None

    def local(v):
        return np.concatenate([np.ravel(part) for part in fresh.fluid_forces(*layout.unpack(v), 0.0)])

    dF = fresh._differences(local, near)[:m]
    mobility_first, mobility_near = (base.channel.mobility(strategy.sources(X), single=True)
                                     for X in (points, points + np.array([0.6, 0.0])))
    expected = fresh.jacobian(0.0, near).dense + (mobility_first - mobility_near) @ dF
    # The same single-precision mobilities, summed in another order: round-off only (measured
    # 8e-16 of the norm), against the mobility's change over 0.6 µm (measured 6e-3 of it).
    assert np.linalg.norm(second.dense - expected) < 1e-9 * np.linalg.norm(expected)
    assert np.linalg.norm((mobility_first - mobility_near) @ dF) > 1e-4 * np.linalg.norm(expected)
    assert first.shape == second.shape == third.shape


@pytest.mark.parametrize("name", ["segments", "segments+traction", "segments+correction", "nodes+traction"])
def test_the_jacobian_of_a_membrane_strategy_is_its_mobility_times_the_source_forces(cell, name):
    """Bit for bit differences at the sources; then ``Eᵀ M`` times them, projected by the closure."""
    from dataclasses import replace

    from lagrangian.spreading import make_membrane

    base, points, geometry = cell
    model = replace(base, membrane=make_membrane(name, base.loop, len(points), points=3), mobility_refresh=0.0)
    layout = model.rates.relaxation
    rng = np.random.default_rng(6)
    X = points + 0.2 * rng.normal(size=points.shape)
    top = model.loop[np.argmax(X[model.loop, 1])]
    X[top, 1] = geometry.half_height - 0.02  # the repulsion on
    y = layout.pack(X, layout.initial(points))
    v = y.ravel()

    def local(w):
        return np.concatenate([np.ravel(part) for part in model.fluid_forces(*layout.unpack(w))])

    base_value = local(v)
    steps = np.sqrt(np.finfo(float).eps) * np.maximum(np.abs(v), 1.0)
    columns = np.empty((base_value.size, v.size))
    for j in range(v.size):
        w = v.copy()
        w[j] += steps[j]
        columns[:, j] = (local(w) - base_value) / steps[j]
    # The sources' reach (their nodes' and those nodes' lengths) bounds every column.
    np.testing.assert_array_equal(model._differences(local, y).toarray(), columns)
    strategy, n, m = model.membrane, len(X), 2 * model.membrane.n_sources
    E = strategy.spreading_matrix(X)
    mobility = model.channel.mobility(strategy.sources(X), single=True)
    gathered = mobility if E is None else E.T @ mobility
    dU = gathered @ columns[:m]
    g = strategy.pressure_load(X).ravel()
    if name.endswith("traction"):
        flow = gathered @ strategy.spread(X, g.reshape(-1, 2)).ravel()
        dU -= np.outer(flow, g @ dU) / (g @ flow)
    elif name.endswith("correction"):
        normals = strategy.normals(X).ravel()
        dU -= np.outer(normals, g @ dU) / (g @ normals)
    interior = np.repeat(~np.isin(np.arange(n), model.loop), 2)
    dU[interior] += columns[m: m + 2 * n][interior] / model.xi
    J = model.jacobian(0.0, y)
    # The gathered mobility by the adjoint solve against E^T times the mobility, both in single
    # precision (the mobility's own test: 1e-4), and the products in another order.
    assert np.linalg.norm(J.dense - dU) / np.linalg.norm(dU) < 1e-4
    if "+" in name:  # the closure's projection: the Jacobian keeps dA/dt = g·U stationary
        assert np.abs(g @ J.dense).max() < 1e-9 * np.abs(J.dense).max()
