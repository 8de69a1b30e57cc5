r"""Regularized Stokeslets (Cortez 2001) and the channel system of Eqs. 64-67.

Kernels
-------
A force ``f`` spread by the blob

.. math:: \phi_\varepsilon(r) = \frac{3\varepsilon^3}{2\pi (r^2 + \varepsilon^2)^{5/2}},
          \qquad \int_{\mathbb R^2}\phi_\varepsilon = 1,

drives the Stokes flow :math:`\mu\Delta\mathbf u - \nabla p + \mathbf f\phi_\varepsilon
= 0`, :math:`\nabla\cdot\mathbf u = 0` in the plane, whose exact solution is,
with :math:`\mathbf x` the offset from the blob's centre, :math:`r = |\mathbf x|`
and :math:`\rho = \sqrt{r^2 + \varepsilon^2}`,

.. math:: 4\pi\mu\,\mathbf u = -\mathbf f\Big[\ln(\rho + \varepsilon)
          - \frac{\varepsilon(\rho + 2\varepsilon)}{\rho(\rho + \varepsilon)}\Big]
          + (\mathbf f\cdot\mathbf x)\,\mathbf x\,\frac{\rho + 2\varepsilon}{\rho(\rho + \varepsilon)^2},

.. math:: p = \frac{\mathbf f\cdot\mathbf x}{2\pi}\,
          \frac{r^2 + 2\varepsilon^2 + \varepsilon\rho}{\rho^3(\rho + \varepsilon)}.

(Derivation: :math:`p = \mathbf f\cdot\nabla G_\varepsilon` and :math:`\mu\mathbf u =
(\mathbf f\cdot\nabla)\nabla B_\varepsilon - \mathbf f G_\varepsilon` with
:math:`\Delta G_\varepsilon = \phi_\varepsilon`, :math:`\Delta B_\varepsilon = G_\varepsilon`;
here :math:`G_\varepsilon = \frac1{2\pi}[\ln(\rho + \varepsilon) - \varepsilon/\rho]`.)
Far from the blob they tend to the singular Stokeslet
:math:`4\pi\mu\mathbf u = -\mathbf f\ln r + (\mathbf f\cdot\mathbf x)\mathbf x/r^2`,
:math:`p = \mathbf f\cdot\mathbf x/(2\pi r^2)`.  The tests check both formulas
against the PDE itself (finite differences) and against that far field.  The
velocity is defined up to a constant in 2D (the ``ln``); every system here
imposes velocities, so a constant cancels only where forces sum to zero —
the channel system below does not rely on it.

The kernels are vectorised numpy: a matrix of ``n_targets x n_sources`` 2x2
blocks is built in a handful of array operations.

The channel system (Eqs. 65-67)
-------------------------------
Unknowns: the forces at the wall points, at the inlet and outlet points, and
the Poiseuille amplitude ``u_max``.  Rows: zero velocity at the wall points,
``u = u_max v(y)`` with ``v = (1 - y²/R², 0)`` (Eq. 64) at the inlet and outlet
points, and the mean-pressure condition

.. math:: \frac{1}{2R}\int_{-R}^{R} p_{\text{inlet}}\,dy
          - \frac{1}{2R}\int_{-R}^{R} p_{\text{outlet}}\,dy = \Delta P,

the physical pressure drop that pushes fluid toward the outlet.  (Eq. 67 writes
``S p`` as outlet minus inlet and sets it to ``ΔP``; with the paper's positive
ΔP that would drive the flow backwards, so the sign is read as the text means
it.)  Velocities induced by any other regularized forces (the cell) go to the
right-hand side, as does their pressure.  The geometry-only matrix is
factorised once and every new force set costs triangular solves: a channel
symmetric about its axis (the scenes' stepped one) as two LUs of half the
size, its symmetric and antisymmetric halves, a quarter of the whole LU's
work and half a solve's (:mod:`lagrangian.mirror`; ``mirror=False`` keeps one
LU of the whole).

For an immersed structure that moves with the fluid (the cell), the velocity
at its own points is all that is wanted:
:meth:`ChannelStokeslets.velocity_at_forces` solves and evaluates in one
call, and :meth:`ChannelStokeslets.mobility` gives the linear map from its
forces to those velocities, for Jacobians.  With ``backend="numba"`` (the
default) both sum the kernel with the compiled loops of
:mod:`lagrangian.compiled`; ``"numpy"`` uses the vectorised functions here,
the reference the tests hold them to.  ``pvcell bench --only cell-rhs
--only cell-rhs-numpy`` measures the difference.

The far walls, compressed once
-------------------------------
Most of the channel's points (the wide sections' walls, the inlet and
outlet lines) are far from anywhere the cell goes, and what they exchange
with it is smooth: :class:`lagrangian.far_field.FarFieldExchange` (attached by
:meth:`ChannelStokeslets.compress_far_field`) writes their coupling to a
corridor of forces in a low-rank form once and eliminates them, so that a
right-hand side and a mobility cost sums over the near and skeleton points
and a product with one smaller matrix instead of the whole solve (the
equations and their accuracy are in its docstring; the choice and the
candidates measured against it in :mod:`comparisons.scenes.channel_flow`).
The exchange can go one level further, through a window of the corridor:
around the cell for the flow Jacobian (:meth:`ChannelStokeslets.flow_jacobian_parts`'
``far``), or the fixed tile that holds the cell for the right-hand side
(:meth:`ChannelStokeslets.velocity_at_forces`' ``far``, :meth:`ChannelStokeslets.through`;
:mod:`lagrangian.far_field`'s module doc has why the two differ).
:meth:`ChannelStokeslets.solve` always solves the whole system.

Blob sizes may differ per point (``epsilon`` an array): the numpy kernels
broadcast ε over the sources, and the compiled exchange keeps a second pair
of coefficients for the way back (:func:`lagrangian.compiled.stokeslet_sum_pair`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from lagrangian.far_field import FarFieldExchange, corridor_gap
from lagrangian.mirror import DenseFactor, MirrorFactor, MirrorSymmetry, mirror_pairing
from lagrangian.ring import preceding

BACKENDS = ("numba", "numpy")


def blob(r2: np.ndarray, epsilon: float) -> np.ndarray:
    """``φ_ε`` at squared distances ``r2``."""
    return 3.0 * epsilon**3 / (2.0 * math.pi * (r2 + epsilon**2) ** 2.5)


def _offsets(targets: np.ndarray, sources: np.ndarray) -> np.ndarray:
    return np.asarray(targets, dtype=float)[:, None, :] - np.asarray(sources, dtype=float)[None, :, :]


def velocity_matrix(targets: np.ndarray, sources: np.ndarray, epsilon: float, mu: float) -> np.ndarray:
    """Matrix ``M`` with ``u(targets).ravel() = M @ forces.ravel()``, shape ``(2 n_t, 2 n_s)``.

    Parameters
    ----------
    targets : ndarray, shape (n_t, 2)
    sources : ndarray, shape (n_s, 2)
        Blob centres.
    epsilon : float
        Blob size ``ε``.
    mu : float
        Viscosity ``μ``.
    """
    x = _offsets(targets, sources)
    r2 = np.einsum("tsk,tsk->ts", x, x)
    iso, dyad = _coefficients(r2, epsilon)
    blocks = dyad[..., None, None] * x[..., :, None] * x[..., None, :]
    blocks[..., 0, 0] += iso
    blocks[..., 1, 1] += iso
    blocks /= 4.0 * math.pi * mu
    n_t, n_s = r2.shape
    return blocks.transpose(0, 2, 1, 3).reshape(2 * n_t, 2 * n_s)


def pressure_matrix(targets: np.ndarray, sources: np.ndarray, epsilon: float) -> np.ndarray:
    """Matrix ``Π`` with ``p(targets) = Π @ forces.ravel()``, shape ``(n_t, 2 n_s)``."""
    x = _offsets(targets, sources)
    r2 = np.einsum("tsk,tsk->ts", x, x)
    rho = np.sqrt(r2 + epsilon**2)
    g = (r2 + 2 * epsilon**2 + epsilon * rho) / (2.0 * math.pi * rho**3 * (rho + epsilon))
    return (g[..., None] * x).reshape(len(r2), -1)


def _coefficients(r2: np.ndarray, epsilon: float) -> tuple[np.ndarray, np.ndarray]:
    """The isotropic and dyadic coefficients of the velocity kernel (times 4πμ)."""
    rho = np.sqrt(r2 + epsilon**2)
    iso = -(np.log(rho + epsilon) - epsilon * (rho + 2 * epsilon) / (rho * (rho + epsilon)))
    dyad = (rho + 2 * epsilon) / (rho * (rho + epsilon) ** 2)
    return iso, dyad


def _sum_over_sources(x: np.ndarray, iso: np.ndarray, dyad: np.ndarray, forces: np.ndarray) -> np.ndarray:
    """``4πμ u_t = Σ_s iso_ts f_s + dyad_ts (f_s·x_ts) x_ts`` for offsets ``x_ts`` (targets minus sources)."""
    along = dyad * np.einsum("tsk,sk->ts", x, forces)
    return iso @ forces + np.einsum("ts,tsk->tk", along, x)


def _sum_over_targets(x: np.ndarray, iso: np.ndarray, dyad: np.ndarray, forces: np.ndarray) -> np.ndarray:
    """The same sum the other way, forces at the targets and velocities at the sources: the
    kernel is even in the offset, so the offsets and coefficients of one pair of point sets
    serve both directions."""
    along = dyad * np.einsum("tsk,tk->ts", x, forces)
    return iso.T @ forces + np.einsum("ts,tsk->sk", along, x)


def velocity(targets: np.ndarray, sources: np.ndarray, forces: np.ndarray, epsilon: float,
             mu: float) -> np.ndarray:
    """Velocity at ``targets`` of the regularized ``forces`` at ``sources``, shape ``(n_t, 2)``.

    Matrix-free: ``Σ_k iso f_k + dyad (f_k·x) x``, without the 2x2 blocks of
    :func:`velocity_matrix` (a new force set in the channel costs this once).
    """
    if len(sources) == 0:
        return np.zeros((len(targets), 2))
    forces = np.asarray(forces, dtype=float).reshape(-1, 2)
    x = _offsets(targets, sources)
    iso, dyad = _coefficients(np.einsum("tsk,tsk->ts", x, x), epsilon)
    return _sum_over_sources(x, iso, dyad, forces) / (4.0 * math.pi * mu)


def pressure(targets: np.ndarray, sources: np.ndarray, forces: np.ndarray, epsilon: float) -> np.ndarray:
    """Pressure at ``targets`` of the regularized ``forces`` at ``sources``, shape ``(n_t,)``."""
    if len(sources) == 0:
        return np.zeros(len(targets))
    return pressure_matrix(targets, sources, epsilon) @ np.ravel(forces)


@dataclass(frozen=True)
class PressureLine:
    """Where and how the mean pressure over an inlet or outlet line is evaluated.

    ``mean p = weights @ p(points) + (2 μ / R²) inset u_max``, the weights summing
    to one: the points lie on a line ``inset`` inside the channel from the
    inlet (or outlet) line, and the fully developed Poiseuille gradient
    ``dp/dx = -2 μ u_max / R²`` of Eq. 64 carries the mean back to the line
    itself (module doc: why not on the line).
    """

    points: np.ndarray
    weights: np.ndarray
    inset: float = 0.0


def gauss_line(x: float, half_height: float, inset: float, n: int = 16) -> PressureLine:
    """Gauss-Legendre points across ``y ∈ [-R, R]`` at ``x`` moved ``inset`` into the channel
    (``inset`` signed: positive moves toward +x)."""
    nodes, weights = np.polynomial.legendre.leggauss(n)
    points = np.column_stack([np.full(n, x + inset), half_height * nodes])
    return PressureLine(points, weights / 2.0, abs(inset))


def offset_segments(segments: np.ndarray, distance: float) -> np.ndarray:
    """Wall segments moved ``distance`` along their outward normal, corners kept joined.

    The segments run counter-clockwise around the fluid (as
    :meth:`comparisons.geometry.ChannelGeometry.wall_segments` gives them), so
    the outward normal of ``a -> b`` is the tangent turned clockwise.  Where
    one segment ends at the next one's start, both move to the intersection of
    their offset lines; free ends (at the inlet and outlet) move along their
    own normal.
    """
    segments = np.array(segments, dtype=float)
    tangent = segments[:, 1] - segments[:, 0]
    tangent /= np.linalg.norm(tangent, axis=1)[:, None]
    normal = np.column_stack([tangent[:, 1], -tangent[:, 0]])
    moved = segments + distance * normal[:, None, :]
    for i in range(len(segments)):
        j = (i + 1) % len(segments)
        if np.allclose(segments[i, 1], segments[j, 0]):
            n1, n2 = normal[i], normal[j]
            corner = segments[i, 1] + distance * (n1 + n2) / (1.0 + n1 @ n2)
            moved[i, 1] = moved[j, 0] = corner
    return moved


def points_on_segments(segments: np.ndarray, spacing: float, corner_angle: float = math.radians(30.0)) -> np.ndarray:
    """Points along polyline segments, both ends of every piece included, none further apart
    than ``spacing``; a point shared by two segments appears once.

    A piece runs between corners: joined segments that turn by less than
    ``corner_angle`` (the chords of a rounded corner) form one piece, whose
    points are spread evenly by arc length, so that a finely drawn arc does
    not put its every vertex, much closer than ``spacing``, in the system.
    """
    segments = np.asarray(segments, dtype=float)
    points = []
    for piece in _pieces(segments, corner_angle):
        vertices = np.concatenate([piece[:, 0], piece[-1:, 1]])
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(vertices, axis=0), axis=1))])
        n = max(1, math.ceil(arc[-1] / spacing * (1.0 - 1e-12)))
        at = np.linspace(0.0, arc[-1], n + 1)
        points.append(np.column_stack([np.interp(at, arc, vertices[:, 0]), np.interp(at, arc, vertices[:, 1])]))
    points = np.concatenate(points)
    # Drop repeated corners (exact copies: both pieces compute the same end point).
    _, first = np.unique(np.round(points / spacing, 9), axis=0, return_index=True)
    return points[np.sort(first)]


def _pieces(segments: np.ndarray, corner_angle: float) -> list[np.ndarray]:
    """Joined segments that turn by less than ``corner_angle`` (:func:`points_on_segments`)."""
    pieces, current = [], [segments[0]]
    for previous, segment in zip(segments[:-1], segments[1:]):
        t0, t1 = previous[1] - previous[0], segment[1] - segment[0]
        turn = math.atan2(t0[0] * t1[1] - t0[1] * t1[0], t0 @ t1)
        if np.allclose(previous[1], segment[0]) and abs(turn) < corner_angle:
            current.append(segment)
        else:
            pieces.append(np.array(current))
            current = [segment]
    pieces.append(np.array(current))
    return pieces


def _vertex_normals(segments: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Outward unit normal of every segment, and the offset direction of every segment's end
    (``(n1 + n2)/(1 + n1·n2)`` where it meets the next segment, as :func:`offset_segments`
    moves a corner; its own normal at a free end)."""
    tangent = segments[:, 1] - segments[:, 0]
    tangent = tangent / np.linalg.norm(tangent, axis=1)[:, None]
    normal = np.column_stack([tangent[:, 1], -tangent[:, 0]])
    at_end = normal.copy()
    for i in range(len(segments)):
        j = (i + 1) % len(segments)
        if np.allclose(segments[i, 1], segments[j, 0]):
            at_end[i] = (normal[i] + normal[j]) / (1.0 + normal[i] @ normal[j])
    at_start = preceding(at_end)
    for i in range(len(segments)):
        if not np.allclose(segments[i - 1, 1], segments[i, 0]):
            at_start[i] = normal[i]
    return normal, np.stack([at_start, at_end], axis=1)


def graded_points_on_segments(segments: np.ndarray, spacing: Callable[[np.ndarray], np.ndarray],
                              offset: Callable[[np.ndarray], np.ndarray] | None = None,
                              corner_angle: float = math.radians(30.0)) -> tuple[np.ndarray, np.ndarray]:
    r"""Points along polyline segments spaced by a field ``h(x)``: the graded form of
    :func:`points_on_segments`, and each point's local spacing.

    Along each piece (between corners) the points sit at equal steps of
    :math:`\int ds/h`, so that neighbours are about ``h`` apart wherever ``h``
    changes slowly on the scale of ``h``; both ends of every piece are points.
    ``offset(x)`` (optional) then moves every point that far along the wall's
    outward normal (at a corner, along the direction :func:`offset_segments`
    moves it), so a spacing-dependent ``ε`` can keep its wall offset
    proportional to it.

    Returns
    -------
    points : ndarray, shape (n, 2)
    h : ndarray, shape (n,)
        ``spacing`` at each point (before the offset).
    """
    segments = np.asarray(segments, dtype=float)
    normal, ends = _vertex_normals(segments)
    first = 0
    points, directions = [], []
    for piece in _pieces(segments, corner_angle):
        k = np.arange(first, first + len(piece))
        first += len(piece)
        vertices = np.concatenate([piece[:, 0], piece[-1:, 1]])
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(vertices, axis=0), axis=1))])
        # Sample 1/h finely (a twentieth of the smallest spacing at the vertices) and integrate.
        h_vertices = spacing(vertices)
        step = max(arc[-1] / 20_000, 0.05 * float(np.min(h_vertices)))
        s = np.union1d(np.linspace(0.0, arc[-1], max(2, math.ceil(arc[-1] / step) + 1)), arc)
        xy = np.column_stack([np.interp(s, arc, vertices[:, 0]), np.interp(s, arc, vertices[:, 1])])
        density = 1.0 / spacing(xy)
        count = np.concatenate([[0.0], np.cumsum(0.5 * (density[1:] + density[:-1]) * np.diff(s))])
        n = max(1, math.ceil(count[-1] * (1.0 - 1e-12)))
        at = np.interp(np.linspace(0.0, count[-1], n + 1), count, s)
        at[0], at[-1] = 0.0, arc[-1]
        points.append(np.column_stack([np.interp(at, arc, vertices[:, 0]), np.interp(at, arc, vertices[:, 1])]))
        # The normal of the segment each point lies on; the corner direction at the piece's ends.
        which = np.clip(np.searchsorted(arc, at, side="right") - 1, 0, len(piece) - 1)
        direction = normal[k[which]]
        direction[0], direction[-1] = ends[k[0], 0], ends[k[-1], 1]
        directions.append(direction)
    points, directions = np.concatenate(points), np.concatenate(directions)
    scale = float(np.min(spacing(points)))
    _, unique = np.unique(np.round(points / scale, 9), axis=0, return_index=True)
    unique = np.sort(unique)
    points, directions = points[unique], directions[unique]
    h = spacing(points)
    if offset is not None:
        points = points + offset(points)[:, None] * directions
    return points, h


@dataclass(frozen=True)
class ChannelSolution:
    """Forces and amplitude solving Eq. 65 for one pressure drop and one external force set.

    Attributes
    ----------
    u_max : float
        Poiseuille amplitude at the inlet and outlet (µm/s).
    forces : ndarray, shape (n_points, 2)
        Forces at the system's points (walls, then inlet, then outlet), pN.
    force_points, external_forces : ndarray
        The external regularized forces that were given (empty when none).
    solve_s : float
        Wall time of this solve (right-hand side and triangular solves).
    """

    u_max: float
    forces: np.ndarray
    force_points: np.ndarray
    external_forces: np.ndarray
    solve_s: float


class ChannelStokeslets:
    """The regularized-Stokeslet channel of Eq. 65, assembled and factorised once.

    Parameters
    ----------
    wall_points : ndarray, shape (n_w, 2)
        Points on the solid walls, where the velocity is zero.
    inlet_points, outlet_points : ndarray, shape (n_i, 2), (n_o, 2)
        Points on the inlet and outlet lines, where ``u = u_max v(y)``.
    half_height : float
        ``R`` of Eq. 64 (the inlet and outlet are in the wide sections).
    epsilon : float or ndarray, shape (n_w + n_i + n_o,)
        Blob size of the channel's own forces (walls, inlet, outlet): one for
        all, or one per point (graded walls, :meth:`from_graded_walls`).
    mu : float
        Viscosity.
    inlet_line, outlet_line : PressureLine
        Evaluation of the mean pressures of the constraint.
    force_epsilon : float, optional
        Blob size of the external forces given to :meth:`solve` (``epsilon``
        by default): an immersed structure resolved at its own spacing (the
        cell's membrane) needs its own ``ε``, as the walls need theirs.
    backend : {"numba", "numpy"}
        How :meth:`velocity_at_forces` and :meth:`mobility` sum the kernel
        (:mod:`lagrangian.compiled`, or the numpy functions of this module).
    mirror : bool
        Factorise the system as its halves symmetric and antisymmetric about ``y = 0`` where the
        points are mirror images (:class:`lagrangian.mirror.MirrorFactor`; they are snapped to
        exact ones, a change of their round-off), else and when false as one LU of the whole
        (:class:`lagrangian.mirror.DenseFactor`).
    """

    @classmethod
    def from_walls(cls, wall_segments: np.ndarray, x_inlet: float, x_outlet: float, half_height: float, *,
                   wall_spacing: float, epsilon: float, mu: float, pressure_inset: float,
                   wall_offset: float = 0.0, force_epsilon: float | None = None,
                   backend: str = "numba", mirror: bool = True) -> "ChannelStokeslets":
        """The channel with points every ``wall_spacing`` (at most) on each wall segment,
        moved ``wall_offset`` outward (:func:`offset_segments`), and across the inlet and
        outlet lines strictly inside ``|y| < R``; the mean pressures on Gauss lines
        ``pressure_inset`` inside the inlet and outlet."""
        wall = points_on_segments(offset_segments(wall_segments, wall_offset), wall_spacing)
        R = half_height
        n = max(2, math.ceil(2.0 * R / wall_spacing * (1.0 - 1e-12)))
        y = -R + np.arange(1, n) * (2.0 * R / n)
        inlet = np.column_stack([np.full_like(y, x_inlet), y])
        outlet = np.column_stack([np.full_like(y, x_outlet), y])
        return cls(wall, inlet, outlet, half_height=R, epsilon=epsilon, mu=mu,
                   inlet_line=gauss_line(x_inlet, R, pressure_inset),
                   outlet_line=gauss_line(x_outlet, R, -pressure_inset), force_epsilon=force_epsilon,
                   backend=backend, mirror=mirror)

    @classmethod
    def from_graded_walls(cls, wall_segments: np.ndarray, x_inlet: float, x_outlet: float, half_height: float, *,
                          spacing: Callable[[np.ndarray], np.ndarray], fine_spacing: float,
                          epsilon_ratio: float, epsilon_slope: float, mu: float, pressure_inset: float,
                          offset_ratio: float = 0.0, force_epsilon: float,
                          backend: str = "numba", mirror: bool = True) -> "ChannelStokeslets":
        """The channel with points spaced by the field ``spacing(x)`` (at least ``fine_spacing``)
        on the walls and across the inlet and outlet lines
        (:func:`graded_points_on_segments`), each point's blob ``ε = epsilon_ratio h_f +
        epsilon_slope (h - h_f)`` with its local spacing ``h`` and ``h_f = fine_spacing``
        (a slope above ``epsilon_ratio`` makes coarse walls leak less), and each wall point
        moved ``offset_ratio ε`` outward (its own ε: the offset that keeps a regularized wall
        where the wall is scales with ε, :mod:`comparisons.scenes.channel_flow`)."""
        def eps_of(h):
            return epsilon_ratio * fine_spacing + epsilon_slope * (h - fine_spacing)

        wall, h_wall = graded_points_on_segments(
            wall_segments, spacing, offset=lambda x: offset_ratio * eps_of(spacing(x)))
        R = half_height
        lines = []
        for x in (x_inlet, x_outlet):
            points, h = graded_points_on_segments(np.array([[[x, -R], [x, R]]]), spacing)
            lines.append((points[1:-1], h[1:-1]))  # strictly inside |y| < R
        (inlet, h_inlet), (outlet, h_outlet) = lines
        epsilon = eps_of(np.concatenate([h_wall, h_inlet, h_outlet]))
        return cls(wall, inlet, outlet, half_height=R, epsilon=epsilon, mu=mu,
                   inlet_line=gauss_line(x_inlet, R, pressure_inset),
                   outlet_line=gauss_line(x_outlet, R, -pressure_inset), force_epsilon=force_epsilon,
                   backend=backend, mirror=mirror)

    def __init__(self, wall_points: np.ndarray, inlet_points: np.ndarray, outlet_points: np.ndarray, *,
                 half_height: float, epsilon: float, mu: float,
                 inlet_line: PressureLine, outlet_line: PressureLine, force_epsilon: float | None = None,
                 backend: str = "numba", mirror: bool = True) -> None:
        if backend not in BACKENDS:
            raise ValueError(f"unknown backend '{backend}'; expected one of {', '.join(BACKENDS)}")
        self.backend = backend
        start = time.perf_counter()
        self.points = np.concatenate([wall_points, inlet_points, outlet_points]).astype(float)
        self.n_wall, self.n_inlet, self.n_outlet = len(wall_points), len(inlet_points), len(outlet_points)
        self.half_height, self.mu = float(half_height), float(mu)
        self.epsilons = np.broadcast_to(np.asarray(epsilon, dtype=float), len(self.points)).copy()
        sigma = mirror_pairing(self.points, self.epsilons) if mirror else None
        symmetry = MirrorSymmetry(sigma, self.points, self.epsilons) if sigma is not None else None
        if symmetry is not None:  # exact mirror images (lagrangian.mirror: exactness)
            self.points, self.epsilons = symmetry.points, symmetry.epsilons
        # A scalar where one ε serves every point (the kernels' fast paths), else the array.
        uniform = bool(np.all(self.epsilons == self.epsilons[0]))
        self.epsilon = float(self.epsilons[0]) if uniform else self.epsilons
        if force_epsilon is None:
            if not uniform:
                raise ValueError("force_epsilon is required with one ε per point")
            force_epsilon = self.epsilon
        self.force_epsilon = float(force_epsilon)
        # One ε for the channel's points and the external forces: the kernel of a pair serves
        # both directions (velocity_at_forces, mobility).
        self._shared = uniform and self.epsilon == self.force_epsilon
        self.inlet_line, self.outlet_line = inlet_line, outlet_line
        n = 2 * len(self.points)
        # u = u_max v(y) at the inlet and outlet points: -v in the u_max column (Eq. 66).
        self._profile = np.zeros(n)
        io = np.arange(self.n_wall, len(self.points))
        self._profile[2 * io] = 1.0 - (self.points[io, 1] / half_height) ** 2
        rows = self._system_rows(np.arange(len(self.points)) if symmetry is None else symmetry.row_points)
        self.assembly_s = time.perf_counter() - start
        self._factor: DenseFactor | MirrorFactor = DenseFactor(rows) if symmetry is None else symmetry.factor(rows)
        self.factorisation_s = self._factor.factorisation_s
        self.far_field: FarFieldExchange | None = None
        self._far_field_settings: tuple | None = None

    def _system_rows(self, targets: np.ndarray) -> np.ndarray:
        """The rows of the system of Eq. 65 at the points ``targets`` (two each: zero velocity, or
        the Poiseuille profile, in ``x`` and ``y``) and the mean-pressure condition last: the whole
        system when ``targets`` are all the points, the rows :class:`lagrangian.mirror.MirrorSymmetry`
        asks for otherwise."""
        n = 2 * len(self.points)
        rows = (2 * targets[:, None] + np.arange(2)).ravel()
        A = np.zeros((len(rows) + 1, n + 1))
        self.kernel_matrix(self.points[targets], self.points, self.epsilon, out=A[:-1, :n])
        A[:-1, n] = -self._profile[rows]
        A[-1, :n] = self._pressure_row(self.points, self.epsilon)
        # Carry the inset lines' means back to the inlet and outlet (PressureLine).
        A[-1, n] = 2.0 * self.mu / self.half_height**2 * (self.inlet_line.inset + self.outlet_line.inset)
        return A

    def compress_far_field(self, corridor: tuple[float, float, float, float], distance: float,
                           tolerance: float) -> None:
        """Make :meth:`velocity_at_forces` and :meth:`mobility` use :class:`FarFieldExchange`
        for forces inside ``corridor`` (the exact exchange elsewhere); ``solve`` is unchanged.
        The exchange is built on first use (a channel that only solves never pays for it).
        An empty corridor, or one with no point of the channel far from it, leaves the exact
        exchange everywhere."""
        x0, x1, y0, y1 = corridor
        far = corridor_gap(self.points, corridor) >= distance
        usable = x0 < x1 and y0 < y1 and far.any() and tolerance > 0.0
        self.far_field, self._far_field_settings = None, (corridor, distance, tolerance) if usable else None

    def kernel_matrix(self, targets: np.ndarray, sources: np.ndarray, epsilon: float | np.ndarray,
                      out: np.ndarray | None = None) -> np.ndarray:
        """:func:`velocity_matrix` in this channel's fluid (its ``μ``), written into ``out`` if given:
        the kernel of the system's rows (Eq. 65) and of the far field's decompositions
        (:mod:`lagrangian.far_field`).

        With the numba backend and one ``ε`` it is the compiled
        :func:`lagrangian.compiled.stokeslet_matrix`, the same matrix to round-off: numpy's
        broadcast kernel makes four temporaries the size of the matrix, and on the converged
        ladder's finest walls (half the rows of 8,517 unknowns) it was a third of the system's
        set-up, its LUs the rest (``pvcell bench --only channel-walls-resolved-numpy-assembly
        --only channel-walls-resolved`` times the two in turns).  One ``ε`` per source (graded
        walls) keeps numpy's.
        """
        if self.backend == "numba" and np.ndim(epsilon) == 0:
            from lagrangian.compiled import stokeslet_matrix

            if not math.isfinite(float(epsilon) * float(epsilon)):
                # numpy's kernel squares ε in Python arithmetic, whose OverflowError the CLI reports as an
                # input of no physical size; the compiled one would carry inf and NaN into the matrix.
                raise OverflowError(f"the blob size ε = {float(epsilon):g} µm squared leaves the floating-point range")
            if out is None:
                out = np.empty((2 * len(targets), 2 * len(sources)))
            stokeslet_matrix(np.ascontiguousarray(targets, dtype=float), np.ascontiguousarray(sources, dtype=float),
                             float(epsilon), 1.0 / (4.0 * math.pi * self.mu), out)
            return out
        matrix = velocity_matrix(targets, sources, epsilon, self.mu)
        if out is None:
            return matrix
        out[...] = matrix
        return out

    def far_field_for(self, X: np.ndarray) -> "FarFieldExchange | None":
        """The far field's exchange (built on first use) if it covers the points ``X``, else ``None``."""
        if self._far_field_settings is None or self.backend != "numba":
            return None
        if self.far_field is None:
            self.far_field = FarFieldExchange.of_channel(self, *self._far_field_settings)
        return self.far_field if self.far_field.covers(X) else None

    @property
    def n_unknowns(self) -> int:
        return 2 * len(self.points) + 1

    def _pressure_row(self, sources: np.ndarray, epsilon: float | np.ndarray) -> np.ndarray:
        """``S Π``: the mean-pressure difference (inlet - outlet) per unit force at ``sources``."""
        inlet = self.inlet_line.weights @ pressure_matrix(self.inlet_line.points, sources, epsilon)
        outlet = self.outlet_line.weights @ pressure_matrix(self.outlet_line.points, sources, epsilon)
        return inlet - outlet

    def solve(self, pressure_drop: float, force_points: np.ndarray | None = None,
              forces: np.ndarray | None = None) -> ChannelSolution:
        """Forces and ``u_max`` for ``pressure_drop`` with external regularized forces."""
        start = time.perf_counter()
        force_points = np.zeros((0, 2)) if force_points is None else np.asarray(force_points, dtype=float)
        forces = np.zeros((0, 2)) if forces is None else np.asarray(forces, dtype=float)
        rhs = np.zeros(self.n_unknowns)
        rhs[-1] = pressure_drop
        if len(force_points):
            rhs[:-1] = -self._field(self.points, force_points, forces, self.force_epsilon).ravel()
            rhs[-1] -= self._pressure_row(force_points, self.force_epsilon) @ forces.ravel()
        z = self._factor.solve(rhs)
        return ChannelSolution(u_max=float(z[-1]), forces=z[:-1].reshape(-1, 2), force_points=force_points,
                               external_forces=forces, solve_s=time.perf_counter() - start)

    def velocity_at_forces(self, pressure_drop: float, force_points: np.ndarray,
                           forces: np.ndarray, far: "FarFieldExchange | None" = None
                           ) -> tuple[np.ndarray, ChannelSolution]:
        """The fluid velocity at the external forces' own points, shape ``(n, 2)``, and the solution.

        The same numbers as ``velocity(solve(pressure_drop, X, F), X)`` (to round-off), for
        less: the channel's points and ``X`` exchange velocities twice (the forces' flow at
        the channel's points, for the right-hand side, then the channel's forces' flow back
        at ``X``), and the regularized kernel is even in the offset, so one evaluation of
        the offsets and coefficients serves both (with ``backend="numba"``, in
        :func:`lagrangian.compiled.stokeslet_sum`).

        With a far field attached (:meth:`compress_far_field`) and every point of ``X`` in its
        corridor, the exchange goes through :class:`FarFieldExchange` (within its tolerance of
        this one); the solution's ``forces`` are then NaN, the far points' forces not being
        formed.  ``far``, an exchange of the corridor's own (a window of it,
        :meth:`FarFieldExchange.window`), is used in its place where it covers ``X``.
        """
        start = time.perf_counter()
        X = np.ascontiguousarray(np.atleast_2d(force_points), dtype=float)
        F = np.ascontiguousarray(forces, dtype=float).reshape(1, -1, 2)
        U, u_max, wall_forces = self._exchange(np.array([float(pressure_drop)]), X, F, far)
        return U[0], ChannelSolution(u_max=float(u_max[0]), forces=wall_forces[0], force_points=X,
                                     external_forces=F[0], solve_s=time.perf_counter() - start)

    def velocity_at_force_sets(self, pressure_drops: np.ndarray, force_points: np.ndarray,
                               force_sets: np.ndarray, far: "FarFieldExchange | None" = None) -> np.ndarray:
        """:meth:`velocity_at_forces` of ``k`` force sets at the same points, shape ``(k, n, 2)``.

        Each set ``j`` with its own ``pressure_drops[j]``: the solve is linear, so this is
        ``k`` calls' numbers (to round-off), but the kernel's coefficients are computed once
        and the solve takes ``k`` right-hand sides (the cell's area constraint needs the flow of
        a second load at every right-hand side, :mod:`lagrangian.spreading`).  ``far`` as for
        :meth:`velocity_at_forces`.
        """
        X = np.ascontiguousarray(np.atleast_2d(force_points), dtype=float)
        drops = np.atleast_1d(np.asarray(pressure_drops, dtype=float))
        F = np.ascontiguousarray(force_sets, dtype=float).reshape(len(drops), -1, 2)
        return self._exchange(drops, X, F, far)[0]

    def through(self, far: "FarFieldExchange") -> "ThroughExchange":
        """This channel with its exchange at forces that ``far`` covers going through ``far``
        (:class:`ThroughExchange`): what a membrane strategy's ``velocity`` takes as its fluid."""
        return ThroughExchange(self, far)

    def _exchange(self, pressure_drops: np.ndarray, X: np.ndarray, F: np.ndarray,
                  far: "FarFieldExchange | None" = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Velocities ``(k, n, 2)``, amplitudes ``(k,)`` and the channel's forces ``(k, n_points, 2)``
        of the force sets ``F`` ``(k, n, 2)`` at ``X``, set ``j`` with ``pressure_drops[j]``; through
        ``far`` where it covers ``X``, else the channel's own choice."""
        scale = 1.0 / (4.0 * math.pi * self.mu)
        if far is None or self.backend != "numba" or not far.covers(X):
            far = self.far_field_for(X)
        if far is not None:
            return self._compressed_exchange(far, pressure_drops, X, F, scale)
        k = len(F)
        rhs = np.empty((self.n_unknowns, k))
        if self.backend == "numba":
            from lagrangian.compiled import stokeslet_sum, stokeslet_sum_back, stokeslet_sum_pair, stokeslet_sum_with

            shape = (len(self.points), len(X))
            iso, dyad = np.empty(shape), np.empty(shape)
            at_points = np.empty((k, len(self.points), 2))
            if self._shared:
                stokeslet_sum(self.points, X, F[0], self.force_epsilon, iso, dyad, at_points[0])
                iso_back, dyad_back = iso, dyad
            else:  # the channel's forces spread with their own ε: a second pair of coefficients
                iso_back, dyad_back = np.empty(shape), np.empty(shape)
                stokeslet_sum_pair(self.points, self.epsilons, X, F[0], self.force_epsilon, iso, dyad,
                                   iso_back, dyad_back, at_points[0])
            for j in range(1, k):
                stokeslet_sum_with(self.points, X, F[j], iso, dyad, at_points[j])
        else:
            x = _offsets(self.points, X)
            r2 = np.einsum("tsk,tsk->ts", x, x)
            iso, dyad = _coefficients(r2, self.force_epsilon)
            at_points = np.stack([_sum_over_sources(x, iso, dyad, f) for f in F])
        row = self._pressure_row(X, self.force_epsilon)
        for j in range(k):
            rhs[:-1, j] = -scale * at_points[j].ravel()
            rhs[-1, j] = pressure_drops[j] - row @ F[j].ravel()
        z = self._factor.solve(rhs[:, 0] if k == 1 else rhs).reshape(len(rhs), k)
        wall_forces = np.ascontiguousarray(z[:-1].T).reshape(k, -1, 2)
        if self.backend == "numba":
            # The forces' own flow at X by the compiled loops too: at the film benchmark's 900
            # membrane nodes, the numpy kernel's was most of a right-hand side (cProfile).
            U = _own_flows(X, F, self.force_epsilon)
            back = np.empty_like(X)
            for j in range(k):
                stokeslet_sum_back(self.points, X, wall_forces[j], iso_back, dyad_back, back)
                U[j] += back
            U *= scale
            return U, z[-1], wall_forces
        if self._shared:
            U = scale * np.stack([_sum_over_targets(x, iso, dyad, w) for w in wall_forces])
        else:
            U = np.stack([velocity(X, self.points, w, self.epsilon, self.mu) for w in wall_forces])
        for j in range(k):
            U[j] += velocity(X, X, F[j], self.force_epsilon, self.mu)
        return U, z[-1], wall_forces

    def _compressed_exchange(self, far: "FarFieldExchange", pressure_drops: np.ndarray, X: np.ndarray,
                             F: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`_exchange` through ``far`` (:class:`FarFieldExchange`)."""
        from lagrangian.compiled import stokeslet_sum, stokeslet_sum_back, stokeslet_sum_pair, stokeslet_sum_with

        k = len(F)
        shape = (len(far.points), len(X))
        iso, dyad = np.empty(shape), np.empty(shape)
        at_points = np.empty((k, len(far.points), 2))
        if self._shared:
            stokeslet_sum(far.points, X, F[0], self.force_epsilon, iso, dyad, at_points[0])
            iso_back, dyad_back = iso, dyad
        else:
            iso_back, dyad_back = np.empty(shape), np.empty(shape)
            stokeslet_sum_pair(far.points, far.epsilons, X, F[0], self.force_epsilon, iso, dyad, iso_back, dyad_back,
                               at_points[0])
        for j in range(1, k):
            stokeslet_sum_with(far.points, X, F[j], iso, dyad, at_points[j])
        reduced, u_max = self._skeleton_forces(far, pressure_drops, X, F, scale * at_points)
        U = _own_flows(X, F, self.force_epsilon)
        back = np.empty_like(X)
        for j in range(k):
            stokeslet_sum_back(far.points, X, reduced[j], iso_back, dyad_back, back)
            U[j] += back
        U *= scale
        # The far points' own forces are not formed (only their skeleton's): NaN there.
        return U, u_max, np.full((k, len(self.points), 2), np.nan)

    def _skeleton_forces(self, far: "FarFieldExchange", pressure_drops: np.ndarray, X: np.ndarray, F: np.ndarray,
                         at_points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The forces at ``far``'s points (its near points' and its skeleton's, zero on the skeleton
        points' unused components), shape ``(k, n, 2)``, and the amplitudes ``(k,)``, of the force sets
        ``F`` at ``X`` whose velocities at those points are ``at_points`` ``(k, n, 2)``, set ``j`` with
        ``pressure_drops[j]``: the product of the reduced right-hand side with ``T``."""
        k = len(F)
        r = np.empty((len(far.take) + 1, k))
        for j in range(k):
            r[:-1, j] = -at_points[j].ravel()[far.take]
            r[-1, j] = pressure_drops[j] - self._mean_pressure_difference(X, F[j])
        out = (far.T @ r[:, 0] if k == 1 else far.T @ r).reshape(len(r), k)
        reduced = np.zeros((k, 2 * len(far.points)))
        reduced[:, far.take] = out[:-1].T
        return reduced.reshape(k, -1, 2), out[-1]

    def mobility(self, force_points: np.ndarray, single: bool = False, gather=None) -> np.ndarray:
        """The channel's mobility at ``force_points``: the matrix ``M``, shape ``(2n, 2n)``, with
        ``velocity(solve(0, X, F), X).ravel() = M F.ravel()`` for every force set ``F`` at ``X``;
        with ``gather`` (a matrix of shape ``(2m, 2n)``, dense or sparse), the product
        ``gather @ M``, formed without ``M`` (below).

        One triangular solve with ``2n`` right-hand sides (the walls' response to a unit force
        at each point in each direction) instead of ``2n`` solves: the Jacobian of anything that
        moves with the fluid needs it.  ``single`` makes that solve in single precision, with the
        factors rounded to it, for a Jacobian that needs only a few digits.  Measured on the
        cell's channel (2,137 unknowns, condition number 5e5, 132 right-hand sides): about
        0.7 of the double-precision solve's time (``pvcell bench --only cell-jacobian``
        times the whole Jacobian), and a mobility 5e-6 (Frobenius norm) from the
        double-precision one.
        (The explicit inverse in single precision, a faster product, was 3e-2 off: the wall's
        response nearly cancels the free-space flow near a wall, and the inverse's rounding
        does not cancel with it.)  With a far field attached and ``X`` in its corridor, the
        mobility is that of :class:`FarFieldExchange`, in double precision whatever ``single``
        says: its matrix rounded to single precision was 1.7e-4 off.

        ``gather`` is for forces spread over more points than there are velocities wanted
        (the membrane's segments, :mod:`lagrangian.spreading`): ``G M = G K(X, P) A^{-1} b + G
        K(X, X)`` takes the solve with ``A^T`` and ``2m`` right-hand sides, ``(G K(X, P))^T``,
        instead of ``A`` with ``2n`` (and, with a far field, the product with ``T`` from the
        left), so its cost is that of a mobility of ``m`` points, not ``n``.
        """
        X = np.ascontiguousarray(np.atleast_2d(force_points), dtype=float)
        far = self.far_field_for(X)
        if far is not None:
            return self._compressed_mobility(far, X, gather)
        rhs = np.empty((self.n_unknowns, 2 * len(X)), dtype=np.float32 if single else float)
        scale = 1.0 / (4.0 * math.pi * self.mu)
        to_channel = np.empty((2 * len(self.points), 2 * len(X)))
        back = None
        if self.backend == "numba":
            from lagrangian.compiled import stokeslet_matrix, stokeslet_matrix_pair

            if self._shared:
                stokeslet_matrix(self.points, X, self.force_epsilon, scale, to_channel)
            else:
                from_channel = np.empty_like(to_channel)
                stokeslet_matrix_pair(self.points, self.epsilons, X, self.force_epsilon, scale, to_channel,
                                      from_channel)
                back = from_channel.T
        else:
            to_channel = velocity_matrix(self.points, X, self.force_epsilon, self.mu)
        rhs[:-1] = -to_channel
        rhs[-1] = -self._pressure_row(X, self.force_epsilon)
        # The kernel is even in the offset and its 2x2 blocks symmetric: with one ε the
        # matrix back from the channel's points is the transpose of the one to them.
        if back is None:
            back = to_channel.T if self._shared else velocity_matrix(X, self.points, self.epsilon, self.mu)
        own = velocity_matrix(X, X, self.force_epsilon, self.mu)
        if gather is not None:
            left = np.zeros((self.n_unknowns, gather.shape[0]), dtype=rhs.dtype)
            left[:-1] = (gather @ back).T
            adjoint = self._factor.solve(left, trans=True, single=single).astype(float)
            return adjoint.T @ rhs + gather @ own
        response = self._factor.solve(rhs, single=single)[:-1].astype(float)
        return back @ response + own

    def flow_jacobian(self, pressure_drop: float, force_points: np.ndarray, forces: np.ndarray, gather=None
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The mobility, the flow's derivative in the points' positions and the velocity as matrices:
        :meth:`flow_jacobian_parts`' products with the identity (its doc has the equations)."""
        parts = self.flow_jacobian_parts(pressure_drop, force_points, forces, gather)
        return parts.mobility_times(None), parts.derivative_times(None), parts.velocity

    def flow_jacobian_parts(self, pressure_drop: float, force_points: np.ndarray, forces: np.ndarray,
                            gather=None, far: FarFieldExchange | None = None) -> "FlowJacobian":
        r"""The mobility and the derivative of the flow in the points' positions, for a Jacobian.

        The fluid's velocity at the points ``X`` of forces ``F`` there is
        ``u(X, F) = M(X) F + u_ΔP(X)`` (:meth:`velocity_at_forces`).  A Jacobian
        of anything that moves with the fluid needs both ``∂u/∂F = M`` and
        ``J = ∂u/∂X`` at fixed ``F``: the flow's change as the points move
        under their forces.  With ``K`` the regularized kernel, ``D(x)[f] =
        ∂(K(x) f)/∂x`` its derivative (:func:`lagrangian.compiled.stokeslet_gradient_matrix`)
        and the walls' forces ``w`` solving ``A w = r(X, F)``,

        .. math:: \frac{\partial u_q}{\partial X_m} = -D(X_q - X_m)[F_m]
                  + \delta_{qm}\Big(\sum_k D(X_q - X_k)[F_k] + \sum_p D(X_q - P_p)[w_p]\Big)
                  + K(X_q, P)\,A^{-1}\frac{\partial r}{\partial X_m},

        ``∂r/∂X_m`` being the source's dipole ``D(P - X_m)[F_m]`` seen at the
        walls' points and the change of its mean-pressure row: moving a
        source is a dipole of its force, and the walls answer it as they
        answer a force.  The last term shares ``K(X, P) A^{-1}`` with the
        mobility (one adjoint solve with ``2m`` right-hand sides under
        ``gather``, as :meth:`mobility` forms it; with a far field, the product
        with :class:`FarFieldExchange`'s ``T``), so both come at once, in
        double precision.  The tests hold ``J`` to finite differences of
        :meth:`velocity_at_forces`.

        Both come as products, ``gather M B`` and ``gather J B`` for the matrix
        ``B`` the caller multiplies them by (:class:`FlowJacobian`): a Jacobian
        wants ``M ∂F/∂y`` and ``J ∂S/∂X`` (the forces' sparse derivative, the
        sources' motion with the nodes), and a sparse ``B`` goes into the walls'
        right-hand sides first, so the product with the walls' ``2 n_P``-long
        side runs over ``B``'s columns (the nodes' ``2 n_nodes``) rather than
        the sources' ``2n``.  The matrices with a side on the sources are formed
        sources first (:class:`FlowJacobian`), so that scipy's sparse products
        read them as they lie; formed the other way round, each product began
        by copying its dense factor into that layout, and on the converged
        ladder's finest cell (411 nodes, 1,356 sources, ε = 0.1 µm) the copies
        and the columns' selection were a quarter of a Jacobian
        (``pvcell bench --only cell-jacobian-resolved`` times one).  Most of what
        is left is the product of the gathered kernel with the far field's
        ``T`` (``W`` below, 822 × 3,577 × 3,577 through the corridor), then of
        ``W`` with the walls' right-hand sides: products over the exchange's
        entries, which a window around the cell (``far``) cuts to a few hundred.
        Single precision for these products was tried and not kept: with the
        mobility 1.1e-4 from the double-precision one (the mobility of a point
        near a wall is a small difference, and its normal part is what the
        contact's stiffness meets), the 40 Pa creeping transit (barrier contact)
        took 693 steps and 210 Jacobians against 583 and 157.

        Parameters
        ----------
        pressure_drop : float
        force_points, forces : ndarray, shape (n, 2)
        gather : matrix, shape (2m, 2n), optional
            As for :meth:`mobility`: both results come multiplied by it on the left.
        far : FarFieldExchange, optional
            The exchange to go through, one that covers ``force_points``: a window of the far
            field around them (:meth:`far_field_for`, :meth:`lagrangian.far_field.FarFieldExchange.window`)
            gives the same matrices to the decomposition's tolerance, its dense products over the
            window's entries.  By default the far field's corridor where it covers the points, else
            the exact exchange.

        Returns
        -------
        FlowJacobian
        """
        from lagrangian.compiled import (stokeslet_gradient_matrix, stokeslet_gradient_sum, stokeslet_matrix,
                                         stokeslet_matrix_pair)

        X = np.ascontiguousarray(np.atleast_2d(force_points), dtype=float)
        F = np.ascontiguousarray(forces, dtype=float).reshape(-1, 2)
        if far is None:
            far = self.far_field_for(X) if self.backend == "numba" else None
        points, epsilons = (far.points, far.epsilons) if far is not None else (self.points, self.epsilons)
        rows = far.take if far is not None else np.arange(2 * len(points))
        scale = 1.0 / (4.0 * math.pi * self.mu)
        n = 2 * len(X)
        # The matrices with a side on the sources are formed transposed, sources first: a sparse
        # factor on the sources then meets contiguous rows (FlowJacobian).
        if self._shared:
            # The kernel is even in the offset with symmetric 2x2 blocks: K(X, P) is both the points'
            # flow at the sources and the transpose of the sources' flow at the points.
            to_points_t = np.empty((n, 2 * len(points)))
            stokeslet_matrix(X, points, self.force_epsilon, scale, to_points_t)
            from_points_t = to_points_t
        else:
            to_points, from_points = np.empty((2 * len(points), n)), np.empty((2 * len(points), n))
            stokeslet_matrix_pair(points, np.ascontiguousarray(epsilons), X, self.force_epsilon, scale, to_points,
                                  from_points)
            to_points_t, from_points_t = np.ascontiguousarray(to_points.T), np.ascontiguousarray(from_points.T)
        unit_t = np.empty((n, len(rows) + 1))  # the system's right-hand side per unit force, transposed
        _take_columns(to_points_t, rows, unit_t[:, :-1])
        np.negative(unit_t[:, :-1], out=unit_t[:, :-1])
        unit_t[:, -1] = -self._pressure_row(X, self.force_epsilon)
        seen = from_points_t if gather is None else np.asarray(gather @ from_points_t)
        left = _take_columns(seen, rows, np.empty((len(seen), len(rows))))
        rhs = unit_t.T @ F.ravel()
        rhs[-1] += pressure_drop
        if far is not None:
            adjoint = left @ far.T[:-1]
            wall_forces = np.zeros(2 * len(points))
            wall_forces[rows] = far.T[:-1] @ rhs
        else:
            padded = np.zeros((self.n_unknowns, left.shape[0]))
            padded[:-1] = left.T
            adjoint = self._factor.solve(padded, trans=True).T
            wall_forces = self._factor.solve(rhs)[:-1]
        own = np.empty((n, n))
        stokeslet_matrix(X, X, self.force_epsilon, scale, own)
        own_t = own if gather is None else np.ascontiguousarray(np.asarray(gather @ own).T)  # own is symmetric
        # The dipoles: moving source m changes the walls' right-hand side by D(P - X_m)[F_m] and
        # its mean-pressure row (central differences of that row: each source's entry depends on
        # its own position only, so two evaluations per direction give them all).
        dipoles_t = np.empty((n, len(rows) + 1))
        at_points_t = np.empty((n, 2 * len(points)))
        stokeslet_gradient_matrix(points, X, F, self.force_epsilon, scale, at_points_t, True)
        _take_columns(at_points_t, rows, dipoles_t[:, :-1])
        h = 1e-6 * self.force_epsilon
        for d in range(2):
            shift = np.zeros(2)
            shift[d] = h
            slope = (self._pressure_row(X + shift, self.force_epsilon)
                     - self._pressure_row(X - shift, self.force_epsilon)).reshape(-1, 2) / (2.0 * h)
            dipoles_t[d::2, -1] = -np.einsum("mc,mc->m", slope, F)
        # The points' own flow: -D(X_q - X_m)[F_m] off the diagonal, the field's gradient on it.
        local = np.empty((n, n))
        stokeslet_gradient_matrix(X, X, F, self.force_epsilon, scale, local)
        np.negative(local, out=local)
        field, walls_field = np.empty((len(X), 2, 2)), np.empty((len(X), 2, 2))
        stokeslet_gradient_sum(X, X, F, np.full(len(X), self.force_epsilon), scale, field)
        stokeslet_gradient_sum(X, points, wall_forces.reshape(-1, 2), np.ascontiguousarray(epsilons), scale,
                               walls_field)
        diagonal = np.arange(len(X))
        local.reshape(len(X), 2, len(X), 2)[diagonal, :, diagonal, :] += field + walls_field
        local_t = np.ascontiguousarray((local if gather is None else np.asarray(gather @ local)).T)
        velocity = (own @ F.ravel() + from_points_t @ wall_forces).reshape(-1, 2)
        return FlowJacobian(adjoint, unit_t, own_t, dipoles_t, local_t, velocity)

    def _compressed_mobility(self, far: "FarFieldExchange", X: np.ndarray, gather=None) -> np.ndarray:
        """:meth:`mobility` through ``far`` (in double precision: the product with ``T`` is
        small enough)."""
        from lagrangian.compiled import stokeslet_matrix, stokeslet_matrix_pair

        scale = 1.0 / (4.0 * math.pi * self.mu)
        to_points = np.empty((2 * len(far.points), 2 * len(X)))
        if self._shared:
            stokeslet_matrix(far.points, X, self.force_epsilon, scale, to_points)
            from_points = to_points
        else:
            from_points = np.empty_like(to_points)
            stokeslet_matrix_pair(far.points, far.epsilons, X, self.force_epsilon, scale, to_points, from_points)
        r = np.empty((len(far.take) + 1, 2 * len(X)))
        r[:-1] = -to_points[far.take]
        r[-1] = -self._pressure_row(X, self.force_epsilon)
        own = np.empty((2 * len(X), 2 * len(X)))
        stokeslet_matrix(X, X, self.force_epsilon, scale, own)
        if gather is not None:
            left = np.asarray(gather @ from_points[far.take].T)
            return (left @ far.T[:-1]) @ r + gather @ own
        response = far.T[:-1] @ r
        return from_points[far.take].T @ response + own

    def velocity(self, solution: ChannelSolution, targets: np.ndarray) -> np.ndarray:
        """Fluid velocity at ``targets``, shape ``(n, 2)``."""
        targets = np.atleast_2d(targets)
        u = self._field(targets, self.points, solution.forces, self.epsilon)
        if len(solution.force_points):
            u += self._field(targets, solution.force_points, solution.external_forces, self.force_epsilon)
        return u

    def flow_field(self, pressure_drop: float, force_points: np.ndarray, forces: np.ndarray
                   ) -> Callable[[np.ndarray], np.ndarray]:
        """The fluid's velocity of ``pressure_drop`` and ``forces`` at ``force_points``, as a function
        of the targets: ``velocity(solve(pressure_drop, force_points, forces), targets)``.

        With a far field attached (:meth:`compress_far_field`) and every force point in its
        corridor, the channel's forces are those of :class:`FarFieldExchange`: its near points'
        and its skeleton's, which stands for the far points seen from the corridor.  Targets in the
        corridor then get the flow of those, within the exchange's tolerance of the exact one, and
        no solve of the whole system is made (the membrane's leak, sampled along its segments at
        every output: :meth:`lagrangian.cell.CellModel.leak`); targets outside it get the exact one.
        """
        X = np.ascontiguousarray(np.atleast_2d(force_points), dtype=float)
        F = np.ascontiguousarray(forces, dtype=float).reshape(-1, 2)
        far = self.far_field_for(X)
        if far is None:
            solution = self.solve(pressure_drop, X, F)
            return lambda targets: self.velocity(solution, targets)
        reduced = self._skeleton_forces(far, np.array([float(pressure_drop)]), X, F[None],
                                        self._field(far.points, X, F, self.force_epsilon)[None])[0][0]
        epsilon = self.epsilon if np.ndim(self.epsilon) == 0 else far.epsilons

        def velocity(targets: np.ndarray) -> np.ndarray:
            targets = np.atleast_2d(targets)
            if not far.covers(targets):
                return self.velocity(self.solve(pressure_drop, X, F), targets)
            return self._field(targets, far.points, reduced, epsilon) + self._field(targets, X, F, self.force_epsilon)

        return velocity

    def _mean_pressure_difference(self, X: np.ndarray, F: np.ndarray) -> float:
        """``SΠ(X) F``: the inlet's mean pressure less the outlet's of the forces ``F`` at ``X`` (compiled)."""
        from lagrangian.compiled import stokeslet_pressure_mean

        return (stokeslet_pressure_mean(self.inlet_line.points, self.inlet_line.weights, X, F, self.force_epsilon)
                - stokeslet_pressure_mean(self.outlet_line.points, self.outlet_line.weights, X, F, self.force_epsilon))

    def _field(self, targets: np.ndarray, sources: np.ndarray, forces: np.ndarray,
               epsilon: float | np.ndarray) -> np.ndarray:
        """:func:`velocity` of ``forces`` at ``sources`` (shape ``(n_t, 2)``), compiled with ``backend="numba"``
        (:func:`lagrangian.compiled.stokeslet_velocity`: no ``(n_t, n_s, 2)`` temporaries, the leak's
        thousands of points at a fraction of the cost; one ε for every source: a per-source ε, graded
        walls', goes through numpy)."""
        if self.backend != "numba" or len(sources) == 0 or np.ndim(epsilon) > 0:
            return velocity(targets, sources, forces, epsilon, self.mu)
        from lagrangian.compiled import stokeslet_velocity

        out = np.empty((len(targets), 2))
        stokeslet_velocity(np.ascontiguousarray(targets, dtype=float), np.ascontiguousarray(sources, dtype=float),
                           np.ascontiguousarray(np.reshape(forces, (-1, 2)), dtype=float), float(epsilon), out)
        return out / (4.0 * math.pi * self.mu)

    def pressure(self, solution: ChannelSolution, targets: np.ndarray) -> np.ndarray:
        """Pressure at ``targets``, shape ``(n,)``; the same gauge as the constraint uses."""
        targets = np.atleast_2d(targets)
        p = pressure(targets, self.points, solution.forces, self.epsilon)
        if len(solution.force_points):
            p += pressure(targets, solution.force_points, solution.external_forces, self.force_epsilon)
        return p

    def outlet_pressure(self, solution: ChannelSolution) -> float:
        """Mean pressure on the outlet line (the inset line's mean carried downstream by the
        Poiseuille gradient), to put pressures in the gauge ``p̄_outlet = 0``."""
        gradient = 2.0 * self.mu * solution.u_max / self.half_height**2
        mean = self.outlet_line.weights @ self.pressure(solution, self.outlet_line.points)
        return float(mean - gradient * self.outlet_line.inset)

    def mean_pressure_drop(self, solution: ChannelSolution) -> float:
        """The constraint's left-hand side, evaluated from the solved forces."""
        gradient = 2.0 * self.mu * solution.u_max / self.half_height**2
        p_in = self.inlet_line.weights @ self.pressure(solution, self.inlet_line.points)
        p_out = self.outlet_line.weights @ self.pressure(solution, self.outlet_line.points)
        return float(p_in - p_out + gradient * (self.inlet_line.inset + self.outlet_line.inset))


@dataclass(frozen=True)
class ThroughExchange:
    """A channel whose exchange with forces ``far`` covers goes through ``far`` (a window of its
    corridor, :meth:`FarFieldExchange.window`), for the calls a membrane strategy makes of its
    fluid (:meth:`lagrangian.spreading.NodeMembrane.velocity`); forces elsewhere get the
    channel's own exchange."""

    channel: ChannelStokeslets
    far: FarFieldExchange

    def velocity_at_forces(self, pressure_drop: float, force_points: np.ndarray, forces: np.ndarray
                           ) -> tuple[np.ndarray, ChannelSolution]:
        return self.channel.velocity_at_forces(pressure_drop, force_points, forces, self.far)

    def velocity_at_force_sets(self, pressure_drops: np.ndarray, force_points: np.ndarray,
                               force_sets: np.ndarray) -> np.ndarray:
        return self.channel.velocity_at_force_sets(pressure_drops, force_points, force_sets, self.far)


def _own_flows(X: np.ndarray, F: np.ndarray, epsilon: float) -> np.ndarray:
    """``4πμ u`` at ``X`` of each force set ``F[j]`` at ``X`` itself, shape ``(k, n, 2)``, by the
    compiled loops: a set of zero forces has none; one set takes each pair's coefficients once for
    both its points (:func:`~lagrangian.compiled.stokeslet_self_sum`); several keep the coefficients
    of the first for the others."""
    from lagrangian.compiled import stokeslet_self_sum, stokeslet_sum, stokeslet_sum_with

    own = np.zeros(F.shape)
    loaded = [j for j in range(len(F)) if F[j].any()]
    if len(loaded) == 1:
        stokeslet_self_sum(X, F[loaded[0]], epsilon, own[loaded[0]])
    elif loaded:
        iso, dyad = np.empty((len(X), len(X))), np.empty((len(X), len(X)))
        stokeslet_sum(X, X, F[loaded[0]], epsilon, iso, dyad, own[loaded[0]])
        for j in loaded[1:]:
            stokeslet_sum_with(X, X, F[j], iso, dyad, own[j])
    return own


def _take_columns(matrix: np.ndarray, columns: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``out[:] = matrix[:, columns]``, returned: the leading run ``0, 1, ..., j - 1`` of ``columns`` (the far
    field's near points, or all of them) by a slice, the rest by ``np.take`` (indexing columns of a
    C-ordered matrix with an array was ten times slower on the converged ladder's finest cell)."""
    apart = np.flatnonzero(columns != np.arange(len(columns)))
    run = int(apart[0]) if len(apart) else len(columns)
    out[:, :run] = matrix[:, :run]
    if run < len(columns):
        out[:, run:] = np.take(matrix, columns[run:], axis=1)
    return out


#: The share of stored entries below which :class:`FlowJacobian` multiplies a sparse ``B`` into the walls'
#: right-hand sides first.  Measured on the paper's cell: the sources' motion ``∂S/∂X`` (1.4 % stored)
#: 4.4 ms that way against 5.8 ms through the dense product; the forces' derivative (20 % stored) 17 ms
#: against 7 ms.
SPARSE_FIRST = 0.05


@dataclass
class FlowJacobian:
    r"""The parts of :meth:`ChannelStokeslets.flow_jacobian_parts`, multiplied on demand.

    ``gather M = W U + O`` and ``gather J = W D + L``, with ``W`` the walls'
    answer seen at the points (``K(X, P) A^{-1}`` gathered, or its product with
    the far field's ``T``), ``U`` the system's right-hand side per unit force,
    ``D`` the sources' dipoles, ``O`` and ``L`` the points' own parts
    (gathered).  :meth:`mobility_times` and :meth:`derivative_times` form
    ``W (U B)``: ``U B`` first, whose cost is ``U``'s size times ``B``'s stored
    entries for a sparse ``B``.  ``U``, ``D``, ``O`` and ``L`` are kept
    transposed (``unit_t`` is ``Uᵀ``, C-contiguous): scipy multiplies a sparse
    matrix into a dense one row by row, and ``U B = (Bᵀ Uᵀ)ᵀ`` then reads ``Uᵀ``
    as it lies, where ``U B`` itself would copy ``U`` into that layout first.
    """

    walls: np.ndarray
    unit_t: np.ndarray
    own_t: np.ndarray
    dipoles_t: np.ndarray
    local_t: np.ndarray
    velocity: np.ndarray

    @staticmethod
    def _times(walls: np.ndarray, right_t: np.ndarray, own_t: np.ndarray, B) -> np.ndarray:
        if B is None:
            return walls @ right_t.T + own_t.T
        if not sp.issparse(B):
            return walls @ (right_t.T @ B) + own_t.T @ B
        if B.nnz > SPARSE_FIRST * B.shape[0] * B.shape[1]:
            # Dense enough that BLAS's product with the walls first is cheaper than scipy's sparse one.
            return np.asarray(B.T @ (right_t @ walls.T + own_t)).T
        return walls @ np.asarray(B.T @ right_t).T + np.asarray(B.T @ own_t).T

    def mobility_times(self, B=None) -> np.ndarray:
        """``gather M B`` (``gather M`` for ``B = None``); ``B`` dense, sparse or a vector."""
        return self._times(self.walls, self.unit_t, self.own_t, B)

    def derivative_times(self, B=None) -> np.ndarray:
        """``gather J B`` (``gather J`` for ``B = None``)."""
        return self._times(self.walls, self.dipoles_t, self.local_t, B)
