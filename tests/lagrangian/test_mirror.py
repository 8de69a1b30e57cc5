"""The walls' system factorised by its mirror symmetry (lagrangian.mirror): the same solves, columns
and exchange as one LU of the whole system, and the whole LU wherever the symmetry is missing."""

from __future__ import annotations

import numpy as np
import pytest

from lagrangian.mirror import DenseFactor, MirrorFactor, MirrorSymmetry, mirror_pairing
from lagrangian.stokeslets import ChannelStokeslets


def _stepped(wall_spacing: float, mirror: bool = True) -> ChannelStokeslets:
    """The scenes' stepped channel with walls ``wall_spacing`` apart (ε = h, offset 0.3 ε)."""
    from comparisons.scenes.channel_flow import ChannelParams

    p = ChannelParams(wall_spacing=wall_spacing)
    g = p.geometry
    return ChannelStokeslets.from_walls(g.wall_segments(), g.x_inlet, g.x_outlet, g.half_height,
                                        wall_spacing=wall_spacing, epsilon=p.epsilon, mu=p.mu,
                                        pressure_inset=p.pressure_inset, wall_offset=0.3 * p.epsilon,
                                        mirror=mirror)


def _reflection(channel: ChannelStokeslets, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The unknowns' permutation and signs of ``R`` (lagrangian.mirror's module doc)."""
    n = channel.n_unknowns
    image = np.append((2 * sigma[:, None] + np.arange(2)).ravel(), n - 1)
    sign = np.append(np.tile([1.0, -1.0], len(sigma)), 1.0)
    return image, sign


@pytest.fixture(scope="module")
def pair() -> tuple[ChannelStokeslets, ChannelStokeslets]:
    """The same channel (wall spacing 1.1 µm: 40 steps across the inlet, one point on the axis) factorised both ways, the dense one on the mirror
    one's snapped points, so that both factor the same system."""
    mirrored = _stepped(1.1)
    dense = _stepped(1.1, mirror=False)
    dense.points = mirrored.points
    dense._factor = DenseFactor(dense._system_rows(np.arange(len(dense.points))))
    return mirrored, dense


def test_the_stepped_channel_is_mirrored_and_its_snapped_system_commutes_with_the_reflection_exactly(pair):
    mirrored, _ = pair
    assert isinstance(mirrored._factor, MirrorFactor)
    sigma = mirror_pairing(mirrored.points, mirrored.epsilons)
    assert sigma is not None
    # The inlet and outlet lines of this spacing have a point on the axis: the self-mirrored branch.
    assert np.count_nonzero(sigma == np.arange(len(sigma))) == 2
    A = mirrored._system_rows(np.arange(len(mirrored.points)))
    image, sign = _reflection(mirrored, sigma)
    reflected = sign[:, None] * A[np.ix_(image, image)] * sign[None, :]
    # R A R = A to the bit in the kernel's rows: the snapped points' offsets are exact mirror images
    # (module doc); the mean-pressure row to its round-off (its Gauss points are mirrored to it).
    np.testing.assert_array_equal(reflected[:-1], A[:-1])
    np.testing.assert_allclose(reflected[-1], A[-1], rtol=0, atol=4 * np.finfo(float).eps * np.abs(A[-1]).max())


def test_the_mirror_factor_solves_as_one_lu_of_the_whole_system(pair):
    mirrored, dense = pair
    b = np.random.default_rng(0).normal(size=(mirrored.n_unknowns, 3))
    for trans in (False, True):
        z, reference = mirrored._factor.solve(b, trans=trans), dense._factor.solve(b, trans=trans)
        # Two factorisations of one system of condition number ~1e5: round-off times that
        # (measured 8e-12 at 2,157 unknowns, 3e-11 at 8,585).
        np.testing.assert_allclose(z, reference, rtol=0, atol=1e-9 * np.abs(reference).max())
        # Single precision: the rounded factors' own error, as the dense factor's (both 1e-4 to
        # 1e-2 of the largest entry on random right-hand sides, the condition number times 6e-8).
        single = mirrored._factor.solve(b, trans=trans, single=True)
        assert single.dtype == np.float32
        dense_single = dense._factor.solve(b, trans=trans, single=True)
        assert np.abs(single - z).max() <= 3.0 * np.abs(dense_single - reference).max()


def test_the_mirror_factor_s_columns_are_the_inverse_s_for_paired_unpaired_and_axis_unknowns(pair):
    mirrored, dense = pair
    sigma = mirror_pairing(mirrored.points, mirrored.epsilons)
    axis = int(np.flatnonzero(sigma == np.arange(len(sigma)))[0])
    # A pair of mirror unknowns, one unknown without its image, both of an axis point, and u_max's.
    rows = np.array([4, 2 * sigma[2], 7, 2 * axis, 2 * axis + 1, mirrored.n_unknowns - 1])
    reference = dense._factor.columns(rows)
    np.testing.assert_allclose(mirrored._factor.columns(rows), reference, rtol=0,
                               atol=1e-9 * np.abs(reference).max())  # as the solves


def test_the_far_field_built_through_either_factor_gives_the_same_exchange(pair):
    mirrored, dense = pair
    corridor = (-14.0, 14.0, -6.0, 6.0)
    for channel in pair:
        channel.compress_far_field(corridor, 8.0, 1e-10)
    rng = np.random.default_rng(2)
    X = np.column_stack([rng.uniform(-10.0, 10.0, 20), rng.uniform(-5.0, 5.0, 20)])
    F = rng.normal(size=X.shape)
    U, _ = mirrored.velocity_at_forces(190.0, X, F)
    V, _ = dense.velocity_at_forces(190.0, X, F)
    assert mirrored.far_field.covers(X) and mirrored.far_field.rank == dense.far_field.rank
    # Both within the decomposition's tolerance of the exact exchange (1e-8, tests of stokeslets).
    np.testing.assert_allclose(U, V, rtol=0, atol=1e-8 * np.abs(V).max())


def test_a_channel_without_the_symmetry_takes_one_lu_of_the_whole_system():
    R = 3.0
    walls = np.array([[[0.0, -R], [12.0, -R]], [[12.0, R + 0.5], [0.0, R + 0.5]]])  # top wall higher
    channel = ChannelStokeslets.from_walls(walls, 0.0, 12.0, R, wall_spacing=0.5, epsilon=0.5, mu=0.5,
                                           pressure_inset=R / 2)
    assert isinstance(channel._factor, DenseFactor)
    # Mirror points whose blobs differ are not mirror images either.
    points = np.array([[0.0, 1.0], [0.0, -1.0], [1.0, 0.0]])
    assert mirror_pairing(points, np.array([0.1, 0.1, 0.2])) is not None
    assert mirror_pairing(points, np.array([0.1, 0.2, 0.2])) is None
    assert mirror_pairing(points + [0.0, 1e-6], np.full(3, 0.1)) is None
    assert mirror_pairing(np.zeros((0, 2)), np.zeros(0)) is None


def test_the_symmetric_and_antisymmetric_bases_split_the_unknowns_orthonormally(pair):
    mirrored, _ = pair
    sigma = mirror_pairing(mirrored.points, mirrored.epsilons)
    symmetry = MirrorSymmetry(sigma, mirrored.points, mirrored.epsilons)
    Q = np.hstack([symmetry.basis_s.toarray(), symmetry.basis_a.toarray()])
    np.testing.assert_allclose(Q.T @ Q, np.eye(mirrored.n_unknowns), rtol=0, atol=1e-15)
    image, sign = _reflection(mirrored, sigma)
    # R Q_s = Q_s and R Q_a = -Q_a.
    s, a = symmetry.basis_s.toarray(), symmetry.basis_a.toarray()
    np.testing.assert_allclose(sign[:, None] * s[image], s, rtol=0, atol=1e-15)
    np.testing.assert_allclose(sign[:, None] * a[image], -a, rtol=0, atol=1e-15)
