"""The far field's window around the cell and its tiles (lagrangian.far_field): the corridor's exchange
to the decomposition's tolerance, kept by the cell while its sources stay inside; a tile chosen by the
sources alone."""

from __future__ import annotations

import numpy as np
import pytest

from lagrangian.far_field import TILES_PER_WIDTH, WINDOW_DISTANCE, FarFieldExchange
from lagrangian.stokeslets import ChannelStokeslets


def _channel(force_epsilon: float) -> ChannelStokeslets:
    """A straight channel 2R = 10, length 30, its walls near a corridor |y| <= 4.5 and its inlet
    and outlet lines far from it."""
    R = 5.0
    walls = np.array([[[0.0, -R], [30.0, -R]], [[30.0, R], [0.0, R]]])
    channel = ChannelStokeslets.from_walls(walls, 0.0, 30.0, R, wall_spacing=0.25, epsilon=0.125, mu=0.5,
                                           pressure_inset=R / 2, force_epsilon=force_epsilon)
    channel.compress_far_field((2.0, 28.0, -4.5, 4.5), 1.0, 1e-10)
    return channel


def _cluster(rng: np.random.Generator, n: int = 9) -> tuple[np.ndarray, np.ndarray]:
    """Forces in a box 4 µm long at the corridor's upstream end: the walls past x = 14 are more
    than WINDOW_DISTANCE from its window."""
    X = np.column_stack([rng.uniform(4.0, 8.0, n), rng.uniform(-3.0, 3.0, n)])
    return X, rng.normal(size=X.shape)


@pytest.mark.parametrize("force_epsilon", [0.125, 0.3])  # one ε for all, and the cell's own
def test_a_window_s_flow_jacobian_is_the_corridor_s_to_the_decomposition_s_tolerance(force_epsilon):
    import scipy.sparse as sp

    channel = _channel(force_epsilon)
    X, F = _cluster(np.random.default_rng(3))
    gather = sp.random(10, X.size, density=0.3, random_state=1, format="csr")
    corridor = channel.flow_jacobian_parts(40.0, X, F, gather)
    parent = channel.far_field_for(X)
    inner = parent.window(X, 1.0)
    window = channel.flow_jacobian_parts(40.0, X, F, gather, inner)
    # The window is smaller: most of the corridor's entries are its far ones (measured: 325 entries
    # of the corridor's 604 remain, the skeleton of so short a channel being a large share).
    assert inner is not parent and inner.covers(X) and inner.n_far > inner.n_near
    assert len(inner.take) < 0.6 * len(parent.take) and window.walls.shape[1] == len(inner.take) + 1
    for a, b in ((corridor.mobility_times(), window.mobility_times()),
                 (corridor.derivative_times(), window.derivative_times()), (corridor.velocity, window.velocity)):
        # The decomposition's 1e-10 on the kernel's rows, amplified by the corridor's T (measured
        # 2e-11 to 3e-10 of the largest entry; the stokeslets tests hold the corridor's exchange
        # to 1e-8 of the exact one).
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-8 * np.abs(a).max())
        # And not the same matrix by accident: the window's products do differ in the last digits.
        assert np.abs(b - a).max() > 0.0


def test_a_window_with_no_entry_far_from_it_is_the_corridor_itself():
    channel = _channel(0.125)
    rng = np.random.default_rng(5)
    # Forces spread over the whole corridor: no entry is WINDOW_DISTANCE from their box.
    assert WINDOW_DISTANCE > 2.0  # the inlet and outlet lines' gap to the corridor
    X = np.column_stack([np.linspace(2.5, 27.5, 12), rng.uniform(-3.0, 3.0, 12)])
    far = channel.far_field_for(X)
    assert isinstance(far, FarFieldExchange) and far.window(X, 1.0) is far


def test_the_cell_keeps_its_window_while_its_sources_stay_inside_and_its_jacobian_is_the_corridor_s(
        monkeypatch):
    from dataclasses import replace

    from comparisons.scenes.channel import CellChannelParams, build

    # So coarse a cell would not pay for a window (WINDOW_MIN_FLOP): make one all the same.
    monkeypatch.setattr("lagrangian.far_field.WINDOW_MIN_FLOP", 0.0)

    p = CellChannelParams(mesh_size=3.0, wall_spacing=1.6)
    setup = build(p)
    model, y = setup.model, setup.y0
    J = model.jacobian(0.0, y)
    assert model.n_windows == 1
    model.jacobian(0.0, y)
    assert model.n_windows == 1  # the same sources: the same window
    relaxation = model.rates.relaxation
    X, reference = relaxation.unpack(y)
    moved = relaxation.pack(X + np.array([0.5 * p.jacobian_window, 0.0]), reference)
    model.jacobian(0.0, moved)
    assert model.n_windows == 1  # moved less than the pad: still inside
    model.jacobian(0.0, relaxation.pack(X + np.array([3.0 * p.jacobian_window, 0.0]), reference))
    assert model.n_windows == 2
    corridor = build(replace(p, jacobian_window=0.0)).model
    K = corridor.jacobian(0.0, y)
    assert corridor.n_windows == 0
    # The decomposition's tolerance on the flow part, over the Jacobian's round-off floor: two
    # factorisations of the same exact system (lagrangian.mirror's and one LU of the whole), or
    # the points moved by 1e-14 µm, give Jacobians 7e-9 of the largest entry apart on this
    # channel (the walls' response nearly cancels the free-space flow near a wall, and the
    # system's condition number amplifies round-off).  The window measured 6e-9 to 1.5e-8 from
    # the corridor; the rest of the Jacobian is the same code.
    np.testing.assert_allclose(J.dense, K.dense, rtol=0, atol=5e-8 * np.abs(K.dense).max())
    assert (J.sparse != K.sparse).nnz == 0


def test_the_paper_s_cell_makes_no_window_its_jacobian_s_products_being_too_small_to_pay_for_one():
    from comparisons.scenes.channel import CellChannelParams, build

    setup = build(CellChannelParams())
    model = setup.model
    model.jacobian(0.0, setup.y0)
    far = model.channel.far_field_for(model.membrane.sources(model.rates.relaxation.unpack(setup.y0)[0]))
    assert far is not None and model.jacobian_window > 0.0 and model.n_windows == 0
    assert not far.window_pays(2 * model.rates.relaxation.n_nodes)


#: A tile on the test channel: 8 µm, starting every 2 µm, so that the cluster's 4 µm box (x in 4-8)
#: lies in the one from 4 to 12, whose walls past x = 16 are far from it.
TILE = 8.0


@pytest.mark.parametrize("force_epsilon", [0.125, 0.3])
def test_a_tile_s_exchange_is_the_corridor_s_to_the_decomposition_s_tolerance(force_epsilon):
    channel = _channel(force_epsilon)
    X, F = _cluster(np.random.default_rng(3))
    corridor = channel.far_field_for(X)
    tile = corridor.tile(X, TILE)
    assert tile is not corridor and tile.covers(X) and len(tile.take) < 0.8 * len(corridor.take)
    U, solution = channel.velocity_at_forces(40.0, X, F)
    U_tile, solution_tile = channel.velocity_at_forces(40.0, X, F, tile)
    # As the window's test: 1e-10 on the rows, amplified by T (measured 1e-10 to 1e-9 of the largest
    # velocity), and not the same numbers by accident.
    np.testing.assert_allclose(U_tile, U, rtol=0, atol=1e-8 * np.abs(U).max())
    assert np.abs(U_tile - U).max() > 0.0
    assert solution_tile.u_max == pytest.approx(solution.u_max, rel=1e-8)
    # The view a membrane strategy takes as its fluid gives the same numbers.
    through = channel.through(tile)
    np.testing.assert_array_equal(through.velocity_at_forces(40.0, X, F)[0], U_tile)
    sets = np.stack([F, 2.0 * F])
    np.testing.assert_array_equal(through.velocity_at_force_sets([40.0, 0.0], X, sets),
                                  channel.velocity_at_force_sets([40.0, 0.0], X, sets, tile))


def test_the_tile_depends_on_the_sources_alone_whatever_was_built_before():
    X, F = _cluster(np.random.default_rng(3))
    first, second = _channel(0.125), _channel(0.125)
    # The second channel builds a tile elsewhere first: the cluster's tile is still the same bits.
    assert second.far_field_for(X).tile(X + [12.0, 0.0], TILE) is not None
    a, b = (c.velocity_at_forces(40.0, X, F, c.far_field_for(X).tile(X, TILE))[0] for c in (first, second))
    np.testing.assert_array_equal(a, b)
    corridor = first.far_field_for(X)
    tile = corridor.tile(X, TILE)
    # Kept: moved within the tile (its rear still past the tile's start) it is the same object, moved
    # a tile's step downstream it is the next one.
    step = TILE / TILES_PER_WIDTH
    assert corridor.tile(X + [0.1, 0.0], TILE) is tile and corridor.tile(X + [step, 0.0], TILE) is not tile


def test_sources_longer_than_a_tile_or_outside_the_corridor_get_none():
    corridor = _channel(0.125).far_field_for(_cluster(np.random.default_rng(3))[0])
    x0 = corridor.corridor[0]
    # A tile holds anything up to (1 - 1/TILES_PER_WIDTH) of its width, whatever its position.
    longest = TILE * (1.0 - 1.0 / TILES_PER_WIDTH)
    for start in np.linspace(x0, x0 + 5.0, 11):
        assert corridor.tile(np.array([[start, 0.0], [start + longest, 1.0]]), TILE) is not None
    assert corridor.tile(np.array([[x0 + 0.1, 0.0], [x0 + 0.1 + TILE, 1.0]]), TILE) is None
    assert corridor.tile(np.array([[x0 - 0.5, 0.0], [x0 + 1.0, 1.0]]), TILE) is None


def test_the_cell_s_right_hand_side_and_jacobian_through_its_tile_are_the_corridor_s():
    from dataclasses import replace

    from comparisons.scenes.channel import CellChannelParams, build

    p = CellChannelParams(mesh_size=3.0, wall_spacing=1.6)
    tiled, corridor = build(p).model, build(replace(p, far_field_tile=0.0)).model
    y = build(p).y0
    sources = tiled.membrane.sources(tiled.rates.relaxation.unpack(y)[0])
    far = tiled.channel.far_field_for(sources)
    assert tiled.far_field_tile_of(sources) not in (None, far) and corridor.far_field_tile_of(sources) is None
    f, g = tiled(0.0, y), corridor(0.0, y)
    # The tile's tolerance on the flow, as above; the reference rates are the same code.
    np.testing.assert_allclose(f, g, rtol=0, atol=1e-8 * np.abs(g).max())
    assert np.abs(f - g).max() > 0.0
    # The Jacobian's flow part goes through the tile too on walls where a window does not pay (as the
    # window's test above, 5e-8 of the largest entry over the Jacobian's own round-off floor).
    J, K = tiled.jacobian(0.0, y), corridor.jacobian(0.0, y)
    np.testing.assert_allclose(J.dense, K.dense, rtol=0, atol=5e-8 * np.abs(K.dense).max())


def _far_rows(n_far: int = 900, n_samples: int = 300) -> np.ndarray:
    """Kernel rows of wall points 3 to 6 µm from a box, seen from samples inside it: smooth there,
    of numerical rank far below either size (the far field's decomposition's matrices)."""
    from lagrangian.stokeslets import velocity_matrix

    rng = np.random.default_rng(11)
    far = np.column_stack([rng.uniform(-6.0, 6.0, n_far // 2), rng.choice([-6.0, 6.0], n_far // 2)])
    samples = rng.uniform(-3.0, 3.0, (n_samples // 2, 2))
    return velocity_matrix(far, samples, 0.1, 1.0)


@pytest.mark.parametrize("tolerance", [1e-6, 1e-10])
def test_the_skeleton_interpolates_the_rows_to_its_tolerance_at_their_numerical_rank(tolerance):
    from lagrangian.far_field import _skeleton

    rows = _far_rows()
    skeleton, interpolation = _skeleton(rows, tolerance)
    singular = np.linalg.svd(rows, compute_uv=False)
    rank = int(np.count_nonzero(singular > tolerance * singular[0]))
    # The skeleton's rows are interpolated by themselves, exactly.
    np.testing.assert_array_equal(interpolation[skeleton], np.eye(len(skeleton)))
    # Its error, in the spectral norm relative to the rows': the pivoted QR's diagonal bounds the
    # remainder's norm to within a factor of the rank-revealing bound, small in practice (measured
    # 1.1e-10 and 9e-7 here); ten times the tolerance leaves room for that factor.
    error = np.linalg.norm(interpolation @ rows[skeleton] - rows, 2) / singular[0]
    assert error <= 10.0 * tolerance
    # No rank wasted: at most a third over the singular values' count (the pivots' diagonal falls
    # more slowly than the singular values: measured 78 against 73 and 46 against 41 here).
    assert rank <= len(skeleton) <= 1.34 * rank + 2
    # Seeded: the same skeleton and interpolation, to the bit, every time.
    again = _skeleton(rows, tolerance)
    np.testing.assert_array_equal(again[0], skeleton)
    np.testing.assert_array_equal(again[1], interpolation)
