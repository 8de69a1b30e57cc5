"""The Taylor-Hood channel Stokes reference (pvfem.channel).

Exact solutions and identities used:
* straight channel: plane Poiseuille, u = u_max (1 - y^2/R^2), p linear in
  x, u_max = dP R^2 / (2 mu L) with L the inlet-to-outlet length; it lies
  in P2/P1, so the discrete solution is exact up to round-off;
* the blob's mass inside a half plane at distance D from its centre,
  1/2 + (atan(D/eps) + eps D / (D^2 + eps^2)) / pi (the integral of its
  marginal 2 eps^3 / (pi (y^2 + eps^2)^2));
* the P2 basis functions sum to one, so the load of one component sums to
  the integral of the force density over the channel;
* reflection y -> -y of a mirror-symmetric mesh maps the discrete problem
  of an axial force on the axis onto itself;
* Lorentz reciprocity: a force f_k at x_k changes u_max by
  3 f_k.u1(x_k) / (4 R D1), u1 the unit Poiseuille flow and D1 = 2 mu L / R^2
  its pressure drop, when the end lines are far from the force.
Paper parameters (Table 1, issue 4): 2R = 44, w = 12.6 µm, mu = 0.5 Pa s,
dP = 190 Pa.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest
from skfem import Basis, ElementTriP2, ElementVector, MeshTri

from comparisons.convergence import fit_order
from comparisons.geometry import ChannelGeometry
from pvfem.channel import ChannelStokes, blob_mass, channel_mesh, regularized_load

MU, DP = 0.5, 190.0
STEPPED = ChannelGeometry()
STRAIGHT = ChannelGeometry(narrow_width=44.0)
R = STEPPED.half_height
CORNER_SIZE, CORNER_DISTANCE = 1e-3, 10.0   # the grading of the convergence study


@lru_cache(maxsize=None)
def mesh(straight: bool, mesh_size: float, graded: bool = False,
         refine: tuple = ()) -> MeshTri:
    geometry = STRAIGHT if straight else STEPPED
    vertices, kinds = geometry.outline()
    grading = {}
    if graded:
        grading = dict(corner_points=geometry.reentrant_corners(), corner_size=CORNER_SIZE,
                       corner_distance=CORNER_DISTANCE)
    if refine:
        grading.update(refine_points=np.array(refine), refine_size=0.4)
    return channel_mesh(vertices, kinds, mesh_size, **grading)


@lru_cache(maxsize=None)
def solver(straight: bool, mesh_size: float, graded: bool = False,
           refine: tuple = ()) -> ChannelStokes:
    return ChannelStokes(mesh(straight, mesh_size, graded, refine), MU)


def interior_points(geometry: ChannelGeometry, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = rng.uniform(geometry.x_inlet, geometry.x_outlet, 4 * n)
    y = rng.uniform(-geometry.half_height, geometry.half_height, 4 * n)
    points = np.stack((x, y), axis=1)
    return points[geometry.contains(points)][:n]


# ---------------------------------------------------------------------------
# Mesh


def test_mesh_boundaries_orientation_and_grading():
    m = mesh(False, 4.0, graded=True)
    vertices, kinds = STEPPED.outline()
    corners = m.p[:, m.t]
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    assert np.all(e1[0] * e2[1] - e1[1] * e2[0] > 0.0)
    assert set(m.boundaries) == {"wall", "inlet", "outlet"}
    named = np.sort(np.concatenate(list(m.boundaries.values())))
    np.testing.assert_array_equal(named, np.sort(m.boundary_facets()))
    for kind, x in (("inlet", STEPPED.x_inlet), ("outlet", STEPPED.x_outlet)):
        ends = m.p[:, m.facets[:, m.boundaries[kind]]]
        np.testing.assert_array_equal(ends[0], x)
        # The facet lengths add up to the end line: 2R (exact sums of gmsh's nodes).
        assert abs(np.abs(ends[1, 1] - ends[1, 0]).sum() - 2 * R) < 1e-12 * R
    # Grading: the edges at a re-entrant corner are about corner_size
    # (gmsh's sizes are targets: within a factor 2), far away mesh_size.
    edges = np.linalg.norm(m.p[:, m.facets[0]] - m.p[:, m.facets[1]], axis=0)
    at_corner = np.any(np.linalg.norm(m.p[:, m.facets] - np.array([0.0, -6.3])[:, None, None],
                                      axis=0) < 1e-12, axis=0)
    assert 0.5 * CORNER_SIZE < edges[at_corner].max() < 2.0 * CORNER_SIZE
    assert 0.5 * 4.0 < edges.max() < 2.0 * 4.0


def test_mesh_refuses_bad_input():
    vertices, kinds = STEPPED.outline()
    with pytest.raises(ValueError, match="counter-clockwise"):
        channel_mesh(vertices[::-1], kinds[::-1], 4.0)
    with pytest.raises(ValueError, match="corner_distance"):
        channel_mesh(vertices, kinds, 4.0, corner_points=STEPPED.reentrant_corners(),
                     corner_size=0.1)
    with pytest.raises(ValueError, match="corner_size"):
        channel_mesh(vertices, kinds, 4.0, corner_points=STEPPED.reentrant_corners(),
                     corner_size=8.0, corner_distance=5.0)


# ---------------------------------------------------------------------------
# Exact solution, constraint, reuse


def test_straight_channel_is_plane_poiseuille():
    flow = solver(True, 4.0).solve(DP)
    L = STRAIGHT.length
    u_max = DP * R ** 2 / (2 * MU * L)
    # P2/P1 contains the exact solution, so only round-off remains (about
    # 1e-14 measured); 1e-9 leaves room for the conditioning of ~4e3 DOFs.
    assert abs(flow.u_max / u_max - 1.0) < 1e-9
    points = interior_points(STRAIGHT, 20)
    u, p = flow.evaluate(points)
    np.testing.assert_allclose(u[:, 0], u_max * (1 - points[:, 1] ** 2 / R ** 2),
                               rtol=0, atol=1e-9 * u_max)
    np.testing.assert_allclose(u[:, 1], 0.0, atol=1e-9 * u_max)
    # Pressure: the outlet mean is the gauge (zero), so p = dP (x_out - x) / L.
    np.testing.assert_allclose(p, DP * (STRAIGHT.x_outlet - points[:, 0]) / L,
                               rtol=0, atol=1e-9 * DP)
    for x in (STRAIGHT.x_inlet, 0.0, 17.3, STRAIGHT.x_outlet):
        # The flux 4/3 u_max R through every line (exact quadrature of P2).
        assert abs(flow.flow_rate(x) / (4 / 3 * u_max * R) - 1.0) < 1e-9


def test_mean_pressure_drop_is_prescribed():
    stokes = solver(False, 4.0, graded=True)
    ring = np.array([[-22 + 8 * np.cos(t), 8 * np.sin(t)] for t in np.linspace(0, 2 * np.pi, 16,
                                                                                 endpoint=False)])
    for flow in (stokes.solve(DP), stokes.solve(DP, ring, np.tile([5.0, 1.0], (16, 1)), 0.4),
                 stokes.solve(-3.0)):
        # Eq. 67 is one linear condition solved exactly (superposition):
        # only round-off of the mean of ~50 P1 trace values remains.
        drop = flow.mean_pressure_inlet - flow.mean_pressure_outlet
        assert abs(drop - flow.pressure_drop) < 1e-11 * DP
        assert abs(flow.mean_pressure_outlet) < 1e-11 * DP
    assert flow.u_max < 0.0   # a negative drop drives the flow backwards


def test_second_solve_reuses_the_factorisation():
    key = (False, 4.0, True, ((-22.0, 3.0),))
    stokes = solver(*key)
    first = stokes.solve(DP, [[-22.0, 3.0]], [[10.0, -4.0]], 0.4)
    second = stokes.solve(DP, [[-22.0, 3.0], [30.0, 1.0]], [[-2.0, 6.0], [1.0, 1.0]], 0.4)
    fresh = ChannelStokes(mesh(*key), MU).solve(DP, [[-22.0, 3.0], [30.0, 1.0]],
                                                 [[-2.0, 6.0], [1.0, 1.0]], 0.4)
    # Same matrix, same factorisation algorithm: equal to round-off.
    assert abs(second.u_max - fresh.u_max) < 1e-12 * fresh.u_max
    np.testing.assert_allclose(second.velocity, fresh.velocity, rtol=0,
                               atol=1e-11 * np.abs(fresh.velocity).max())
    np.testing.assert_allclose(second.pressure, fresh.pressure, rtol=0, atol=1e-11 * DP)
    assert abs(first.u_max - second.u_max) > 1e-3   # the forces did change the flow
    assert second.factorisation_s == first.factorisation_s


# ---------------------------------------------------------------------------
# Regularized forces


@pytest.mark.parametrize("distance", [0.05, 0.4, 3.0, 50.0])
def test_blob_mass_in_a_half_plane(distance):
    eps = 0.4
    far = 1e5   # the square's other three sides: lost mass (eps/far)^3 ~ 1e-17
    square = np.array([[-far, -distance], [far, -distance], [far, far], [-far, far]])
    t = distance / eps
    exact = 0.5 + (np.arctan(t) + t / (1 + t * t)) / np.pi
    # Adaptive quadrature of a smooth angular integrand (tolerance 1e-13).
    assert abs(blob_mass(square, np.zeros(2), eps) - exact) < 1e-12


@pytest.mark.parametrize("eps", [0.1, 0.4, 2.0])
def test_load_integrates_the_blob_mass_inside_the_channel(eps):
    basis = Basis(mesh(True, 1.5), ElementVector(ElementTriP2()))
    # Centre (fully inside: loses 2.6e-6 of its mass at eps = 0.4), near a
    # wall (1 µm: 1.1e-2), and 0.1 µm from the corner of wall and outlet.
    points = np.array([[25.5, 0.0], [-30.0, 21.0], [94.9, -21.9]])
    forces = np.array([[1.0, 0.5], [2.0, -1.0], [-0.3, 0.7]])
    vertices, _ = STRAIGHT.outline()
    mass = np.array([blob_mass(vertices, p, eps) for p in points])
    load = regularized_load(basis, points, forces, eps)
    total = np.array([load[basis.nodal_dofs[c]].sum() + load[basis.facet_dofs[c]].sum()
                      for c in range(2)])
    # Measured error 1e-11 (order 10, alpha = 0.5); 1e-9 of the force.
    np.testing.assert_allclose(total, forces.T @ mass, rtol=0, atol=1e-9)
    assert 1.0 - mass[2] > 0.05   # the test sees the lost mass (9 % at eps = 0.1)


def test_load_agrees_with_a_brute_force_quadrature():
    basis = Basis(mesh(True, 1.5), ElementVector(ElementTriP2()))
    rng = np.random.default_rng(3)
    points = np.stack((rng.uniform(-40, 90, 6), rng.uniform(-20, 20, 6)), axis=1)
    forces = rng.standard_normal((6, 2))
    load = regularized_load(basis, points, forces, 0.4)
    # Degree 19 on sub-triangles ten times smaller: its own error is below 1e-14.
    brute = regularized_load(basis, points, forces, 0.4, order=19, resolution=0.05)
    # Defaults measured at 1e-11 relative to the largest entry.
    assert np.abs(load - brute).max() < 1e-9 * np.abs(brute).max()
    # And the default is not trivially exact: the plain element rule misses by far more.
    coarse = regularized_load(basis, points, forces, 0.4, resolution=1e6)
    assert np.abs(coarse - brute).max() > 1e-4 * np.abs(brute).max()


def mirrored_straight_mesh(mesh_size: float, force_point: np.ndarray) -> MeshTri:
    """A mesh of the straight channel symmetric about y = 0: the upper half
    from channel_mesh, and its mirror image."""
    x0, x1 = STRAIGHT.x_inlet, STRAIGHT.x_outlet
    half = channel_mesh(np.array([[x0, 0.0], [x1, 0.0], [x1, R], [x0, R]]),
                        ["axis", "outlet", "wall", "inlet"], mesh_size,
                        refine_points=[force_point], refine_size=0.4)
    p, t = half.p, half.t
    on_axis = p[1] == 0.0
    image = np.where(on_axis, np.arange(p.shape[1]), p.shape[1] + np.arange(p.shape[1]))
    points = np.concatenate((p, p * np.array([[1.0], [-1.0]])), axis=1)
    triangles = np.concatenate((t, image[t[[0, 2, 1]]]), axis=1)   # mirrored and re-oriented
    used = np.unique(triangles)
    renumber = np.zeros(points.shape[1], dtype=np.int64)
    renumber[used] = np.arange(len(used))
    full = MeshTri(np.ascontiguousarray(points[:, used]), renumber[triangles], sort_t=False)
    tol = 1e-9 * R
    return full.with_boundaries({
        "inlet": lambda x: np.abs(x[0] - x0) < tol,
        "outlet": lambda x: np.abs(x[0] - x1) < tol,
        "wall": lambda x: np.abs(np.abs(x[1]) - R) < tol,
    })


def test_axial_force_on_the_axis_gives_a_mirror_symmetric_flow():
    xk = np.array([25.5, 0.0])
    stokes = ChannelStokes(mirrored_straight_mesh(3.0, xk), MU)
    flow = stokes.solve(DP, [xk], [[50.0, 0.0]], 0.4)
    points = interior_points(STRAIGHT, 40, seed=1)
    points = np.concatenate((points, xk + 3.0 * np.random.default_rng(2).uniform(-1, 1, (20, 2))))
    mirror = points * np.array([1.0, -1.0])
    (u, p), (um, pm) = flow.evaluate(points), flow.evaluate(mirror)
    scale = np.abs(u).max()
    # The discrete problem is invariant under the reflection (symmetric
    # triangle rules, mirrored mesh); what is left is the round-off of the
    # factorisation's unsymmetric elimination order, 2e-15 measured (on an
    # unsymmetric gmsh mesh of the same size the asymmetry is 1e-5 to 1e-4).
    np.testing.assert_allclose(um[:, 0], u[:, 0], rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(um[:, 1], -u[:, 1], rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(pm, p, rtol=0, atol=1e-10 * DP)
    assert np.abs(u[:, 1]).max() > 1e-3 * scale   # the force does make a transverse flow


@pytest.mark.parametrize("y", [0.0, 11.0])
def test_force_changes_u_max_as_the_reciprocal_theorem_says(y):
    xk = (25.5, y)
    stokes = solver(True, 4.0, refine=(xk,))
    eps, f = 0.4, 1.0
    change = stokes.solve(DP, [xk], [[f, 0.0]], eps).u_max - stokes.solve(DP).u_max
    L = STRAIGHT.length
    # int f phi u1 = f (1 - y^2/R^2 - eps^2/R^2) (the blob's second moment
    # in y is eps^2); D1 = 2 mu L / R^2.
    expected = 3 * f * (1 - (y ** 2 + eps ** 2) / R ** 2) / (4 * R * 2 * MU * L / R ** 2)
    # Reciprocity weighs the end pressures with the profile, Eq. 67 with a
    # uniform weight: they differ by the force's pressure disturbance left
    # at the end lines, 3.2 R away (decaying like exp(-2.1 x / R)),
    # measured 2.4e-5 relative on two meshes (h = 4 and 2): not a
    # discretisation error.
    assert abs(change / expected - 1.0) < 1e-4


def test_solver_refuses_impossible_input():
    stokes = solver(True, 4.0)
    with pytest.raises(ValueError, match="outside"):
        stokes.solve(DP, [[200.0, 0.0]], [[1.0, 0.0]], 0.4)
    with pytest.raises(ValueError, match="together"):
        stokes.solve(DP, [[0.0, 0.0]], [[1.0, 0.0]])
    vertices = np.array([[0.0, -1.0], [10.0, -2.0], [10.0, 2.0], [0.0, 1.0]])
    with pytest.raises(ValueError, match="half heights differ"):
        ChannelStokes(channel_mesh(vertices, ["wall", "outlet", "wall", "inlet"], 1.0), MU)


# ---------------------------------------------------------------------------
# Self-convergence in the stepped channel


CENTRELINE = np.stack((np.linspace(-40.0, 90.0, 27), np.zeros(27)), axis=1)


def sequence(graded: bool, sizes: tuple) -> tuple[np.ndarray, np.ndarray]:
    u_max, centreline = [], []
    for h in sizes:
        flow = ChannelStokes(mesh(False, h, graded), MU).solve(DP)
        u_max.append(flow.u_max)
        centreline.append(flow.evaluate(CENTRELINE)[0][:, 0])
    return np.array(u_max), np.array(centreline)


def test_graded_meshes_converge_at_high_order():
    # Five meshes a factor sqrt(2) apart (8 to 2): four successive differences to fit each order.
    sizes = tuple(8.0 / 2 ** (k / 2) for k in range(5))
    u_max, centreline = sequence(True, sizes)
    # Successive differences ~ C h^p (1 - 2^(-p/2)): their slope is the order.
    change_u = np.abs(np.diff(u_max))
    change_c = np.abs(np.diff(centreline, axis=0)).max(axis=1)
    order_u = fit_order(sizes[:-1], change_u)
    order_c = fit_order(sizes[:-1], change_c)
    # With the corner singularity graded away, Taylor-Hood P2/P1 gives a pointwise velocity error
    # O(h^3) and a smooth output functional such as u_max (fixed by the pressure-drop condition)
    # up to O(h^4). Measured on these meshes 3.18 (u_max) and 2.78 (centreline); from h = 4 to 1.4,
    # 3.77 and 3.15; from h = 4 to 0.5 (factors of 2) 3.5-4.0 and 2.4-2.5. Bands: u_max 2.7 to 4.0
    # (the top is P2's superconvergent 2k = 4), centreline 2.2 to 3.4 (about the measured ± 0.6,
    # the P2 pointwise 3 and the finer meshes' 2.4 inside); both far above the 1.09 that the corner
    # singularity leaves to uniform meshes, or to a grading that shrinks with h.
    assert 2.7 < order_u < 4.0, order_u
    assert 2.2 < order_c < 3.4, order_c
    # Ceilings on the last change (h = 2.8 to 2), about four times the measured 2.3e-6 of u_max
    # and 0.009 µm/s on the centreline (where the flow reaches 125 µm/s); uniform meshes change
    # u_max by 5.6e-3 between h = 4 and 2.
    assert change_u[-1] < 1e-5 * u_max[-1]
    assert change_c[-1] < 0.04


def test_uniform_meshes_are_limited_by_the_corner_singularity():
    sizes = (4.0, 2.0, 1.0)
    u_max, _ = sequence(False, sizes)
    order = fit_order(sizes[:-1], np.abs(np.diff(u_max)))
    # Velocity ~ r^0.5445 at a 270-degree corner (Dean & Montagnon): the
    # energy error is O(h^0.54), an output functional O(h^1.09); measured
    # 0.98 here, 1.13 from h = 2 to 0.5.  Within 0.3 of 1.09 either way.
    assert abs(order - 1.089) < 0.3
