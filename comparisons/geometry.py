r"""The stepped microfluidic channel (paper Section 4, Fig. 8) as plain arrays.

The paper gives the wide sections' height ``2R = 44 µm`` and the narrow
section's width ``w = 12.6 µm`` (Table 1) and, in Section 4.4, the narrow
section's length ``51 µm``; it gives neither the lengths of the wide
sections nor where the inlet and outlet are.  The project's defaults (issue
4): a narrow section from ``x = 0`` to ``x = 51 µm``, wide sections of
``44 µm`` on either side (inlet at ``x = -44``, outlet at ``x = 95``), sharp
corners unless ``corner_radius`` rounds the four re-entrant ones (each arc
a polyline of :data:`ARC_SEGMENTS` segments), the channel symmetric about
``y = 0``.  Lengths are in µm.

Both channel solvers mesh or discretise the same :class:`ChannelGeometry`:
the finite-element reference through :meth:`ChannelGeometry.outline` (a
counter-clockwise polygon with the kind of every edge), the regularized
Stokeslets through :meth:`ChannelGeometry.wall_segments` and the inlet and
outlet lines.  Setting ``narrow_width = height`` gives a straight channel.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.path import Path

WALL, INLET, OUTLET = "wall", "inlet", "outlet"
#: Segments of the polyline that stands for each rounded corner's quarter circle.
ARC_SEGMENTS = 16


@dataclass(frozen=True)
class ChannelGeometry:
    """A channel of ``height`` with a centred narrow section of ``narrow_width``.

    Attributes
    ----------
    height : float
        Height ``2R`` of the wide sections (µm).
    narrow_width : float
        Width ``w`` of the narrow section (µm), at most ``height``.
    narrow_length : float
        Length of the narrow section, which starts at ``x = 0`` (µm).
    inlet_length, outlet_length : float
        Lengths of the wide sections upstream and downstream (µm).
    corner_radius : float
        Radius of the four re-entrant corners (µm); 0 keeps them sharp.
    """

    height: float = 44.0
    narrow_width: float = 12.6
    narrow_length: float = 51.0
    inlet_length: float = 44.0
    outlet_length: float = 44.0
    corner_radius: float = 0.0

    def __post_init__(self) -> None:
        for name in ("height", "narrow_width", "narrow_length", "inlet_length", "outlet_length"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.narrow_width > self.height:
            raise ValueError(
                f"narrow_width = {self.narrow_width} is wider than the channel height = {self.height}"
            )
        step = 0.5 * (self.height - self.narrow_width)
        # Strictly below: an arc meeting the next one (or the wide wall) would leave a zero-length edge.
        if self.corner_radius < 0.0 or self.corner_radius > 0.0 and (
                self.straight or self.corner_radius >= min(step, 0.5 * self.narrow_length)):
            raise ValueError(
                f"corner_radius = {self.corner_radius} must be at least 0 and below the step height {step:g} "
                f"and half the narrow length {0.5 * self.narrow_length:g} (0 for a straight channel)"
            )
        if 0.0 < self.corner_radius < 1e-6 * self.narrow_width:
            # Its arc's chords would be shorter than round-off can orient (NaN tangents).
            raise ValueError(f"corner_radius = {self.corner_radius} is too small to draw: use 0 for sharp "
                             f"corners, or at least {1e-6 * self.narrow_width:g}")

    @property
    def half_height(self) -> float:
        """``R``, half the height of the wide sections (µm)."""
        return 0.5 * self.height

    @property
    def x_inlet(self) -> float:
        return -self.inlet_length

    @property
    def x_outlet(self) -> float:
        return self.narrow_length + self.outlet_length

    @property
    def length(self) -> float:
        """Inlet to outlet (µm)."""
        return self.x_outlet - self.x_inlet

    @property
    def straight(self) -> bool:
        return self.narrow_width == self.height

    @cached_property
    def _outline(self) -> tuple[np.ndarray, list[str]]:
        # Built once per geometry: the cell's right-hand side asks for the walls at every
        # evaluation, and rounding the corners was, uncached, a quarter of a transit's time.
        vertices, kinds = self._build_outline()
        vertices.setflags(write=False)
        return vertices, kinds

    @cached_property
    def _walls(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        ends = np.roll(self._outline[0], -1, axis=0)
        segments = np.array([(a, b) for a, b, k in zip(self._outline[0], ends, self._outline[1]) if k == WALL])
        segments.setflags(write=False)
        a, ab = np.ascontiguousarray(segments[:, 0]), segments[:, 1] - segments[:, 0]
        return segments, a, ab, np.einsum("sk,sk->s", ab, ab)

    @cached_property
    def _path(self) -> Path:
        from matplotlib.path import Path  # here, not at import: it costs every command 0.2 s

        return Path(self._outline[0])

    def outline(self) -> tuple[np.ndarray, list[str]]:
        """Counter-clockwise polygon of the channel and the kind of each edge.

        Returns
        -------
        vertices : ndarray, shape (n, 2)
            Corners, starting at the inlet's bottom end; edge ``i`` runs from
            vertex ``i`` to vertex ``i + 1`` (cyclically).
        kinds : list of str
            ``"wall"``, ``"inlet"`` or ``"outlet"`` for each edge.
        """
        vertices, kinds = self._outline
        return vertices.copy(), list(kinds)

    def _build_outline(self) -> tuple[np.ndarray, list[str]]:
        R, h, L = self.half_height, 0.5 * self.narrow_width, self.narrow_length
        x0, x1 = self.x_inlet, self.x_outlet
        if self.straight:
            vertices = [(x0, -R), (x1, -R), (x1, R), (x0, R)]
            kinds = [WALL, OUTLET, WALL, INLET]
        else:
            vertices = [(x0, -R), (0.0, -R), (0.0, -h), (L, -h), (L, -R), (x1, -R),
                        (x1, R), (L, R), (L, h), (0.0, h), (0.0, R), (x0, R)]
            kinds = [WALL] * 5 + [OUTLET] + [WALL] * 5 + [INLET]
        if self.corner_radius > 0.0:
            vertices, kinds = _round_corners(vertices, kinds, (2, 3, 8, 9), self.corner_radius)
        return np.array(vertices, dtype=float), kinds

    def wall_segments(self) -> np.ndarray:
        """The solid walls (top, bottom and the step faces) as segments, shape ``(n, 2, 2)``."""
        return self._walls[0].copy()

    def protruding_vertices(self) -> tuple[np.ndarray, np.ndarray]:
        """The walls' vertices that point into the fluid (where the counter-clockwise outline turns
        clockwise: the re-entrant corners, or the vertices of their rounding arcs), and half the
        length of the two wall edges at each.  The barrier contact holds the membrane off them
        (:mod:`lagrangian.contact`)."""
        vertices, kinds = self._outline
        before, after = np.roll(vertices, 1, axis=0), np.roll(vertices, -1, axis=0)
        e_in, e_out = vertices - before, after - vertices
        turn = e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0]
        walls_both = np.array([kinds[i - 1] == WALL and kinds[i] == WALL for i in range(len(kinds))])
        pick = (turn < 0.0) & walls_both
        share = 0.5 * (np.hypot(*e_in.T) + np.hypot(*e_out.T))
        return vertices[pick].copy(), share[pick]

    def reentrant_corners(self) -> np.ndarray:
        """The four corners where the narrow section meets the steps (the flow's singular points)."""
        if self.straight:
            return np.zeros((0, 2))
        h, L = 0.5 * self.narrow_width, self.narrow_length
        corners = np.array([(0.0, -h), (L, -h), (L, h), (0.0, h)])
        if self.corner_radius > 0.0:
            # The middle of each arc: where the rounded corner's flow is fastest-varying.
            inward = np.array([(1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)])
            corners = corners + self.corner_radius * (1.0 - np.sqrt(0.5)) * inward
        return corners

    def half_width_at(self, x: np.ndarray) -> np.ndarray:
        """Half the channel's width at abscissa ``x`` (the narrow one on ``[0, narrow_length]``)."""
        x = np.asarray(x, dtype=float)
        narrow = (x >= 0.0) & (x <= self.narrow_length)
        return np.where(narrow, 0.5 * self.narrow_width, self.half_height)

    def narrow_distance(self, points: np.ndarray) -> np.ndarray:
        """Distance from each point to the narrow section, the rectangle ``[0, narrow_length] x
        [-w/2, w/2]`` (0 inside it): how far a wall point is from where the cell is squeezed."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        dx = np.maximum(np.maximum(-points[:, 0], points[:, 0] - self.narrow_length), 0.0)
        dy = np.maximum(np.abs(points[:, 1]) - 0.5 * self.narrow_width, 0.0)
        return np.hypot(dx, dy)

    def contains(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Whether each point lies inside the channel, at least ``margin`` from every wall
        and strictly between the inlet and outlet lines."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        x, y = points[:, 0], points[:, 1]
        inside = (x > self.x_inlet) & (x < self.x_outlet) & (np.abs(y) < self.half_width_at(x))
        if self.corner_radius > 0.0:
            # The rounded corners add fluid beside the steps: the exact polygon decides there.
            near = (np.abs(x) < self.corner_radius) | (np.abs(x - self.narrow_length) < self.corner_radius)
            if near.any():
                inside[near] = self._path.contains_points(points[near]) & (x[near] > self.x_inlet)
        if margin > 0.0:
            inside &= self.wall_distance(points)[0] >= margin
        return inside

    def wall_distance(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distance from each point to the nearest solid wall, and the unit vector from
        that wall point toward the point (the direction a repulsion pushes).

        Returns
        -------
        distance : ndarray, shape (n,)
        direction : ndarray, shape (n, 2)
        """
        from lagrangian.compiled import nearest_on_segments  # numba compiles on first use only

        points = np.ascontiguousarray(np.atleast_2d(np.asarray(points, dtype=float)))
        _, a, ab, length2 = self._walls
        distance, direction = np.empty(len(points)), np.empty((len(points), 2))
        nearest_on_segments(points, a, ab, length2, distance, direction)
        return distance, direction

    def wall_contact(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`wall_distance` and the curvature of the distance at each point: ``1/d`` where
        the nearest wall point is a vertex of the walls, 0 on a flat stretch
        (:func:`lagrangian.compiled.nearest_wall_with_curvature`)."""
        from lagrangian.compiled import nearest_wall_with_curvature

        points = np.ascontiguousarray(np.atleast_2d(np.asarray(points, dtype=float)))
        _, a, ab, length2 = self._walls
        distance, direction, curvature = np.empty(len(points)), np.empty((len(points), 2)), np.empty(len(points))
        nearest_wall_with_curvature(points, a, ab, length2, distance, direction, curvature)
        return distance, direction, curvature


def _round_corners(vertices: list, kinds: list, corners: tuple[int, ...], radius: float) -> tuple[list, list]:
    """Replace each right-angled vertex in ``corners`` by a quarter circle of ``radius`` tangent to
    both its edges (a polyline of :data:`ARC_SEGMENTS` wall segments)."""
    V = np.asarray(vertices, dtype=float)
    out_v, out_k = [], []
    for i, (vertex, kind) in enumerate(zip(V, kinds)):
        if i not in corners:
            out_v.append(tuple(vertex))
            out_k.append(kind)
            continue
        u_in = vertex - V[i - 1]
        u_out = V[(i + 1) % len(V)] - vertex
        u_in, u_out = u_in / np.linalg.norm(u_in), u_out / np.linalg.norm(u_out)
        centre = vertex - radius * u_in + radius * u_out
        start, end = vertex - radius * u_in - centre, vertex + radius * u_out - centre
        a0, a1 = np.arctan2(start[1], start[0]), np.arctan2(end[1], end[0])
        a1 = a0 + (a1 - a0 + np.pi) % (2.0 * np.pi) - np.pi  # the quarter turn, not three quarters
        for angle in np.linspace(a0, a1, ARC_SEGMENTS + 1):
            out_v.append(tuple(centre + radius * np.array([np.cos(angle), np.sin(angle)])))
            out_k.append(WALL)
    return out_v, out_k
