r"""Repulsion of the membrane by the channel walls (Eq. 60), and catching a crossing.

Within ``δ_w`` of a wall the membrane feels (Eq. 60)

.. math:: \mathbf f^{\text{mem}}_{\text{repulsive}} =
          \begin{cases} k_{\text{repulsive}}\,(\delta_w - d)\,\hat{\mathbf m}, & d < \delta_w,\\
                        0, & d \ge \delta_w,\end{cases}

with ``d`` the distance from the node to the nearest wall point.

Direction: away from the nearest wall point, not along the membrane normal
----------------------------------------------------------------------------
Eq. 60 writes :math:`-k(\delta_w - d)\hat n` with :math:`\hat n` the membrane's
outward normal.  Here :math:`\hat{\mathbf m}` is the unit vector from the
nearest wall point toward the node, which is what
``comparisons.geometry.ChannelGeometry.wall_distance`` returns.  Where the
membrane lies along a flat wall (the situation the paper describes, Fig. 9)
its outward normal points into the wall and the two agree.  They differ where
the paper's choice is ill defined: at the channel's step corners, where the
nearest wall point is the corner and "the wall's side" changes, and wherever
the membrane is not parallel to the wall (a node at the cell's front touching
a step face), where :math:`-\hat n` would push the node *along* the wall, or
even toward it, instead of away.  Pushing straight away from the nearest wall
point is also the gradient of the potential
:math:`\tfrac k2(\delta_w - d)^2`, so the repulsion stores energy and cannot
pump it.  The force is continuous in ``d``: it grows linearly from zero at
``d = δ_w``.

Units, and an ambiguity of Table 1
----------------------------------
Table 1 gives :math:`k_{\text{repulsive}} = 19` kPa.  Read literally,
19 kPa = 19 000 pN/µm², and :math:`k(\delta_w - d)` is a force per unit depth
(pN/µm), the unit of a *nodal* force of this 2D model.  Eq. 60, however, is a
force density on the membrane like Eq. 58 (pN/µm², force per unit depth per
unit membrane length), which would need ``k`` in pN/µm³.  This module follows
the equation: :func:`repulsion_density` returns :math:`k(\delta_w - d)` as a
density and :func:`repulsion_forces` multiplies it by the node's membrane
length, so the paper's number is used as ``k = 19 000 pN/µm³``.  With the
paper's node spacing of about 2 µm, the other reading (``k(δ_w - d)`` as the
nodal force) would be half as stiff.

Stiffness, for the linearly implicit time integrators
------------------------------------------------------
Inside the layer the nodal force's derivative is
:math:`\partial\mathbf F_j/\partial\mathbf X_j = -k\,\Delta s_j\,\hat{\mathbf m}\hat{\mathbf m}^T`
for a flat wall (near a corner there is also the tangential term
:math:`k\Delta s_j(\delta_w - d)/d\,(I - \hat{\mathbf m}\hat{\mathbf m}^T)`,
left out); outside it is zero.  The jump at ``d = δ_w`` is what a
Jacobian-based (Rosenbrock-W) step cannot see from the soft side: a
Jacobian taken while a node is just outside the layer makes the next step
explicit in the stiffest force of the cell, and the node can chatter in and
out of the layer.  Giving such nodes the stiffness in advance is worse: it
slows their approach by ``1 + γ Δt k`` and the error estimate, whose two
solutions share the Jacobian, cannot see it (measured in
:mod:`lagrangian.adaptive`).  :func:`repulsion_stiffness` is therefore the
exact derivative only, for callers that assemble an analytic Jacobian.

A node that has crossed a wall
------------------------------
Beyond the wall ``d`` is again positive and :math:`\hat{\mathbf m}` points
*out* of the channel, so the repulsion would push a crossed node further out.
A crossing cannot be repaired and must stop the run:
:func:`check_inside` raises :class:`~lagrangian.diagnostics.NumericalFailure`
from a containment test the caller makes (``ChannelGeometry.contains``; this
package does not import ``comparisons``).  A node exactly on the wall has
``d = 0`` and no direction (the geometry returns a zero vector), so it feels
no force; ``contains`` counts it as outside, so it is caught too.
"""

from __future__ import annotations

import math

import numpy as np

from lagrangian.diagnostics import NumericalFailure
from lagrangian.ring import following

__all__ = ["DEFAULT_CAUSE", "check_inside", "repulsion_density", "repulsion_forces", "repulsion_stiffness"]

DEFAULT_CAUSE = (
    "the time step is too large for the wall repulsion's stiffness (the node moved more "
    "than δ_w in one step before the repulsion could stop it: tighten the tolerance or use "
    "a stiff scheme), or δ_w is below the resolution of the flow (the Stokeslet "
    "regularisation and the wall spacing are much coarser than δ_w, so the flow carries the "
    "node through the repulsive layer)"
)
"""The likely cause :func:`check_inside` names when the caller gives none."""


def _check_geometry(distance: np.ndarray, direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    distance = np.asarray(distance, dtype=float)
    direction = np.asarray(direction, dtype=float)
    if distance.ndim != 1 or direction.shape != (len(distance), 2):
        raise ValueError(
            f"distance must have shape (n,) and direction (n, 2), got {distance.shape} and {direction.shape}"
        )
    return distance, direction


def repulsion_density(
    distance: np.ndarray, direction: np.ndarray, k_repulsive: float, delta_w: float
) -> np.ndarray:
    """Repulsive force density ``k_rep (δ_w - d)`` away from the nearest wall (Eq. 60).

    Parameters
    ----------
    distance : ndarray, shape (n,)
        ``d``, distance of each membrane node to the nearest solid wall (µm).
    direction : ndarray, shape (n, 2)
        Unit vector from that wall point toward the node (zero where ``d = 0``).
    k_repulsive : float
        ``k_repulsive`` (pN/µm³ as this module reads Table 1's 19 kPa; module docstring).
    delta_w : float
        Range ``δ_w`` of the repulsion (µm).

    Returns
    -------
    ndarray, shape (n, 2)
        Force density on each node (pN/µm²); exactly zero where ``d >= δ_w``.
    """
    distance, direction = _check_geometry(distance, direction)
    if not delta_w > 0:
        raise ValueError(f"delta_w must be positive, got {delta_w!r}")
    if not k_repulsive >= 0:
        raise ValueError(f"k_repulsive must be >= 0, got {k_repulsive!r}")
    penetration = np.maximum(delta_w - distance, 0.0)
    return (k_repulsive * penetration)[:, None] * direction


def repulsion_forces(
    distance: np.ndarray,
    direction: np.ndarray,
    lengths: np.ndarray,
    k_repulsive: float,
    delta_w: float,
) -> np.ndarray:
    """Nodal repulsive force: :func:`repulsion_density` times each node's membrane length.

    Parameters
    ----------
    distance, direction, k_repulsive, delta_w
        As for :func:`repulsion_density`.
    lengths : ndarray, shape (n,)
        Membrane length belonging to each node (µm), e.g.
        ``lagrangian.membrane.node_lengths`` of the reference lengths (the weights
        that turn the membrane's own forces into densities) or of the current ones.

    Returns
    -------
    ndarray, shape (n, 2)
        Force per unit depth on each node (pN/µm).
    """
    lengths = np.asarray(lengths, dtype=float)
    if lengths.shape != np.shape(distance):
        raise ValueError(f"lengths must have shape {np.shape(distance)}, got {lengths.shape}")
    return repulsion_density(distance, direction, k_repulsive, delta_w) * lengths[:, None]


def repulsion_stiffness(
    distance: np.ndarray,
    direction: np.ndarray,
    lengths: np.ndarray,
    k_repulsive: float,
    delta_w: float,
) -> np.ndarray:
    """Per-node stiffness ``-∂F_j/∂X_j = k_rep Δs_j m mᵀ`` of the repulsion (exact at a flat wall).

    Parameters
    ----------
    distance, direction, lengths, k_repulsive, delta_w
        As for :func:`repulsion_forces`.

    Returns
    -------
    ndarray, shape (n, 2, 2)
        Symmetric positive semi-definite blocks (pN/µm per µm); zero where
        ``d >= δ_w``.  A caller's Jacobian of the velocities subtracts them
        times its mobility.
    """
    distance, direction = _check_geometry(distance, direction)
    lengths = np.asarray(lengths, dtype=float)
    if lengths.shape != distance.shape:
        raise ValueError(f"lengths must have shape {distance.shape}, got {lengths.shape}")
    if not delta_w > 0:
        raise ValueError(f"delta_w must be positive, got {delta_w!r}")
    weight = np.where(distance < delta_w, k_repulsive * lengths, 0.0)
    return weight[:, None, None] * direction[:, :, None] * direction[:, None, :]


def check_inside(
    t: float,
    X: np.ndarray,
    inside: np.ndarray,
    *,
    nodes: np.ndarray | None = None,
    distance: np.ndarray | None = None,
    likely_cause: str = DEFAULT_CAUSE,
) -> None:
    """Raise :class:`NumericalFailure` if any membrane node has crossed a wall.

    Parameters
    ----------
    t : float
        Time of the state, for the message (s).
    X : ndarray, shape (n, 2)
        Membrane node positions (µm).
    inside : ndarray of bool, shape (n,)
        Whether each node is inside the channel (the caller's
        ``ChannelGeometry.contains(X)``; a node on the wall is outside).
    nodes : ndarray of int, shape (n,), optional
        Mesh index of each membrane node, so the message names the mesh node;
        by default the position along the membrane.
    distance : ndarray, shape (n,), optional
        Distance of each node to the nearest wall, to say how far beyond it the node is.
    likely_cause : str, optional
        What the caller believes went wrong; :data:`DEFAULT_CAUSE` by default.

    Raises
    ------
    NumericalFailure
        Naming the time, the first node outside, its position and the likely cause.
    """
    inside = np.asarray(inside, dtype=bool)
    X = np.asarray(X, dtype=float)
    if inside.shape != (X.shape[0],):
        raise ValueError(f"inside must have shape ({X.shape[0]},), got {inside.shape}")
    outside = np.flatnonzero(~inside)
    if outside.size == 0:
        return
    j = int(outside[0])
    label = f"membrane node {j}" if nodes is None else f"membrane node {j} (mesh node {int(nodes[j])})"
    beyond = "" if distance is None else f", {float(distance[j]):.3g} µm beyond the wall"
    raise NumericalFailure(
        f"membrane crossed a channel wall at t = {t:.6g} s: {label} at "
        f"({X[j, 0]:.6g}, {X[j, 1]:.6g}) µm is outside the channel{beyond} "
        f"({outside.size} of {X.shape[0]} membrane nodes outside); likely cause: {likely_cause}"
    )


def check_not_pierced(
    t: float,
    X: np.ndarray,
    wall_points: np.ndarray,
    *,
    tolerance: float = 0.0,
    corner_radius: float = 0.0,
    nodes: np.ndarray | None = None,
    likely_cause: str = DEFAULT_CAUSE,
) -> None:
    """Raise :class:`NumericalFailure` if a wall point lies deeper inside the closed membrane
    ``X`` than its chord allows.

    Eq. 60 acts on membrane nodes, so a wall corner can pass *between* two
    nodes while both stay in the fluid: the cell is then impaled on the
    corner and :func:`check_inside` sees nothing.  Testing the walls'
    vertices against the membrane polygon catches it.  A membrane of
    straight segments wrapped around a *rounded* corner cuts into it by up
    to the sagitta of the chord (:func:`chord_sagitta` of the nearest
    membrane segment's length and ``corner_radius``): that much is the
    discretisation, not a failure.

    Parameters
    ----------
    t : float
        Time of the state (s).
    X : ndarray, shape (n, 2)
        Membrane nodes in order around the cell (µm).
    wall_points : ndarray, shape (m, 2)
        Wall vertices: the corners, and the vertices of rounded corners (µm).
    tolerance : float, optional
        Depth inside the membrane polygon always allowed (µm; e.g. ``δ_w``).
    corner_radius : float, optional
        Radius of the walls' rounded corners (µm); 0 for sharp corners.
    nodes : ndarray of int, shape (n,), optional
        Mesh index of each membrane node, for the message.
    likely_cause : str, optional
        What the caller believes went wrong.
    """
    from matplotlib.path import Path

    X = np.asarray(X, dtype=float)
    wall_points = np.atleast_2d(np.asarray(wall_points, dtype=float))
    if wall_points.size == 0:
        return
    inside = np.flatnonzero(Path(X).contains_points(wall_points))
    if inside.size == 0:
        return
    # Depth of each enclosed wall point: its distance to the nearest membrane segment.
    a, b = X, following(X)
    ab = b - a
    q = wall_points[inside][:, None, :]
    u = np.clip(np.einsum("pij,ij->pi", q - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    distance = np.linalg.norm(a + u[..., None] * ab - q, axis=-1)
    nearest = distance.argmin(axis=1)
    depth = distance.min(axis=1)
    lengths = np.linalg.norm(ab, axis=1)
    allowed = np.array([max(tolerance, chord_sagitta(lengths[j], corner_radius)) for j in nearest])
    if np.all(depth <= allowed):
        return
    worst = int(np.argmax(depth - allowed))
    corner = wall_points[inside[worst]]
    j = int(nearest[worst])
    k = (j + 1) % len(X)
    label = f"{j} and {k}" if nodes is None else f"{j} and {k} (mesh nodes {int(nodes[j])} and {int(nodes[k])})"
    raise NumericalFailure(
        f"a channel wall pierced the membrane at t = {t:.6g} s: the wall point ({corner[0]:.6g}, "
        f"{corner[1]:.6g}) µm is {depth[worst]:.3g} µm inside the cell (allowed {allowed[worst]:.3g}), between "
        f"membrane nodes {label}, {float(np.linalg.norm(ab[j])):.3g} µm apart; likely cause: {likely_cause}"
    )


def chord_sagitta(length: float, radius: float) -> float:
    """How far a straight chord of ``length`` cuts into a circle of ``radius`` when both its ends
    are on the circle (the whole ``radius`` once the chord is longer than the diameter)."""
    return radius - math.sqrt(max(radius**2 - 0.25 * length**2, 0.0))
