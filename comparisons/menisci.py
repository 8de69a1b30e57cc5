r"""The exact blocking pressure of a membrane-only body at the channel's entrance (Laplace).

A body with no network (the cell's moduli near zero) is its membrane alone:
a closed curve of uniform tension around a fixed area (2D Stokes flow keeps
the area a closed membrane encloses).  Held still at the entrance by a drive
``ΔP``, its free parts carry no viscous stress and each is an arc of constant
curvature: Laplace's law on the front and on the rear meniscus,

.. math:: p_\mathrm{in} - p_f = \frac{T}{R_f}, \qquad p_\mathrm{in} - p_r = \frac{T}{R_r},
          \qquad \Delta P = p_r - p_f = T\left(\frac1{R_f} - \frac1{R_r}\right),

with the tension of Eq. 59 for a uniform stretch, :math:`T = \gamma + k(L/L_0 - 1)`
(``L`` the perimeter, :math:`L_0` its rest length).  The body passes once the
drive exceeds the largest such :math:`\Delta P` along its way in, the
**blocking pressure** :math:`\Delta P_c` (below it the body stops where
:math:`\Delta P(s)` first reaches the drive).

The shapes (``b`` the narrow section's half-width, ``r`` the corner radius; the
corner's arc is the circle of centre :math:`C = (r, b + r)`, radius ``r``):

* Every free arc is centred on the axis (the channel is symmetric) and leaves
  the wall tangentially: at a departure point a kink would need the wall to
  pull the membrane, and a contact only pushes.  An arc centred at ``(c, 0)``
  that wraps onto the corner is externally tangent to its circle:
  :math:`R(c) = |C - (c, 0)| - r`, touching it at :math:`C + r\,((c,0) - C)/|C - (c,0)|`,
  on the corner's arc exactly when :math:`c \le r`.
* **Entering** (``c_0 ≤ c_f ≤ r``): the front arc (centre :math:`c_f`, a minor arc)
  and the rear arc (centre :math:`c_r < c_f`, a major arc) both wrap onto the
  corner, the membrane lying on the corner's arc between their tangent
  points.  It starts from the resting disk touching the corners
  (:math:`R(c_0) = R_0`) and ends with the front a semicircle of radius ``b``
  (:math:`c_f = r`).
* **Advancing** (:math:`x_f \ge r`): the front a semicircle of radius ``b`` centred at
  :math:`x_f`, the membrane on the narrow walls from ``x = r`` to :math:`x_f`,
  the rear still wrapped onto the corner, until it too is a semicircle of
  radius ``b`` (:math:`c_r = r`), where :math:`\Delta P = 0`.
* The rear cannot spread on the step's face: leaving the flat face
  tangentially would need a centre off the axis, and a free rear arc never
  reaches the face (:math:`R_r^2 - c_r^2 < (b + r)^2` for every :math:`c_r`), so
  the wrapped rear is the only one.  It would spread on the wide walls only at
  :math:`R_r` = the half-height, far above a cell's size (checked).

Each shape's area and perimeter are exact: the area is :math:`2\oint x\,dy` over
the upper half's arcs (:func:`_arc_x_dy`), the rear's centre found from the
area by Brent's method, and the path's largest :math:`\Delta P` refined by a
bounded scalar search around the densest sample's best.  The largest lies
while the body is still entering, before the front is a semicircle: as the
front narrows, its cap beyond the corners gains area, which the rear loses,
so the rear shrinks before the front has done narrowing.  For sharp corners
and no stretch (``r = 0``, ``k = 0``) both menisci are caps through the
corners :math:`(0, \pm b)`, whose areas are closed forms, and
:math:`\Delta P_c = \max_{R_f} \gamma(1/R_f - 1/R_r(R_f))`: the tests hold the
general path to it.  With ``k > 0`` the tension grows with the perimeter.

This is the 2D form of the liquid-drop model of micropipette aspiration,
whose threshold suction :math:`2T(1/R_p - 1/R_c)` Evans and Yeung measured
cortical tensions by (Biophys. J. 56:151, 1989).  Derganc, Božič, Svetina and
Žekš (Biophys. J. 79:153, 2000) analyse its stability by energy minimisation
and find what the path here finds: for a drop of fixed volume the critical
point comes slightly before the projection reaches the pipette's radius, and
an elastic area expansivity (here ``k``) moves it further in.

The threshold is a small difference of two Laplace pressures (about
:math:`T/b` against :math:`T/R_r`, with :math:`R_r` only 15 % above ``b`` for
Table 1's body), so it is sensitive to the lengths: the polygon's area
instead of the disk's (1.4 % smaller on the paper's 22 membrane nodes) moves
it by 5 %, and so does a film of ``δ_w``.

``gap`` offsets the walls by the film the contact leaves (the narrow
half-width becomes ``b - gap``, the corner radius ``r + gap``), to measure how
much a film of the barrier's width (``δ_w``) moves :math:`\Delta P_c`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, minimize_scalar

#: Samples of the body's way in (each phase) before the bounded search refines the best.
PATH_SAMPLES = 400
#: Brent's tolerance on the rear's centre (µm): far below any length the comparison resolves.
CENTRE_TOLERANCE = 1e-13


@dataclass(frozen=True)
class Entrance:
    """The entrance's geometry as the menisci see it (µm).

    Attributes
    ----------
    half_width : float
        ``b``, half the narrow section's width.
    corner_radius : float
        ``r``, the re-entrant corner's radius (0: sharp).
    half_height : float
        Half the wide section's height (the rear's largest radius).
    gap : float
        The film between membrane and walls: the walls the body wraps are
        offset by it into the fluid.
    """

    half_width: float = 6.3
    corner_radius: float = 2.0
    half_height: float = 22.0
    gap: float = 0.0

    @property
    def b(self) -> float:
        return self.half_width - self.gap

    @property
    def r(self) -> float:
        return self.corner_radius + self.gap

    def centre(self) -> np.ndarray:
        """The corner circle's centre ``C = (r, b + r)`` (the same for any gap)."""
        return np.array([self.corner_radius, self.half_width + self.corner_radius])


@dataclass(frozen=True)
class Shape:
    """One symmetric equilibrium shape on the body's way in (µm, pN/µm, Pa).

    Attributes
    ----------
    position : float
        The path's coordinate: the front arc's centre (``c_f`` entering, ``x_f`` advancing).
    front_radius, rear_radius : float
        :math:`R_f` and :math:`R_r`.
    rear_centre : float
        :math:`c_r`.
    area, perimeter : float
        The whole body's.
    tension : float
        Eq. 59 at the uniform stretch ``perimeter / rest_length``.
    pressure : float
        :math:`T(1/R_f - 1/R_r)`, the drive that holds the body here.
    """

    position: float
    front_radius: float
    rear_radius: float
    rear_centre: float
    area: float
    perimeter: float
    tension: float
    pressure: float

    @property
    def front_x(self) -> float:
        """The front's tip."""
        return self.position + self.front_radius

    @property
    def rear_x(self) -> float:
        """The rear's tip."""
        return self.rear_centre - self.rear_radius


def _arc_x_dy(cx: float, rho: float, t1: float, t2: float) -> float:
    r"""``∫ x dy`` along the arc ``(cx, cy) + ρ(cos t, sin t)``, ``t`` from ``t1`` to ``t2``:
    :math:`c_x\rho(\sin t_2 - \sin t_1) + \tfrac{\rho^2}2[(t_2 - t_1) + (\sin 2t_2 - \sin 2t_1)/2]`."""
    return cx * rho * (math.sin(t2) - math.sin(t1)) + 0.5 * rho * rho * (
        (t2 - t1) + 0.5 * (math.sin(2.0 * t2) - math.sin(2.0 * t1)))


def _wrapped(entrance: Entrance, c: float) -> tuple[float, float, float]:
    """The arc centred at ``(c, 0)`` tangent to the corner: its radius, its tangent point's angle
    about ``(c, 0)`` and the same point's angle about the corner's centre."""
    cx, cy = entrance.centre()
    distance = math.hypot(cx - c, cy)
    radius = distance - entrance.r
    return radius, math.atan2(cy, cx - c), math.atan2(-cy, c - cx)


def _half_area_and_length(entrance: Entrance, front: float, rear: float) -> tuple[float, float, float, float]:
    """The upper half's area and boundary length, and the two radii, at front centre ``front``
    (entering while ``front <= r``, advancing beyond) and rear centre ``rear``."""
    r = entrance.r
    cx = entrance.centre()[0]
    rear_radius, rear_angle, rear_corner = _wrapped(entrance, rear)
    area = _arc_x_dy(rear, rear_radius, rear_angle, math.pi)
    length = rear_radius * (math.pi - rear_angle)
    if front <= cx:
        front_radius, front_angle, front_corner = _wrapped(entrance, front)
        area += _arc_x_dy(front, front_radius, 0.0, front_angle)
        length += front_radius * front_angle
    else:
        front_radius, front_corner = entrance.b, -0.5 * math.pi
        area += _arc_x_dy(front, front_radius, 0.0, 0.5 * math.pi)
        length += 0.5 * math.pi * front_radius + (front - cx)  # the quarter front, the narrow wall
    # The corner's arc between the tangent points, traversed clockwise about its centre.
    area += _arc_x_dy(cx, r, front_corner, rear_corner)
    length += r * (front_corner - rear_corner)
    return area, length, front_radius, rear_radius


def shape(entrance: Entrance, position: float, area: float, rest_length: float, gamma: float,
          k: float) -> Shape:
    """The equilibrium shape whose front is centred at ``position``, the rear from the area.

    Raises
    ------
    ValueError
        The body does not reach the corners at rest, or its rear would touch the wide walls.
    """
    cx = entrance.centre()[0]

    def excess(rear: float) -> float:
        return 2.0 * _half_area_and_length(entrance, position, rear)[0] - area

    hi = min(position, cx)
    top = excess(hi)
    # 1e-12 of the area: the round-off of the arcs' sums at a path's end, where the rear is at ``hi``.
    if top > 1e-12 * area:
        raise ValueError(f"no rear for the front at {position:g} µm: the body's area {area:g} µm² is "
                         "already inside the front's arc")
    if top >= 0.0:
        rear = hi
    else:
        span = max(1.0, abs(hi))
        lo = hi - span
        while excess(lo) < 0.0:
            span *= 2.0
            lo = hi - span
            if span > 1e6:
                raise ValueError(f"no rear encloses the area {area:g} µm²")
        rear = brentq(excess, lo, hi, xtol=CENTRE_TOLERANCE, rtol=4 * np.finfo(float).eps)
    half, half_length, front_radius, rear_radius = _half_area_and_length(entrance, position, rear)
    if rear_radius >= entrance.half_height - entrance.gap:
        raise ValueError(f"the rear's radius {rear_radius:.3g} µm reaches the wide walls")
    perimeter = 2.0 * half_length
    tension = gamma + k * (perimeter / rest_length - 1.0)
    return Shape(position=position, front_radius=front_radius, rear_radius=rear_radius, rear_centre=rear,
                 area=2.0 * half, perimeter=perimeter, tension=tension,
                 pressure=tension * (1.0 / front_radius - 1.0 / rear_radius))


def boundary(entrance: Entrance, body: Shape, points: int = 200) -> np.ndarray:
    """The shape's membrane as a closed counter-clockwise polyline, ``points`` a piece (for the
    figures, and for the tests' shoelace check of the arcs' exact area and length)."""
    cx, cy = entrance.centre()
    _, rear_angle, rear_corner = _wrapped(entrance, body.rear_centre)
    rear = body.rear_centre + body.rear_radius * np.exp(1j * np.linspace(rear_angle, math.pi, points))
    if body.position <= cx:
        _, front_angle, front_corner = _wrapped(entrance, body.position)
        front = body.position + body.front_radius * np.exp(1j * np.linspace(0.0, front_angle, points))
    else:
        front_corner = -0.5 * math.pi
        front = np.concatenate([body.position + body.front_radius * np.exp(1j * np.linspace(0.0, 0.5 * math.pi, points)),
                                np.linspace(body.position, cx, points)[1:] + 1j * entrance.b])
    corner = cx + 1j * cy + entrance.r * np.exp(1j * np.linspace(front_corner, rear_corner, points))
    upper = np.concatenate([front, corner[1:], rear[1:]])
    whole = np.concatenate([upper, np.conj(upper[::-1])[1:-1]])
    return np.column_stack([whole.real, whole.imag])


def path_limits(entrance: Entrance, area: float) -> tuple[float, float, float]:
    """The path's ends: the resting disk's centre as it first touches the corners, the front's
    centre where it becomes a semicircle, and where the rear does (the body then all inside)."""
    radius = math.sqrt(area / math.pi)
    cx, cy = entrance.centre()
    reach = (radius + entrance.r) ** 2 - cy ** 2
    if radius <= entrance.b or reach <= 0.0:
        raise ValueError(f"a body of radius {radius:.3g} µm fits the narrow half-width {entrance.b:g} µm: "
                         "nothing blocks it")
    start = cx - math.sqrt(reach)
    b = entrance.b
    # Both semicircles of radius b and the narrow walls between: area = πb² + 2b (x_f − r).
    end = cx + (area - math.pi * b * b) / (2.0 * b)
    return start, cx, end


def path(entrance: Entrance, area: float, rest_length: float, gamma: float, k: float,
         samples: int = PATH_SAMPLES) -> list[Shape]:
    """The shapes along the way in, ``samples`` entering and ``samples`` advancing."""
    start, middle, end = path_limits(entrance, area)
    entering = np.linspace(start, middle, samples)
    advancing = np.linspace(middle, end, samples + 1)[1:-1]
    return [shape(entrance, float(x), area, rest_length, gamma, k) for x in (*entering, *advancing)]


def blocking_pressure(entrance: Entrance, area: float, rest_length: float, gamma: float, k: float,
                      samples: int = PATH_SAMPLES) -> Shape:
    """The largest holding pressure along the way in, and its shape: :math:`\\Delta P_c`.

    Parameters
    ----------
    entrance : Entrance
        The geometry (and film).
    area : float
        The body's area (µm²), which the flow conserves.
    rest_length : float
        The membrane's rest length :math:`L_0` (µm).
    gamma, k : float
        Eq. 59's resting tension and stiffness (pN/µm).
    samples : int
        The path's samples per phase before the refinement.
    """
    shapes = path(entrance, area, rest_length, gamma, k, samples)
    best = int(np.argmax([s.pressure for s in shapes]))
    lo = shapes[max(best - 1, 0)].position
    hi = shapes[min(best + 1, len(shapes) - 1)].position
    if hi <= lo:
        return shapes[best]
    found = minimize_scalar(lambda x: -shape(entrance, x, area, rest_length, gamma, k).pressure,
                            bounds=(lo, hi), method="bounded", options={"xatol": 1e-10})
    refined = shape(entrance, float(found.x), area, rest_length, gamma, k)
    return refined if refined.pressure >= shapes[best].pressure else shapes[best]


@dataclass(frozen=True)
class Menisci:
    """The Laplace balance a run's held membrane carries: circles fitted to its free front and rear
    nodes, and the mean tension of each meniscus's segments (µm, pN/µm).

    A frictionless wall leaves one tension on the whole membrane, and a held body then carries
    :attr:`single_tension_pressure` = :math:`T(1/R_f - 1/R_r)` of the drive.  A contact with a
    tangential force changes the tension across it, and the menisci carry :attr:`pressure` =
    :math:`T_f/R_f - T_r/R_r`; whatever the drive exceeds that by, the network holds.
    """

    front_radius: float
    rear_radius: float
    front_tension: float
    rear_tension: float

    @property
    def pressure(self) -> float:
        return self.front_tension / self.front_radius - self.rear_tension / self.rear_radius

    @property
    def single_tension_pressure(self) -> float:
        tension = 0.5 * (self.front_tension + self.rear_tension)
        return tension * (1.0 / self.front_radius - 1.0 / self.rear_radius)


def _circle_radius(points: np.ndarray) -> float:
    """The least-squares (Kåsa) circle through ``points``: its radius."""
    A = np.column_stack([2.0 * points, np.ones(len(points))])
    (cx, cy, c), *_ = np.linalg.lstsq(A, (points ** 2).sum(axis=1), rcond=None)
    return float(math.sqrt(c + cx * cx + cy * cy))


def fitted_menisci(boundary: np.ndarray, tensions: np.ndarray, touching: np.ndarray, front_from: float,
                   rear_to: float, min_nodes: int = 3) -> Menisci | None:
    """The menisci of a held membrane (:class:`Menisci`), or None where either has too few free nodes.

    Parameters
    ----------
    boundary : ndarray, shape (n, 2)
        The membrane's nodes in order; segment ``j`` joins node ``j`` to ``j + 1``.
    tensions : ndarray, shape (n,)
        Each segment's tension.
    touching : ndarray of bool, shape (n,)
        The nodes the walls push.
    front_from, rear_to : float
        The front meniscus is the free nodes beyond ``front_from`` (the narrow section's start),
        the rear the free nodes before ``rear_to`` (the step's face).
    """
    x = boundary[:, 0]
    free = ~np.asarray(touching, dtype=bool)
    front, rear = free & (x > front_from), free & (x < rear_to)
    if front.sum() < min_nodes or rear.sum() < min_nodes:
        return None
    following = np.roll(np.arange(len(x)), -1)
    front_segments, rear_segments = front & front[following], rear & rear[following]
    if not front_segments.any() or not rear_segments.any():
        return None
    return Menisci(front_radius=_circle_radius(boundary[front]), rear_radius=_circle_radius(boundary[rear]),
                   front_tension=float(np.mean(tensions[front_segments])),
                   rear_tension=float(np.mean(tensions[rear_segments])))
