"""Properties of the constitutive laws and the vertex-force kernel (Eqs. 9-14, 19-20, 54)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from lagrangian.elasticity import (
    LAWS,
    CompressibleNeoHookean,
    ForceKernel,
    IncompressibleNeoHookean,
    JScaledNeoHookean,
    StandardNeoHookean,
    deformation_gradient,
    jacobians,
    reference_gradients,
)

SETTINGS = settings(max_examples=60, deadline=None)
ONE_TRIANGLE = np.array([[0, 1, 2]])
ENERGY_LAWS = [name for name, cls in LAWS.items() if cls.has_energy]


# ---------------------------------------------------------------- helpers


def make_law(name: str, G: float = 1.3, K: float = 2.1):
    cls = LAWS[name]
    return cls(G, K) if cls in (CompressibleNeoHookean, StandardNeoHookean) else cls(G)


def rotation(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def signed_areas(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    p = points[triangles]
    u, v = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    return 0.5 * (u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0])


def grid_mesh(nx: int, ny: int, jitter: float, rng: np.random.Generator):
    """Counter-clockwise triangulation of a jittered (nx x ny)-cell grid of the unit square.

    A jitter up to 0.15 cell widths keeps every triangle counter-clockwise with
    a bounded minimum angle (each vertex moves less than a third of its
    distance to the opposite edge).
    """
    x, y = np.meshgrid(np.linspace(0, 1, nx + 1), np.linspace(0, 1, ny + 1), indexing="xy")
    points = np.column_stack([x.ravel(), y.ravel()])
    points += jitter * rng.uniform(-1, 1, points.shape) * np.array([1 / nx, 1 / ny])
    idx = np.arange(points.shape[0]).reshape(ny + 1, nx + 1)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    triangles = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    return points, triangles


def boundary_loop(nx: int, ny: int) -> np.ndarray:
    """Counter-clockwise boundary node loop of :func:`grid_mesh`."""
    idx = np.arange((nx + 1) * (ny + 1)).reshape(ny + 1, nx + 1)
    return np.concatenate([idx[0, :-1], idx[:-1, -1], idx[-1, :0:-1], idx[:0:-1, 0]])


def interior_nodes(nx: int, ny: int) -> np.ndarray:
    return np.arange((nx + 1) * (ny + 1)).reshape(ny + 1, nx + 1)[1:-1, 1:-1].ravel()


def central_gradient(f, x: np.ndarray, h: float) -> np.ndarray:
    grad = np.zeros_like(x)
    for i in np.ndindex(x.shape):
        xp, xm = x.copy(), x.copy()
        xp[i] += h
        xm[i] -= h
        grad[i] = (f(xp) - f(xm)) / (2 * h)
    return grad


# ---------------------------------------------------------------- strategies

angles = st.floats(0.0, 2 * np.pi)
stretches = st.floats(0.75, 1.4)  # J = product of two stretches, in ~[0.56, 1.96]
moduli = st.floats(0.1, 10.0)


@st.composite
def triangle_pairs(draw):
    """A counter-clockwise reference triangle ``s`` and its counter-clockwise image ``X``.

    ``s`` is a perturbed equilateral triangle (minimum angle > ~30 degrees),
    rotated, scaled and shifted; ``X = F s + b`` with ``F = R diag(l1, l2) R'``,
    so the current triangle has bounded aspect ratio and ``J = l1 l2 > 0``.
    """
    equilateral = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, np.sqrt(3) / 2]])
    wobble = np.array(draw(st.lists(st.floats(-0.12, 0.12), min_size=6, max_size=6))).reshape(3, 2)
    scale = draw(st.floats(0.2, 5.0))
    shift = np.array([draw(st.floats(-3, 3)), draw(st.floats(-3, 3))])
    s = scale * (equilateral + wobble) @ rotation(draw(angles)).T + shift
    F = rotation(draw(angles)) @ np.diag([draw(stretches), draw(stretches)]) @ rotation(draw(angles))
    b = np.array([draw(st.floats(-3, 3)), draw(st.floats(-3, 3))])
    return s, s @ F.T + b


@st.composite
def gradients(draw):
    """Deformation gradients with singular values in [0.75, 1.4] and J > 0."""
    return (
        rotation(draw(angles)) @ np.diag([draw(stretches), draw(stretches)]) @ rotation(draw(angles))
    )


# ---------------------------------------------------------------- 1. forces are -grad energy


@pytest.mark.parametrize("name", ENERGY_LAWS)
@SETTINGS
@given(A=gradients(), G=moduli, K=moduli)
def test_first_piola_is_derivative_of_energy_density(name, A, G, K):
    law = make_law(name, G, K)
    dW = central_gradient(law.energy_density, A, h=1e-6)
    # Central differences: O(h^2) truncation plus O(1e-16 W / h) roundoff,
    # about 1e-9 relative here; 1e-6 leaves margin while a wrong term is O(1).
    np.testing.assert_allclose(law.first_piola(A), dW, rtol=0, atol=1e-6 * (G + K))


@pytest.mark.parametrize("name", ENERGY_LAWS)
@SETTINGS
@given(pair=triangle_pairs(), G=moduli, K=moduli)
def test_triangle_forces_are_minus_gradient_of_triangle_energy(name, pair, G, K):
    s, X = pair
    law = make_law(name, G, K)
    kernel = ForceKernel(ONE_TRIANGLE, 3)
    forces = kernel.triangle_forces(X, s, law)[0]
    h = 1e-6 * np.abs(s).max()
    minus_grad = -central_gradient(lambda Y: kernel.energy(Y, s, law), X, h)
    # Same finite-difference error budget as above, relative to the force
    # scale (G + K) * edge length; edges are >= 0.2, positions <= ~20.
    scale = (G + K) * np.abs(s).max()
    np.testing.assert_allclose(forces, minus_grad, rtol=0, atol=1e-6 * scale)


@pytest.mark.parametrize("name", ENERGY_LAWS)
@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), G=moduli, K=moduli)
def test_node_forces_are_minus_gradient_of_mesh_energy(name, seed, G, K):
    rng = np.random.default_rng(seed)
    nx = ny = 2  # 9 nodes, 8 triangles; the centre node is shared by six of them
    s, triangles = grid_mesh(nx, ny, jitter=0.15, rng=rng)
    X = s @ (np.eye(2) + 0.2 * rng.uniform(-1, 1, (2, 2))).T + 0.04 * rng.uniform(-1, 1, s.shape)
    assume(np.all(jacobians(deformation_gradient(X, s, triangles)) > 0.3))
    law = make_law(name, G, K)
    kernel = ForceKernel(triangles, len(s))
    minus_grad = -central_gradient(lambda Y: kernel.energy(Y, s, law), X, h=1e-6)
    # Finite-difference error as above; the mesh has unit size, so the force
    # scale is (G + K).
    np.testing.assert_allclose(kernel.node_forces(X, s, law), minus_grad, rtol=0, atol=1e-6 * (G + K))


# ---------------------------------------------------------------- 2. the j-scaled law


@SETTINGS
@given(H=st.lists(st.floats(-1, 1), min_size=4, max_size=4), G=moduli)
def test_j_scaled_piola_matches_its_linearisation_to_second_order(H, G):
    H = np.array(H).reshape(2, 2)
    # The exact remainder is G eps^2 (tr(H) H + det(H) I) + O(eps^3); skip H
    # for which that vanishes (e.g. nilpotent H), where there is no eps^2 to see.
    assume(np.linalg.norm(np.trace(H) * H + np.linalg.det(H) * np.eye(2)) > 0.05)
    law = JScaledNeoHookean(G)

    def remainder(eps: float) -> float:
        linear = G * (np.eye(2) + eps * (H + np.trace(H) * np.eye(2)))
        return np.linalg.norm(law.first_piola(np.eye(2) + eps * H) - linear)

    ratio = remainder(1e-4) / remainder(1e-5)
    # An eps^2 remainder shrinks 100-fold for a 10-fold smaller eps; the
    # O(eps^3) term shifts that by ~1e-3 relative and roundoff (~1e-16 G over a
    # remainder >= 5e-12 G) by ~1e-4, so 2% is loose.  An O(eps) error gives 10.
    assert ratio == pytest.approx(100.0, rel=0.02)


def piola_tangent(law, A: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """dP/dA as a 4x4 matrix (row: P_ij, column: A_kl), by central differences."""
    tangent = np.empty((4, 4))
    for col in range(4):
        dA = np.zeros(4)
        dA[col] = h
        dA = dA.reshape(2, 2)
        tangent[:, col] = ((law.first_piola(A + dA) - law.first_piola(A - dA)) / (2 * h)).ravel()
    return tangent


def test_j_scaled_tangent_is_not_symmetric():
    # dP_ij/dA_kl = G (A_ij cof_kl + J delta_ik delta_jl): symmetric at A = I
    # but not at a general A, so P = J G A is the gradient of no energy W.
    A = np.array([[2.0, 0.3], [0.1, 1.0]])
    tangent = piola_tangent(JScaledNeoHookean(1.0), A)
    # The asymmetry here is O(1) (e.g. A_11 cof_22 - A_22 cof_11 = 3), far
    # above the ~1e-9 finite-difference error.
    assert np.abs(tangent - tangent.T).max() > 1.0
    for name in ENERGY_LAWS:  # control: second derivatives of a smooth W commute
        t = piola_tangent(make_law(name), A)
        # FD error ~1e-9 at this well-conditioned A.
        np.testing.assert_allclose(t, t.T, rtol=0, atol=1e-6)


# ---------------------------------------------------------------- 3. balance of forces and torques


@pytest.mark.parametrize("name", list(LAWS))
@SETTINGS
@given(pair=triangle_pairs(), G=moduli, K=moduli)
def test_triangle_forces_have_zero_net_force_and_torque(name, pair, G, K):
    s, X = pair
    forces = ForceKernel(ONE_TRIANGLE, 3).triangle_forces(X, s, make_law(name, G, K))[0]
    # Roundoff scales with the stress terms that cancel, not with their sum: a stress-free
    # law at a rigid motion has forces of roundoff size while each term is ~ (G + K) |s|.
    scale = max(np.abs(forces).max(), (G + K) * np.abs(s).max()) * np.abs(X).max()
    net_force = forces.sum(axis=0)
    net_torque = np.sum(X[:, 0] * forces[:, 1] - X[:, 1] * forces[:, 0])
    # Both vanish identically (sum of shape gradients is 0; the torque is the
    # antisymmetric part of J sigma); only roundoff, ~1e-15 of the scale, remains.
    assert np.abs(net_force).max() <= 1e-12 * scale
    assert abs(net_torque) <= 1e-12 * scale


# ---------------------------------------------------------------- 4. Cauchy stress


@pytest.mark.parametrize("name", list(LAWS))
@SETTINGS
@given(A=gradients(), G=moduli, K=moduli)
def test_cauchy_stress_is_symmetric(name, A, G, K):
    sigma = make_law(name, G, K).cauchy(A)
    # Symmetric in exact arithmetic; roundoff is ~1e-15 of the stress (<~ 100).
    np.testing.assert_allclose(sigma, sigma.T, rtol=0, atol=1e-12 * (G + K))


@pytest.mark.parametrize("cls", [IncompressibleNeoHookean, JScaledNeoHookean])
@SETTINGS
@given(A=gradients(), G=moduli)
def test_cauchy_is_G_times_finger_tensor(cls, A, G):
    # Eqs. 14 and 54, sigma = G A A^T, whatever J is; only roundoff differs.
    np.testing.assert_allclose(cls(G).cauchy(A), G * A @ A.T, rtol=1e-13, atol=1e-13 * G)


@SETTINGS
@given(A=gradients(), G=moduli)
def test_j_scaled_cauchy_is_piola_pushed_forward(A, G):
    law = JScaledNeoHookean(G)
    # Eq. 19 inverted; roundoff only.
    np.testing.assert_allclose(
        law.cauchy(A), law.first_piola(A) @ A.T / np.linalg.det(A), rtol=1e-12, atol=1e-12 * G
    )


@SETTINGS
@given(A=gradients(), G=moduli, K=moduli)
def test_neo_hookean_cauchy_is_piola_pushed_forward(A, G, K):
    law = CompressibleNeoHookean(G, K)
    J = np.linalg.det(A)
    # Closed form of P A^T / J for Eq. 9, derived by hand independently of the module.
    expected = G / J**3 * (A @ A.T - np.trace(A @ A.T) * np.eye(2)) + K * (J - 1) * np.eye(2)
    # Roundoff only; the stress is <~ 100 (G, K <= 10, J >= 0.56).
    np.testing.assert_allclose(law.cauchy(A), expected, rtol=1e-12, atol=1e-12 * (G + K))
    np.testing.assert_allclose(law.cauchy(A), law.first_piola(A) @ A.T / J, rtol=1e-12, atol=1e-12 * (G + K))


# ---------------------------------------------------------------- 5. deformation gradient


@SETTINGS
@given(
    seed=st.integers(0, 2**32 - 1),
    F=st.lists(st.floats(-2, 2), min_size=4, max_size=4),
    b=st.lists(st.floats(-5, 5), min_size=2, max_size=2),
)
def test_deformation_gradient_reproduces_affine_map(seed, F, b):
    s, triangles = grid_mesh(5, 4, jitter=0.15, rng=np.random.default_rng(seed))
    F = np.array(F).reshape(2, 2)
    X = s @ F.T + np.array(b)
    A = deformation_gradient(X, s, triangles)
    assert A.shape == (len(triangles), 2, 2)
    # Exact up to roundoff amplified by the cell size (1/5) and the shift (|b| <= 5).
    np.testing.assert_allclose(A, np.broadcast_to(F, A.shape), rtol=0, atol=1e-11)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), F=gradients())
def test_uniform_stress_exerts_no_force_on_interior_nodes(seed, F):
    # Patch test: a constant P is divergence free, and the hat function of an
    # interior node integrates its gradient to zero over its support.
    nx, ny = 5, 4
    s, triangles = grid_mesh(nx, ny, jitter=0.15, rng=np.random.default_rng(seed))
    kernel = ForceKernel(triangles, len(s))
    for name in LAWS:
        law = make_law(name)
        forces = kernel.node_forces(s @ F.T, s, law)
        # Roundoff only, against boundary forces of order G * cell size ~ 0.3.
        assert np.abs(forces[interior_nodes(nx, ny)]).max() < 1e-12
        if np.abs(law.first_piola(F)).max() > 0.1:  # a stress-free F (a rotation, standard law) has none
            assert np.abs(forces).max() > 1e-3  # the boundary does carry the traction


def test_jacobians_are_determinants():
    A = np.random.default_rng(0).normal(size=(7, 3, 2, 2))
    # Closed form against LAPACK; roundoff only.
    np.testing.assert_allclose(jacobians(A), np.linalg.det(A), rtol=1e-12, atol=1e-14)


# ---------------------------------------------------------------- 6. node areas


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1))
def test_node_areas_sum_to_total_reference_area(seed):
    nx, ny = 4, 3
    s, triangles = grid_mesh(nx, ny, jitter=0.15, rng=np.random.default_rng(seed))
    areas = ForceKernel(triangles, len(s)).node_areas(s)
    loop = s[boundary_loop(nx, ny)]
    shoelace = 0.5 * np.sum(loop[:, 0] * np.roll(loop[:, 1], -1) - np.roll(loop[:, 0], -1) * loop[:, 1])
    # Two summations of the same area of order 1; roundoff only.
    assert areas.sum() == pytest.approx(shoelace, rel=1e-12)
    per_node = [signed_areas(s, triangles)[np.any(triangles == k, axis=1)].sum() / 3 for k in range(len(s))]
    np.testing.assert_allclose(areas, per_node, rtol=1e-12)


def test_reference_areas_are_positive_for_counter_clockwise_triangles():
    s = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 1.0]])
    grad_N, area0 = reference_gradients(s, np.array([[0, 1, 2], [0, 2, 1]]))
    # Exact binary arithmetic.
    np.testing.assert_array_equal(area0, [1.0, -1.0])
    # Shape-function gradients of N_0 = 1 - x/2 - y, N_1 = x/2, N_2 = y.
    np.testing.assert_array_equal(grad_N[0], [[-0.5, -1.0], [0.5, 0.0], [0.0, 1.0]])


# ---------------------------------------------------------------- 7. rest state


@pytest.mark.parametrize("name", ENERGY_LAWS)
@SETTINGS
@given(G=moduli, K=moduli)
def test_energy_vanishes_at_identity(name, G, K):
    # Exact arithmetic: tr(I)/1 - 2 = 0 and (1 - 1)^2 = 0.
    assert make_law(name, G, K).energy_density(np.eye(2)) == 0.0


@SETTINGS
@given(G=moduli, K=moduli)
def test_piola_at_identity(G, K):
    # Eq. 9 with tr/J^2 leaves P(I) = -G I (K drops out since J = 1);
    # P = G A and P = J G A give G I.  Roundoff only.
    np.testing.assert_allclose(CompressibleNeoHookean(G, K).first_piola(np.eye(2)), -G * np.eye(2), atol=1e-14 * G)
    np.testing.assert_allclose(IncompressibleNeoHookean(G).first_piola(np.eye(2)), G * np.eye(2), atol=1e-14 * G)
    np.testing.assert_allclose(JScaledNeoHookean(G).first_piola(np.eye(2)), G * np.eye(2), atol=1e-14 * G)
    # The standard form (tr/J) is stress-free at rest: G I - (G tr I / 2) I = 0.
    np.testing.assert_allclose(StandardNeoHookean(G, K).first_piola(np.eye(2)), np.zeros((2, 2)), atol=1e-14 * G)


@SETTINGS
@given(G=moduli, K=moduli, theta=st.floats(-np.pi, np.pi), a=st.floats(0.5, 2.0))
def test_standard_law_is_stress_free_under_rotation_and_its_energy_measures_shape_and_volume(G, K, theta, a):
    # A rotation stores nothing; a pure dilation a I stores only K/2 (a^2 - 1)^2 (tr C / J = 2).
    law = StandardNeoHookean(G, K)
    Q = rotation(theta)
    np.testing.assert_allclose(law.first_piola(Q), np.zeros((2, 2)), atol=1e-13 * (G + K))
    np.testing.assert_allclose(law.energy_density(a * Q), 0.5 * K * (a * a - 1.0) ** 2, rtol=1e-12, atol=1e-13 * G)


def test_laws_are_registered_by_name():
    names = ("neo-hookean", "standard-neo-hookean", "incompressible", "j-scaled")
    assert set(LAWS) == set(names)
    assert all(cls.name == name for name, cls in LAWS.items())
    assert [LAWS[n].has_energy for n in names] == [True, True, True, False]


# ---------------------------------------------------------------- 6. stiffness at rest


@pytest.mark.parametrize("name", list(LAWS))
def test_stiffness_is_the_jacobian_of_the_node_forces_at_rest(name):
    rng = np.random.default_rng(3)
    s, triangles = grid_mesh(3, 3, jitter=0.15, rng=rng)
    law = make_law(name)
    kernel = ForceKernel(triangles, len(s))
    K = kernel.stiffness(s, law).toarray()
    fd = np.column_stack([
        central_gradient(lambda Y: kernel.node_forces(Y, s, law).ravel()[row], s, h=1e-6).ravel()
        for row in range(2 * len(s))
    ]).T
    # Central differences of a smooth force: truncation ~h² |F'''| and round-off
    # ~eps |F| / h ~ 1e-10 on a unit mesh with moduli ~2; 1e-7 of the scale bounds both.
    np.testing.assert_allclose(K, fd, rtol=0, atol=1e-7 * np.abs(K).max())


def test_j_scaled_stiffness_is_the_p1_form_of_laplace_plus_grad_div():
    """At rest P = J G A linearises to G(H + tr H I), whose weak form is
    G[(grad u, grad v) + (div u, div v)] (the operator of Eq. A.8)."""
    rng = np.random.default_rng(4)
    s, triangles = grid_mesh(2, 2, jitter=0.1, rng=rng)
    kernel = ForceKernel(triangles, len(s))
    G = 1.7
    grad_N, area0 = reference_gradients(s, triangles)
    expected = np.zeros((2 * len(s), 2 * len(s)))
    for T, tri in enumerate(triangles):
        for m in range(3):
            for n in range(3):
                for i in range(2):
                    for k in range(2):
                        lap = (i == k) * grad_N[T, m] @ grad_N[T, n]
                        grad_div = grad_N[T, m, i] * grad_N[T, n, k]
                        expected[2 * tri[m] + i, 2 * tri[n] + k] -= G * area0[T] * (lap + grad_div)
    np.testing.assert_allclose(kernel.stiffness(s, JScaledNeoHookean(G)).toarray(), expected, atol=1e-9)
