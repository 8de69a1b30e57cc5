r"""The membrane–cortex: a contractile elastic closed curve (Eqs. 58–59).

The membrane is the boundary loop of the cell mesh: nodes
:math:`\mathbf X_0, \dots, \mathbf X_{N-1}`, counter-clockwise, closed
(node ``N`` is node ``0``).  Segment ``j+1/2`` joins :math:`\mathbf X_j` to
:math:`\mathbf X_{j+1}`; in the arrays below it has index ``j``.  Its
reference length :math:`ds_{j+1/2}` comes from the reference configuration
and is passed in, because the membrane keeps (or relaxes) its own reference.

Tension and force
-----------------
With the segment vector :math:`\mathbf e_j = \mathbf X_{j+1} - \mathbf X_j`,
its length :math:`L_j` and unit tangent :math:`\hat\tau_j = \mathbf e_j/L_j`,
the finite difference of the stretch is
:math:`|\partial \mathbf X/\partial s|_{j+1/2} = L_j / ds_j`, and Eq. 59 gives
the segment tension (pN/µm)

.. math:: T_{j+1/2} = \gamma + k\left(\frac{L_j}{ds_j} - 1\right).

Eq. 58, :math:`\mathbf f = \partial (T\hat\tau)/\partial s`, differenced on
the closed curve at node ``j`` over its length
:math:`\Delta s_j = (ds_{j-1/2} + ds_{j+1/2})/2`, is the force density
(pN/µm², i.e. Pa: force per unit depth per unit reference length)

.. math:: \mathbf f_j = \frac{T_{j+1/2}\hat\tau_{j+1/2} - T_{j-1/2}\hat\tau_{j-1/2}}{\Delta s_j},

and the nodal force (per unit depth, pN/µm) is
:math:`\mathbf F_j = \mathbf f_j\,\Delta s_j = T_{j+1/2}\hat\tau_{j+1/2} - T_{j-1/2}\hat\tau_{j-1/2}`.

The force is minus the gradient of a discrete energy
------------------------------------------------------
The continuum energy whose variation is Eq. 58 with Eq. 59 is
:math:`E = \int [\gamma |\mathbf X_s| + \tfrac k2 (|\mathbf X_s| - 1)^2]\,ds`.
Replacing :math:`|\mathbf X_s|` by :math:`L_j/ds_j` on each segment gives

.. math:: E = \sum_j \left[\gamma L_j + \frac k2 \frac{(L_j - ds_j)^2}{ds_j}\right],
          \qquad \frac{\partial E}{\partial L_j} = \gamma + k\frac{L_j - ds_j}{ds_j} = T_{j+1/2}.

:math:`\mathbf X_j` enters only :math:`L_j` (as its start, with
:math:`\partial L_j/\partial \mathbf X_j = -\hat\tau_j`) and :math:`L_{j-1}` (as
its end, :math:`\partial L_{j-1}/\partial \mathbf X_j = \hat\tau_{j-1}`), so

.. math:: -\frac{\partial E}{\partial \mathbf X_j} = T_{j+1/2}\hat\tau_{j+1/2} - T_{j-1/2}\hat\tau_{j-1/2} = \mathbf F_j

exactly, for any curve and any reference lengths.  Two consequences the
tests check: the forces sum to zero (the sum telescopes) and exert no net
torque (:math:`\sum_j \mathbf X_j\times\mathbf F_j = -\sum_j T_{j+1/2}\,\mathbf e_j\times\hat\tau_j = 0`),
as they must for an energy invariant under translation and rotation.

The regular polygon
-------------------
For a regular N-gon of circumradius ``r`` (side :math:`L = 2r\sin(\pi/N)`) at
uniform tension ``T``, consecutive tangents turn by the exterior angle
:math:`2\pi/N`, so :math:`|\hat\tau_{j+1/2} - \hat\tau_{j-1/2}| = 2\sin(\pi/N)` and
the force points to the centre with

.. math:: |\mathbf F_j| = 2T\sin(\pi/N), \qquad
          |\mathbf f_j| = \frac{2T\sin(\pi/N)}{ds} ,

which for rest lengths equal to the sides (``T = γ``) is exactly the
Laplace pressure :math:`\gamma/r` at every ``N``.

Relaxation of the membrane's reference (optional)
-------------------------------------------------
The paper says that "the reference configuration of each structure" relaxes
by Eq. 35, which for the membrane is ambiguous.  The 1D analogue used here
takes the stretch :math:`A_j = L_j/ds_j` (constant per segment, as ``A`` is
per triangle) as the deformation gradient of the curve.  Eq. 35 in 1D,
:math:`A\,\dot s = (X - s)/\lambda_T`, differenced across a segment, reads
:math:`A_j\,\dot{ds}_j = (L_j - ds_j)/\lambda_T`, i.e.

.. math:: \frac{d\,ds_j}{dt} = \frac{L_j - ds_j}{\lambda_T A_j}
          = \frac{ds_j\,(L_j - ds_j)}{\lambda_T L_j}.

This is exactly the 1D Eq. 22: with the stretching rate of the segment
:math:`\partial U/\partial X = \dot L_j/L_j`,
:math:`\dot A_j = A_j\dot L_j/L_j - A_j\,\dot{ds}_j/ds_j`, so
:math:`\lambda_T(\dot A_j - A_j \dot L_j/L_j) = -\lambda_T A_j\,\dot{ds}_j/ds_j = 1 - A_j`.
At fixed ``L`` the stretch relaxes exponentially,
:math:`A_j - 1 = (A_j(0) - 1)e^{-t/\lambda_T}` (equivalently ``1/ds`` relaxes
exponentially to ``1/L``).  The simpler law
:math:`\dot{ds} = (L - ds)/\lambda_T` (``ds`` relaxing exponentially) agrees
with it to first order in the strain ``A - 1`` but does not reproduce Eq. 22;
it is not provided.  Relaxation removes only the elastic part
``k(A - 1)`` of the tension: the resting tension ``γ`` is active (cortical
contraction) and stays.

All functions are pure and vectorised over the nodes (:mod:`lagrangian.ring` for the
closed curve); none checks for self-intersection.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from lagrangian.ring import following, preceding

__all__ = [
    "energy",
    "force_density",
    "forces",
    "node_lengths",
    "reference_length_rate",
    "segment_lengths",
    "stiffness",
    "tensions",
]


def _segments(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # Segment j joins node j to node j+1 of the closed curve.
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or X.shape[1] != 2 or X.shape[0] < 3:
        raise ValueError(f"a closed curve needs positions of shape (N >= 3, 2), got {X.shape}")
    e = following(X) - X
    return e, np.hypot(e[:, 0], e[:, 1])


def _check_reference(ds: np.ndarray, n: int) -> np.ndarray:
    ds = np.asarray(ds, dtype=float)
    if ds.shape != (n,):
        raise ValueError(f"reference lengths must have shape ({n},), got {ds.shape}")
    if not np.all(ds > 0):  # also rejects NaN
        raise ValueError("reference segment lengths must be positive")
    return ds


def segment_lengths(X: np.ndarray) -> np.ndarray:
    """Lengths ``L_j = |X_{j+1} - X_j|`` of the segments of the closed curve.

    Applied to the reference configuration this gives the reference lengths
    ``ds`` the other functions take.

    Parameters
    ----------
    X : ndarray, shape (N, 2)
        Node positions, in order along the curve (µm).

    Returns
    -------
    ndarray, shape (N,)
        Entry ``j`` is segment ``j+1/2``, from node ``j`` to node ``j+1`` (µm).
    """
    return _segments(X)[1]


def node_lengths(ds: np.ndarray) -> np.ndarray:
    """Length of curve belonging to each node, ``Δs_j = (ds_{j-1/2} + ds_{j+1/2}) / 2``.

    Parameters
    ----------
    ds : ndarray, shape (N,)
        Segment lengths (reference or current), entry ``j`` for segment ``j+1/2``.

    Returns
    -------
    ndarray, shape (N,)
        The weights that turn nodal forces into force densities (Eq. 58's
        difference quotient); they sum to the length of the curve.
    """
    ds = np.asarray(ds, dtype=float)
    return 0.5 * (ds + preceding(ds))


def tensions(X: np.ndarray, ds: np.ndarray, gamma: float, k: float) -> np.ndarray:
    """Tension of each segment, ``T = γ + k (L/ds - 1)`` (Eq. 59).

    Parameters
    ----------
    X : ndarray, shape (N, 2)
        Current node positions, counter-clockwise (µm).
    ds : ndarray, shape (N,)
        Reference segment lengths (µm).
    gamma : float
        Resting tension ``γ`` (pN/µm).
    k : float
        Elastic stiffness ``k`` (pN/µm).

    Returns
    -------
    ndarray, shape (N,)
        ``T_{j+1/2}`` (pN/µm); equals ``γ`` where ``L = ds``.
    """
    _, L = _segments(X)
    ds = _check_reference(ds, len(L))
    return gamma + k * (L / ds - 1.0)


def forces(X: np.ndarray, ds: np.ndarray, gamma: float, k: float) -> np.ndarray:
    """Nodal membrane force ``F_j = T_{j+1/2} τ_{j+1/2} - T_{j-1/2} τ_{j-1/2}`` (Eq. 58 × Δs_j).

    Force per unit depth (pN/µm), not a density; it is exactly ``-∂E/∂X_j``
    of :func:`energy` (module docstring).

    Parameters
    ----------
    X : ndarray, shape (N, 2)
        Current node positions, counter-clockwise (µm).
    ds : ndarray, shape (N,)
        Reference segment lengths (µm).
    gamma, k : float
        ``γ`` and ``k`` of Eq. 59 (pN/µm).

    Returns
    -------
    ndarray, shape (N, 2)
    """
    e, L = _segments(X)
    ds = _check_reference(ds, len(L))
    T = gamma + k * (L / ds - 1.0)
    # T τ = T e / L per segment; the node takes its outgoing minus its incoming one.
    pull = (T / L)[:, None] * e
    return pull - preceding(pull)


def stiffness(X: np.ndarray, ds: np.ndarray, gamma: float, k: float) -> sp.csr_matrix:
    r"""The exact derivative ``∂F/∂X`` of :func:`forces` on ``X.ravel()``, sparse ``(2N, 2N)``.

    Segment ``j`` pulls node ``j`` with ``T_j τ_j`` and node ``j+1`` with its
    opposite, and :math:`\partial(T\hat\tau)/\partial\mathbf e =
    \frac{k}{ds}\hat\tau\hat\tau^T + \frac TL(I - \hat\tau\hat\tau^T) = K_j`
    (the stretch along the segment, the turn of its direction across), so
    ``∂F_j/∂X_{j+1} = K_j``, ``∂F_j/∂X_{j-1} = K_{j-1}`` and
    ``∂F_j/∂X_j = -K_j - K_{j-1}``: the negative of the energy's Hessian,
    symmetric.  For a Jacobian of anything the forces move (the tests hold it
    to finite differences).

    Parameters
    ----------
    X, ds, gamma, k
        As for :func:`forces`.
    """
    e, L = _segments(X)
    ds = _check_reference(ds, len(L))
    n = len(L)
    T = gamma + k * (L / ds - 1.0)
    tau = e / L[:, None]
    along = tau[:, :, None] * tau[:, None, :]
    K = (k / ds)[:, None, None] * along + (T / L)[:, None, None] * (np.eye(2) - along)
    nodes = np.arange(n)
    after = (nodes + 1) % n
    # Blocks (row node, column node, 2x2): K_j at (j, j+1) and (j+1, j), -K_j at (j, j) and (j+1, j+1).
    rows = np.concatenate([nodes, after, nodes, after])
    cols = np.concatenate([after, nodes, nodes, after])
    blocks = np.concatenate([K, K, -K, -K])
    r = (2 * rows[:, None, None] + np.arange(2)[None, :, None]) * np.ones((1, 1, 2), dtype=int)
    c = (2 * cols[:, None, None] + np.arange(2)[None, None, :]) * np.ones((1, 2, 1), dtype=int)
    return sp.csr_matrix((blocks.ravel(), (r.ravel(), c.ravel())), shape=(2 * n, 2 * n))


def force_density(X: np.ndarray, ds: np.ndarray, gamma: float, k: float) -> np.ndarray:
    """Membrane force density ``f_j = ∂(Tτ)/∂s`` at the nodes (Eq. 58).

    Parameters
    ----------
    X, ds, gamma, k
        As for :func:`forces`.

    Returns
    -------
    ndarray, shape (N, 2)
        ``F_j / Δs_j`` with the reference node lengths ``Δs_j`` of
        :func:`node_lengths` (pN/µm², i.e. Pa).
    """
    return forces(X, ds, gamma, k) / node_lengths(ds)[:, None]


def energy(X: np.ndarray, ds: np.ndarray, gamma: float, k: float) -> float:
    """Discrete membrane energy ``E = Σ_j [γ L_j + k/2 (L_j - ds_j)² / ds_j]``.

    Parameters
    ----------
    X, ds, gamma, k
        As for :func:`forces`.

    Returns
    -------
    float
        Energy per unit depth (pN·µm/µm = pN); :func:`forces` is minus its gradient.
    """
    _, L = _segments(X)
    ds = _check_reference(ds, len(L))
    return float(np.sum(gamma * L + 0.5 * k * (L - ds) ** 2 / ds))


def reference_length_rate(X: np.ndarray, ds: np.ndarray, relaxation_time: float) -> np.ndarray:
    """Rate of the membrane's reference lengths, ``d(ds)/dt = ds (L - ds) / (λ_T L)``.

    The 1D Eq. 35, equivalent to the 1D Eq. 22 for the stretch ``A = L/ds``
    (module docstring); its only fixed point is ``ds = L``.

    Parameters
    ----------
    X : ndarray, shape (N, 2)
        Current node positions (µm).
    ds : ndarray, shape (N,)
        Reference segment lengths (µm).
    relaxation_time : float
        ``λ_T`` (s); ``inf`` keeps the reference fixed (zero rate, none computed).

    Returns
    -------
    ndarray, shape (N,)
        µm/s.
    """
    _, L = _segments(X)
    ds = _check_reference(ds, len(L))
    if math.isinf(relaxation_time):
        return np.zeros_like(ds)
    if not relaxation_time > 0:
        raise ValueError(f"relaxation_time must be positive, got {relaxation_time!r}")
    return ds * (L - ds) / (relaxation_time * L)
