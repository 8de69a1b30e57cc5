r"""Shared weak forms for the network-velocity problems (scikit-fem).

Bilinear forms act on a vector field :math:`\mathbf U` with test field
:math:`\mathbf V` (or, for the fluid of :mod:`pvfem.coupled`, a velocity
:math:`\mathbf u`, test :math:`\mathbf v`, and a pressure test function
:math:`q`); the functionals integrate a misfit of a discrete field
``w['u']`` against a radial profile, at the quadrature points
(``Basis.probes`` does not work on quadratic meshes).

* ``mass``:              :math:`(\mathbf U, \mathbf V)`
* ``laplace_grad_div``:  :math:`(\nabla\mathbf U, \nabla\mathbf V)
  + (\nabla\cdot\mathbf U, \nabla\cdot\mathbf V)`, the weak form of
  :math:`-(\Delta\mathbf U + \nabla\nabla\cdot\mathbf U)
  = -\nabla\cdot(2 D(\mathbf U))` for test fields vanishing on the boundary.
* ``vector_laplace``:    :math:`(\nabla\mathbf u, \nabla\mathbf v)`, the weak
  form of :math:`-\Delta\mathbf u` (fluid viscosity, Eq. 32).
* ``grad_div``:          :math:`(\nabla\cdot\mathbf u, \nabla\cdot\mathbf v)`
  (grad-div stabilisation of the fluid, consistent as
  :math:`\nabla\cdot\mathbf u = 0`).
* ``divergence``:        :math:`(\nabla\cdot\mathbf u, q)`, trial vector field,
  scalar test function: assembled with ``(vector_basis, scalar_basis)`` it is
  the matrix :math:`B` of the continuity equation (Eq. 33), and
  :math:`-B^T` is the pressure gradient term :math:`-(p, \nabla\cdot\mathbf
  v)`.
* ``unit_load``:         :math:`(1, q)`, so that :math:`\int p = ` ``unit_load
  @ p`` for a scalar field.
* ``radial_misfit(exact)``: :math:`(\mathbf U\cdot\mathbf e_r - f(r))^2`.
* ``profile_difference(exact, power)``: :math:`(p - f(r))^k` of a scalar
  field ``w['u']``.
* ``azimuthal_square``:  :math:`(\mathbf U\cdot\mathbf e_\theta)^2`.
* ``unit``:              :math:`1` (area of the mesh domain).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from skfem import BilinearForm, Functional, LinearForm
from skfem.helpers import ddot, div, dot, grad


@BilinearForm
def mass(u, v, w):
    return dot(u, v)


@BilinearForm
def laplace_grad_div(u, v, w):
    return ddot(grad(u), grad(v)) + div(u) * div(v)


@BilinearForm
def vector_laplace(u, v, w):
    return ddot(grad(u), grad(v))


@BilinearForm
def grad_div(u, v, w):
    return div(u) * div(v)


@BilinearForm
def divergence(u, q, w):
    return div(u) * q


@LinearForm
def unit_load(q, w):
    return q


def _polar(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Radius and unit vectors e_r, e_theta at points x of shape (2, ...)."""
    r = np.sqrt(x[0] ** 2 + x[1] ** 2)
    safe = np.where(r > 0.0, r, 1.0)  # quadrature points are never at r = 0
    e_r = x / safe
    e_theta = np.array([-e_r[1], e_r[0]])
    return r, e_r, e_theta


def radial_misfit(exact: Callable[[np.ndarray], np.ndarray]) -> Functional:
    """Functional (U.e_r - exact(r))^2 of the discrete field ``u``."""

    @Functional
    def misfit(w):
        r, e_r, _ = _polar(w.x)
        return (dot(w['u'], e_r) - exact(r)) ** 2

    return misfit


def profile_difference(exact: Callable[[np.ndarray], np.ndarray],
                       power: int) -> Functional:
    """Functional (p - exact(r))^power of the discrete scalar field ``u``."""

    @Functional
    def difference(w):
        r, _, _ = _polar(w.x)
        return (w['u'] - exact(r)) ** power

    return difference


@Functional
def azimuthal_square(w):
    _, _, e_theta = _polar(w.x)
    return dot(w['u'], e_theta) ** 2


@Functional
def unit(w):
    return np.ones_like(w.x[0])
