r"""Shared weak forms for the network-velocity problems (scikit-fem).

Bilinear forms act on a vector field :math:`\mathbf U` with test field
:math:`\mathbf V`; the functionals integrate a squared misfit of a discrete
vector field ``w['u']`` against a radial profile, at the quadrature points
(``Basis.probes`` does not work on quadratic meshes).

* ``mass``:              :math:`(\mathbf U, \mathbf V)`
* ``laplace_grad_div``:  :math:`(\nabla\mathbf U, \nabla\mathbf V)
  + (\nabla\cdot\mathbf U, \nabla\cdot\mathbf V)`, the weak form of
  :math:`-(\Delta\mathbf U + \nabla\nabla\cdot\mathbf U)
  = -\nabla\cdot(2 D(\mathbf U))` for test fields vanishing on the boundary.
* ``radial_misfit(exact)``: :math:`(\mathbf U\cdot\mathbf e_r - f(r))^2`.
* ``azimuthal_square``:  :math:`(\mathbf U\cdot\mathbf e_\theta)^2`.
* ``unit``:              :math:`1` (area of the mesh domain).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from skfem import BilinearForm, Functional
from skfem.helpers import ddot, div, dot, grad


@BilinearForm
def mass(u, v, w):
    return dot(u, v)


@BilinearForm
def laplace_grad_div(u, v, w):
    return ddot(grad(u), grad(v)) + div(u) * div(v)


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


@Functional
def azimuthal_square(w):
    _, _, e_theta = _polar(w.x)
    return dot(w['u'], e_theta) ** 2


@Functional
def unit(w):
    return np.ones_like(w.x[0])
