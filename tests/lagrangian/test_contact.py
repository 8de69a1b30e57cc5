"""The walls' contact (lagrangian.contact): the barrier's derivatives, its bound, its admissible set."""

import math

import numpy as np
import pytest

from comparisons.geometry import ChannelGeometry
from lagrangian.contact import (
    BARRIER_STIFFNESS_RATIO, BarrierContact, SegmentPoints, barrier, make_contact, node_tangents, penetration,
    point_segment_distance,
)

K_REP, DELTA_W = 19e3, 0.05  # Table 1


def pressed_membrane(geometry: ChannelGeometry, gap: float, n: int = 30, q: int = 4, shift=(1.0, 0.0)):
    """A circle of 30 nodes wider than the narrow section, moved along ``shift`` until its points' smallest
    gap to the walls is ``gap``: it then touches the entrance's corners (rounded or sharp)."""
    theta = 2.0 * np.pi * np.arange(n) / n
    B0 = np.column_stack([-9.0 + 8.0 * np.cos(theta), 0.5 + 8.0 * np.sin(theta)])
    points, direction = SegmentPoints(n, q), np.asarray(shift, dtype=float)
    corners = geometry.protruding_vertices()[0]

    def clearance(B):
        # The barrier's distances: the points to the walls and the walls' corners to the segments.
        P = points.points(B)
        if penetration(B, points, geometry.contains, geometry.wall_distance, geometry.outline()[0]) >= 0.0:
            return -1.0
        e = np.roll(P, -1, axis=0) - P
        w = corners[:, None, :] - P[None]
        u = np.clip(np.einsum("vpk,pk->vp", w, e) / np.einsum("pk,pk->p", e, e), 0.0, 1.0)
        return min(geometry.wall_distance(P)[0].min(), np.linalg.norm(w - u[..., None] * e, axis=-1).min())

    lo, hi = 0.0, 5.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if clearance(B0 + mid * direction) > gap:
            lo = mid
        else:
            hi = mid
    B = B0 + lo * direction
    return B, points, np.hypot(*(np.roll(B, -1, axis=0) - B).T)


def nodal_gradient_and_hessian(contact: BarrierContact, B: np.ndarray, wall):
    forces, stiffness = contact.point_forces(B, wall, stiffness=True)
    points = contact.segment_points
    return -np.ravel(points.to_nodes(forces)), (points.interpolation.T @ stiffness @ points.interpolation).toarray()


@pytest.mark.parametrize("corner_radius", [2.0, 0.0])
def test_the_barrier_force_and_stiffness_are_the_energy_s_exact_derivatives(corner_radius):
    g = ChannelGeometry(corner_radius=corner_radius)
    B, points, lengths = pressed_membrane(g, 0.02)
    contact = BarrierContact(K_REP, DELTA_W, points, lengths, g.protruding_vertices())
    gradient, hessian = nodal_gradient_and_hessian(contact, B, g.wall_contact)
    x0, h = B.ravel(), 1e-7
    fd_gradient, fd_hessian = np.zeros_like(x0), np.zeros((x0.size, x0.size))
    for i in range(x0.size):
        e = np.zeros_like(x0)
        e[i] = h
        plus, minus = (x0 + e).reshape(-1, 2), (x0 - e).reshape(-1, 2)
        fd_gradient[i] = (contact.energy(plus, g.wall_contact) - contact.energy(minus, g.wall_contact)) / (2 * h)
        fd_hessian[:, i] = (nodal_gradient_and_hessian(contact, plus, g.wall_contact)[0]
                            - nodal_gradient_and_hessian(contact, minus, g.wall_contact)[0]) / (2 * h)
    assert np.abs(gradient).max() > 1.0  # the membrane is in contact: something to check
    # Central differences at h = 1e-7 µm on a barrier whose scale is d = 0.02 µm: truncation
    # (h/d)² ~ 1e-11 and round-off ~ eps·E/h ~ 1e-8 relative; measured 3e-9 and 5e-9.
    assert np.linalg.norm(gradient - fd_gradient) <= 1e-6 * np.linalg.norm(fd_gradient)
    assert np.linalg.norm(hessian - fd_hessian) <= 1e-6 * np.linalg.norm(fd_hessian)
    assert np.allclose(hessian, hessian.T, rtol=0, atol=1e-9 * np.abs(hessian).max())


@pytest.mark.parametrize("corner_radius", [2.0, 0.0])
def test_the_frictionless_barrier_pushes_along_the_membrane_s_normals_only(corner_radius):
    g = ChannelGeometry(corner_radius=corner_radius)
    B, points, lengths = pressed_membrane(g, 0.02)
    barrier_, frictionless = (make_contact(name, K_REP, DELTA_W, points, lengths, g.protruding_vertices())
                              for name in ("barrier", "frictionless"))
    raw = barrier_.nodal_forces(B, barrier_.point_forces(B, g.wall_contact)[0])
    forces = frictionless.nodal_forces(B, frictionless.point_forces(B, g.wall_contact)[0])
    tau, _ = node_tangents(B)
    normal = tau @ np.array([[0.0, 1.0], [-1.0, 0.0]])
    along = np.einsum("jk,jk->j", raw, tau)
    # The barrier's own nodal forces slide the membrane at the corner's contact (what is removed).
    assert np.abs(along).max() > 0.05 * np.abs(raw).max()
    # Round-off of a projection of forces of order max|F|.
    assert np.abs(np.einsum("jk,jk->j", forces, tau)).max() <= 1e-12 * np.abs(raw).max()
    assert np.allclose(np.einsum("jk,jk->j", forces, normal), np.einsum("jk,jk->j", raw, normal),
                       rtol=0, atol=1e-12 * np.abs(raw).max())


@pytest.mark.parametrize("name", ["barrier", "frictionless"])
@pytest.mark.parametrize("corner_radius", [2.0, 0.0])
def test_the_contact_s_nodal_derivative_is_the_finite_difference_of_its_nodal_forces(name, corner_radius):
    g = ChannelGeometry(corner_radius=corner_radius)
    B, points, lengths = pressed_membrane(g, 0.02)
    contact = make_contact(name, K_REP, DELTA_W, points, lengths, g.protruding_vertices())

    def nodal(X):
        return contact.nodal_forces(X, contact.point_forces(X, g.wall_contact)[0]).ravel()

    x0, h = B.ravel(), 1e-7
    fd = np.column_stack([(nodal((x0 + h * e).reshape(-1, 2)) - nodal((x0 - h * e).reshape(-1, 2))) / (2 * h)
                          for e in np.eye(x0.size)])
    derivative = contact.nodal_derivative(B, g.wall_contact).toarray()
    assert np.abs(fd).max() > 1.0  # in contact: something to check
    # As the energy test above: truncation (h/d)² ~ 1e-11, round-off ~ eps·F/h ~ 1e-8 relative.
    assert np.linalg.norm(derivative - fd) <= 1e-6 * np.linalg.norm(fd)


def test_the_barrier_is_c2_at_its_range_and_unbounded_as_the_gap_closes():
    b, b1, b2 = barrier(np.array([DELTA_W, DELTA_W * (1 - 1e-9)]), DELTA_W)
    assert np.all(np.abs(b) < 1e-20) and np.all(np.abs(b1) < 1e-9) and np.all(np.abs(b2) < 1e-6)
    # b' ≈ -d̂²/d as d -> 0: the force per length needs d ~ κ d̂²/p to hold a load p.
    d = np.array([1e-4, 1e-6, 1e-8])
    _, b1, _ = barrier(d, DELTA_W)
    assert np.allclose(-b1 * d / DELTA_W**2, 1.0, rtol=0.03)
    # κ matches Eq. 60's force at δ_w/2 (module doc).
    _, half, _ = barrier(np.array([0.5 * DELTA_W]), DELTA_W)
    assert BARRIER_STIFFNESS_RATIO * K_REP * -half[0] == pytest.approx(K_REP * 0.5 * DELTA_W, rel=1e-12)


def test_point_segment_distance_has_the_gradient_of_its_value():
    rng = np.random.default_rng(7)
    for _ in range(20):
        v, a, b = rng.normal(size=(3, 2))
        d, grad, _ = point_segment_distance(v, a, b)
        x, h = np.concatenate([a, b]), 1e-6
        fd = [(point_segment_distance(v, *(x + h * e).reshape(2, 2))[0]
               - point_segment_distance(v, *(x - h * e).reshape(2, 2))[0]) / (2 * h) for e in np.eye(4)]
        # Smooth in (a, b) away from the switch between an end and the interior (probability 0 here).
        assert np.allclose(grad, fd, atol=1e-7), (d, grad, fd)


def test_a_state_with_a_wall_corner_inside_the_membrane_is_not_admissible():
    # Sharp corners: the corner (0, 6.3) between two membrane points that both stay in the fluid.
    g = ChannelGeometry(corner_radius=0.0)
    B, points, lengths = pressed_membrane(g, 0.02)
    contact = make_contact("barrier", K_REP, DELTA_W, points, lengths, g.protruding_vertices())
    contact.bind(g.wall_contact)
    vertices = g.outline()[0]
    assert contact.admissible(B, g.contains, vertices)
    assert penetration(B, points, g.contains, g.wall_distance, vertices) == pytest.approx(-0.02, rel=1e-6)
    corner = np.array([0.0, 0.5 * g.narrow_width])
    j = int(np.argmin(np.linalg.norm(B - corner, axis=1)))
    pierced = B.copy()
    # Node j moved past the corner, into the narrow section, just off its wall: every point stays in
    # the fluid, and the corner is inside the membrane polygon.
    pierced[j] = corner + np.array([0.3, -0.1])
    assert g.contains(points.points(pierced)).all()
    depth = penetration(pierced, points, g.contains, g.wall_distance, vertices)
    assert not contact.admissible(pierced, g.contains, vertices) and depth > 0.0
    assert not math.isinf(depth)


@pytest.mark.parametrize("corner_radius", [2.0, 0.0])
def test_the_nodes_smallest_gap_is_the_membrane_s_clearance_with_a_unit_normal_away_from_the_wall(corner_radius):
    g = ChannelGeometry(corner_radius=corner_radius)
    B, points, lengths = pressed_membrane(g, 0.02)
    contact = BarrierContact(K_REP, DELTA_W, points, lengths, g.protruding_vertices())
    contact.bind(g.wall_contact)
    gaps, normals = contact.node_gaps(B)
    assert gaps.min() == pytest.approx(contact.clearance(B, g.contains, g.outline()[0]), rel=1e-9)
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)
    # Moving the nearest node along its normal opens its gap, at most by as much (another point may hold it).
    i = int(np.argmin(gaps))
    moved = B.copy()
    moved[i] += 0.005 * normals[i]
    assert gaps[i] < contact.node_gaps(moved)[0][i] <= gaps[i] + 0.005 + 1e-12


@pytest.mark.parametrize("load", [10.0, 65.0, 950.0, 9500.0])
def test_the_equilibrium_gap_is_where_the_barrier_s_push_equals_the_load(load):
    from lagrangian.contact import BARRIER_STIFFNESS_RATIO, barrier, equilibrium_gap

    k_rep, d_hat = 19000.0, 0.05
    gap = equilibrium_gap(load, k_rep, d_hat)
    assert 0.0 < gap < d_hat
    push = -BARRIER_STIFFNESS_RATIO * k_rep * barrier(np.array([gap]), d_hat)[1][0]
    # 1e-9: Brent's tolerance on the gap (1e-15 δ_w) times the push's slope, with margin.
    assert push == pytest.approx(load, rel=1e-9)
    # A heavier load, a thinner film; and the module's asymptote κ d̂²/p for a very heavy one.
    assert equilibrium_gap(2 * load, k_rep, d_hat) < gap
    heavy = 1e6
    # 2 %: the next term of |b'| is 2 d̂ ln(d̂/d) against d̂²/d, 0.6 % of it at d/d̂ = 4e-4.
    assert equilibrium_gap(heavy, k_rep, d_hat) == pytest.approx(
        BARRIER_STIFFNESS_RATIO * k_rep * d_hat ** 2 / heavy, rel=0.02)
