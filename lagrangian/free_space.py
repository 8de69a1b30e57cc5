r"""Regularized Stokeslets in the unbounded plane, with the channel's interface.

:class:`lagrangian.cell.CellModel` asks its ``channel`` for the fluid velocity
at the cell's own nodes (``velocity_at_forces``) and for the linear map from
those forces to those velocities (``mobility``), and its geometry for
``wall_distance`` and ``contains``.  :class:`FreeSpaceStokeslets` gives the
same calls for a cell alone in the plane: no walls, no inlet or outlet, no
pressure drop, so the velocity at the nodes is the free-space sum of
:mod:`lagrangian.stokeslets`,

.. math:: 4\pi\mu\,\mathbf u(\mathbf X_i) = \sum_k
          \mathrm{iso}_\varepsilon(r_{ik})\,\mathbf f_k
          + \mathrm{dyad}_\varepsilon(r_{ik})\,(\mathbf f_k\cdot\mathbf x_{ik})\,\mathbf x_{ik},

the blob of :func:`lagrangian.stokeslets.blob` with one size ``ε`` for every
force.  In 2D the Stokeslet grows like ``ln r`` and the velocity of a force
set is defined up to a constant unless the forces sum to zero; the cell's
do (the membrane's sum telescopes, the network's are internal), so the
velocity is that of the unbounded fluid at rest at infinity.

The sums are the numpy functions of :mod:`lagrangian.stokeslets` (the
paper's 66 nodes make a 132 x 132 matrix: no compiled loop is needed).
"""

from __future__ import annotations

import numpy as np

from lagrangian.stokeslets import velocity, velocity_matrix


class FreeSpaceStokeslets:
    """The unbounded fluid of viscosity ``mu``, forces spread by blobs of size ``epsilon``.

    Duck-types :class:`lagrangian.stokeslets.ChannelStokeslets` for
    :class:`lagrangian.cell.CellModel` (module doc).

    Parameters
    ----------
    epsilon : float
        Blob size ``ε`` (µm).
    mu : float
        Viscosity ``μ`` (Pa·s = pN·s/µm²).
    """

    def __init__(self, epsilon: float, mu: float) -> None:
        if not (epsilon > 0 and mu > 0):
            raise ValueError(f"epsilon and mu must be positive, got {epsilon!r}, {mu!r}")
        self.epsilon, self.force_epsilon, self.mu = float(epsilon), float(epsilon), float(mu)

    def velocity_at_forces(self, pressure_drop: float, force_points: np.ndarray,
                           forces: np.ndarray) -> tuple[np.ndarray, None]:
        """Velocity at ``force_points`` of ``forces`` there, shape ``(n, 2)``, and ``None``.

        ``pressure_drop`` is accepted for the channel's signature and must be
        0: nothing drives the unbounded fluid but the forces.
        """
        if pressure_drop != 0:
            raise ValueError(f"the unbounded fluid has no pressure drop, got {pressure_drop!r}")
        X = np.atleast_2d(np.asarray(force_points, dtype=float))
        return velocity(X, X, np.asarray(forces, dtype=float).reshape(-1, 2), self.epsilon, self.mu), None

    def mobility(self, force_points: np.ndarray, single: bool = False) -> np.ndarray:
        """The matrix ``M`` with ``velocity_at_forces(0, X, F)[0].ravel() = M @ F.ravel()``.

        ``single`` is accepted for the channel's signature; the matrix is
        built in double precision (it costs no solve here).
        """
        X = np.atleast_2d(np.asarray(force_points, dtype=float))
        return velocity_matrix(X, X, self.epsilon, self.mu)

    @staticmethod
    def wall_distance(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """No wall: infinite distance, zero direction (Eq. 60's repulsion vanishes)."""
        points = np.atleast_2d(points)
        return np.full(len(points), np.inf), np.zeros((len(points), 2))

    @staticmethod
    def contains(points: np.ndarray) -> np.ndarray:
        """Every point is in the fluid."""
        return np.ones(len(np.atleast_2d(points)), dtype=bool)
