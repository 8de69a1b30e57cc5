"""The linearised cell's FEM pieces (pvfem.cell): the start map and the membrane form."""

import math

import numpy as np
import pytest
from skfem import ElementTriP2, ElementVector, FacetBasis

from pvfem.cell import cell_mesh, membrane_form, start_displacement


def test_start_displacement_is_divergence_free_with_the_mode_on_the_circle():
    R, n, a = 8.0, 3, 1e-3
    x = np.array([[1.3, -2.1], [4.0, 0.5]]).T
    h = 1e-4
    dx = (start_displacement(x + [[h], [0]], R, n, a) - start_displacement(x - [[h], [0]], R, n, a)) / (2 * h)
    dy = (start_displacement(x + [[0], [h]], R, n, a) - start_displacement(x - [[0], [h]], R, n, a)) / (2 * h)
    # Central differences of a cubic: round-off only, against an O(a) = 1e-3 displacement gradient.
    np.testing.assert_allclose(dx[0] + dy[1], 0.0, atol=1e-12)
    theta = np.linspace(0, 2 * np.pi, 7)
    on = R * np.array([np.cos(theta), np.sin(theta)])
    d = start_displacement(on, R, n, a)
    np.testing.assert_allclose((d * on).sum(axis=0) / R, a * R * np.cos(n * theta), atol=1e-15)


@pytest.fixture(scope="module")
def interface():
    mesh, inside = cell_mesh(8.0, 16.0, 1.0)
    f2t = mesh.f2t
    both = np.flatnonzero(f2t[1] >= 0)
    facets = both[inside[f2t[0, both]] != inside[f2t[1, both]]]
    return FacetBasis(mesh, ElementVector(ElementTriP2()), facets=facets)


def _interpolant(basis, field):
    x = basis.doflocs
    values = field(x)
    vector = np.zeros(basis.N)
    for c in range(2):
        dofs = np.concatenate([basis.nodal_dofs[c], basis.facet_dofs[c]])
        vector[dofs] = values[c][dofs]
    return vector


def test_membrane_form_of_the_mode_is_the_curvature_energy(interface):
    # S(w, w) for w = ζ cos nθ e_r is γ ζ² π (n²-1)/R (module doc, k = 0); P2 on h = 1 µm: 1e-3.
    R, n, zeta, gamma = 8.0, 2, 0.01, 400.0

    def field(x):
        r = np.hypot(*x)
        theta = np.arctan2(x[1], x[0])
        return zeta * np.cos(n * theta) * x / np.where(r > 0, r, 1)

    w = _interpolant(interface, field)
    S = membrane_form(gamma, 0.0).assemble(interface)
    assert w @ S @ w == pytest.approx(gamma * zeta**2 * math.pi * (n * n - 1) / R, rel=1e-3)


@pytest.mark.parametrize("motion", ["translation", "rotation"])
def test_rigid_motions_cost_nothing(interface, motion):
    # Translation and rotation leave the tension and the enclosed area alone: S(w, w) = 0 (with k > 0,
    # so both terms are checked).  Measured 6e-12 and 6e-16 (round-off of the cancelling γ terms);
    # the bar is 1e-8 of the mode energy of a displacement of the same size (γ |w|² π 3 / R).
    size = 1.0 if motion == "translation" else 0.01

    def field(x):
        return np.array([np.ones_like(x[0]), np.zeros_like(x[0])]) if motion == "translation" \
            else size * np.array([-x[1], x[0]]) / 8.0

    w = _interpolant(interface, field)
    S = membrane_form(400.0, 1600.0).assemble(interface)
    assert abs(w @ S @ w) < 1e-8 * 400.0 * size**2 * math.pi * 3 / 8.0
