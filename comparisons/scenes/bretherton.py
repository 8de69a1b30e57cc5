r"""A membrane-only body pushed through a straight planar channel: the film against Bretherton's law.

The cell's speed in the channel's narrow section is set by the film of fluid
between its membrane and the walls (paper, end of Section 4.4).  This scene
isolates that film: a closed membrane (Eqs. 58-59, Table 1's ``γ`` and ``k``,
no network) in a straight channel of half-width ``b`` (the narrow section's,
6.3 µm), longer than the channel is wide, pushed by a pressure drop at a
given speed until its shape is steady.  The right-hand side and the frame that moves with
the body are :mod:`lagrangian.comoving`.

The continuum reference
-----------------------
For a long bubble at small capillary number :math:`Ca = \mu U/\gamma`,
Bretherton (J. Fluid Mech. 10, 1961) found the film thickness
:math:`h/b = 0.643\,(3Ca)^{2/3}` behind a front meniscus of curvature
``1/b``; the planar channel has the same constant (Park & Homsy, J. Fluid
Mech. 139, 1984: the transition region is locally two-dimensional in both).
That constant is for a stress-free interface.  The membrane here has
Table 1's stiffness ``k``: at the steady state it translates rigidly
(:mod:`lagrangian.comoving`), so the interface moves with the body, the film
is sheared between a wall at rest and an interface at ``U``, and the same
analysis gives a film :math:`2^{2/3}` times thicker (the immobile interface
of Ratulowski & Chang, J. Fluid Mech. 210, 1990), whatever the viscosity
ratio, since the inside fluid moves rigidly with it.  Ca's first correction
comes from the meniscus: its radius is ``b - h``, not ``b``, so

.. math:: \frac{h}{b - h} = X, \qquad \frac hb = \frac{X}{1 + X}, \qquad
          X = 2^{2/3}\,0.643\,(3Ca)^{2/3}

(:func:`film_law`; the form of Aussillous & Quéré's interpolation, Phys.
Fluids 12, 2000, with its coefficient derived instead of fitted: the pure
law overestimates the film by ``X``, 10-20 % for Ca = 0.01-0.05).  That is
the first correction's coefficient ``Q = 1`` in ``h/b = X/(1 + Q X)``; the
terms the meniscus-radius argument leaves out are of the same order, and
Aussillous & Quéré's fit to Taylor's bubbles in tubes takes ``Q = 2.5``.
Balestra, Zhu & Gallaire (J. Fluid Mech. 837, 2018) find that film of very
viscous drops ``2^{2/3}`` times a bubble's (this interface's condition) and
the fitted coefficient to change with the viscosity ratio; no planar value
for an interface that moves with the body was found, so the report judges
the film against the band between ``Q = 1`` and ``Q = 2.5``
(:mod:`comparisons.studies.bretherton`) and reports the ``Q`` that fits
(:func:`correction_coefficient`).

Which tension.  The membrane translates rigidly, so the films' shear
``μU/h`` on its two flat sides is carried by its tension, which grows from the
rear to the front by about ``2 μU L_flat/h`` (Eq. 58 along the membrane; it
is what balances the films' drag with the difference of the caps' Laplace
pressures).  The film is drawn out of the front meniscus (Bretherton's front
region; the rear one only closes it), so the law holds with the front's own
tension, :math:`Ca_f = \mu U/T_{front}`, ``T_front`` the tension at the
membrane's frontmost node: ``film_law`` at ``μU/γ`` makes the film of a
longer body thinner than the law (0.89 and 0.82 of it for bodies 2 and 3
widths long at Ca = 0.02, ε = h_law/4, where ``T_front`` is 1.14 and 1.31
γ), and at ``Ca_f`` the same runs give 0.964 and 0.963 (`pvcell run
bretherton --set length_ratio=L`).  A stress-free interface carries no shear,
and there the two are one.

Mass balance.  In the body's frame the wall moves at ``-U`` and the
membrane is at rest; where the film is flat its pressure gradient vanishes
and its flow is Couette, ``-U h/2`` per film.  The flux far ahead is
``2b(Ū - U)`` with ``Ū`` the mean flow speed, so

.. math:: \frac{U - \bar U}{U} = \frac{h}{2b}

(``h/b`` for a stress-free interface, whose film moves as a plug).  Two
things the discretisation adds, both measured in the report.  The force
layers' blobs smooth the film's Couette profile over ``ε``: the fluid just
inside the membrane outruns it by a few per cent of ``U`` and the fluid at the
wall slips, so the nodes stand a fixed fraction of ``ε`` further from the wall
than the surfaces the flow sees, and the films' flux over ``U h/2``
(``film_flux_ratio``) tends to 1 only as ``ε`` does, at first order.  The
gap and the film the flux defines, ``2b(U - Ū)/U``, converge to one limit
from either side of it: at Ca = 0.02 the gap at first order and the flux's
film within about half a per cent from ``ε = h/2`` on, at Ca = 0.003 the
other way round (`pvcell run bretherton --set capillary_number=0.003 --set
epsilon_ratio=E` with E = 0.5, 0.25, 0.125 shows it), so the report
extrapolates both.  And the regularized walls let a few tenths of a
per cent of the channel's flux through between two sections (``wall_leak``),
a tenth of the film's own ``U h`` at Ca = 0.003: the mass balance is taken
with the flux across the body's own section, which a membrane the fluid
cannot pass conserves.

Results
-------
``extra``: ``capillary_number`` (μU/γ of the measured ``speed``: the driving one to round-off),
``half_width``, ``film_thickness`` (the gap at the body's centroid, the
mean of both walls, µm), ``neck_thickness`` (the smallest gap),
``mass_balance_thickness`` (``2b (U - Ū)/U``), ``section_mean_flow_speed`` and
``section_mass_balance_thickness`` (the same with the flux across the body's
section through its centroid), ``wall_leak`` (that flux over the flux ahead,
less 1), ``speed``,
``mean_flow_speed`` (``Ū``: the flux across the channel one ``b`` ahead of
the body's front over ``2b``, by Gauss-Legendre quadrature of the flow; the
inlet's nominal ``4 b u_max / 3`` is 1 % more, because the coarse walls there
leak, and ``U - Ū`` is a few per cent of ``U``), ``film_flux_ratio`` (the
films' flux at the centroid over the flat Couette film's ``U h/2`` with
``h`` the nodes' gap: 1 for a resolved flat film, above it by ``O(ε/h)``),
``through_flux`` (the flux across the body relative to it: 0 for a membrane
the fluid cannot pass), ``pressure_drop_pa`` (the one
that pushes the steady body at its speed), ``film_law`` (the law above at the measured Ca), ``front_tension`` and
``rear_tension`` (Eq. 59 at the tips, pN/µm), ``front_capillary_number``
(``Ca_f``) and ``front_film_law`` (the law at ``Ca_f``, µm), ``area_drift`` (over every accepted step),
``film_steadiness`` (the film's relative change over the last output
interval), ``repulsion_share`` (the share of membrane nodes within ``δ_w`` of
a wall at the outputs: where Eq. 60 acts); ``series`` of the speed, the
film, the neck and the area against time; ``errors``:
``film_thickness_rel`` against ``front_film_law``.

Discretisations
---------------
``film``
    Resolved: the membrane's blob ``ε = epsilon_ratio × h_law`` (``h_law``
    the law at the driving Ca), its nodes ``membrane_spacing_ratio × ε``
    apart, the walls' points ``ε`` apart (and blobs ``ε``) under the body
    and its menisci, graded to ``wall_spacing_max`` beyond.  The forces are
    spread along the segments (``membrane = segments``, no closure: the
    resolved layer holds the area itself) by quadrature points at most
    ``quadrature_spacing_ratio × ε`` apart, so the layer is continuous
    whatever the nodes' spacing, and the nodes need only follow the shape:
    nodes 2ε apart give the film of nodes ε/2 apart each carrying its force
    (``membrane = nodes``) to 3e-4 at Ca = 0.02 and 0.003, with a quarter of
    the nodes, and BDF's dense Newton matrix a sixty-fourth of the work
    (`pvcell run bretherton --set membrane=nodes --set membrane_spacing_ratio=0.5`).
``channel``
    The cell scene's default: ``ε = 0.4`` µm everywhere, nodes 2.08 µm apart
    (Table 1's cell), walls every 0.4 µm, the forces spread along the
    segments with the normal-velocity closure (``membrane =
    segments+correction``, quadrature points at most ``ε/2`` apart, as the
    cell's): the discretisation whose film the channel's transits rest on.
``printed``
    The same with every force a blob at its node (``membrane=nodes``, the
    paper as printed).

Choices the paper leaves open (it has no such scene): the body is a stadium
of flat length ``2 length_ratio b - 2r`` and caps of radius ``r = b - h_law``
(the film it should form, so that the start is close to the steady state);
the body is driven at the speed ``U = Ca γ/μ`` of ``capillary_number``, the
pressure drop solved for at every evaluation (:mod:`lagrangian.comoving`), so
the capillary number is known before the run and the run ends after the body
has travelled ``travel × b``.  (A fixed pressure drop estimated from
Poiseuille flow and the films' Couette drag left the body 2 to 5 times
slower than its target at Ca = 0.01 to 0.005, and the slower body's thinner
film then under-resolved by an ε chosen for the target.)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from comparisons.frames import MEMBRANE_FIELDS, membrane_frame
from comparisons.params import InputError, param
from comparisons.registry import Frame, RunResult, Scene, register
from lagrangian import membrane, walls
from lagrangian.adaptive import integrate_adaptive
from lagrangian.comoving import ComovingMembrane, film_gaps, stadium, straight_channel
from lagrangian.spreading import AreaRange, make_membrane, points_per_segment, polygon_centroid

#: Bretherton's constant for the film behind a front meniscus (stress-free interface).
BRETHERTON = 0.643
#: An interface that moves with the body thickens the film by this factor (module doc).
IMMOBILE_FACTOR = 2.0 ** (2.0 / 3.0)
#: The narrowest channel (µm): the film at Ca = 1e-3 is then 0.2 nm, a continuum's limit.
MIN_HALF_WIDTH = 0.01
#: The cell scene's discretisation (``discretisation = channel``): blob, node and wall spacing (µm).
CHANNEL_EPSILON, CHANNEL_NODE_SPACING, CHANNEL_WALL_SPACING = 0.4, 2.08, 0.4
#: ... and its membrane strategy, with quadrature points at most this many ε apart.
CHANNEL_MEMBRANE, CHANNEL_SPACING_RATIO = "segments+correction", 0.5


#: Aussillous & Quéré's coefficient of the first correction, fitted to Taylor's bubbles in tubes (module doc).
AUSSILLOUS_QUERE = 2.5


def film_law(capillary_number: float | np.ndarray, corrected: bool = True,
             coefficient: float = 1.0) -> float | np.ndarray:
    """``h/b`` of the film for an interface that moves with the body (module doc): ``X/(1 + Q X)``
    with the first correction of coefficient ``Q`` (1: the meniscus radius ``b - h``), and
    ``X = 2^(2/3) 0.643 (3Ca)^(2/3)`` without it."""
    X = IMMOBILE_FACTOR * BRETHERTON * (3.0 * np.asarray(capillary_number, dtype=float)) ** (2.0 / 3.0)
    return X / (1.0 + coefficient * X) if corrected else X


def correction_coefficient(capillary_number: float | np.ndarray, h_over_b: float | np.ndarray) -> float | np.ndarray:
    """The ``Q`` with which ``film_law(Ca, coefficient=Q)`` passes through the film ``h/b``."""
    X = film_law(capillary_number, corrected=False)
    return (X / np.asarray(h_over_b, dtype=float) - 1.0) / X


@dataclass(frozen=True)
class BrethertonParams:
    """Parameters of the film benchmark (module doc)."""

    half_width: float = param(6.3, unit="µm", doc="channel half-width b (the narrow section's, Table 1)",
                              positive=True)
    length_ratio: float = param(2.0, doc="the body's length over the channel's width 2b", positive=True)
    buffer_ratio: float = param(3.0, doc="channel length beyond the body on each side, over b", positive=True)
    capillary_number: float = param(0.02, doc="Ca = μU/γ of the body's speed U, which the pressure drop is "
                                              "solved for (module doc)", positive=True)
    mu: float = param(0.5, unit="Pa·s", doc="fluid viscosity μ (Table 1)", positive=True)
    gamma: float = param(400.0, unit="pN/µm", doc="membrane resting tension γ (Table 1)", positive=True)
    membrane_stiffness: float = param(1600.0, unit="pN/µm", doc="membrane stiffness k (Table 1; > 0: the "
                                                                "interface moves with the body)", positive=True)
    k_repulsive: float = param(19e3, unit="pN/µm³", doc="wall repulsion stiffness (Eq. 60, Table 1)")
    delta_w: float = param(0.05, unit="µm", doc="wall repulsion range δ_w (Table 1)", positive=True)
    discretisation: str = param("film", doc="film: resolved at the film's scale; channel: the cell scene's "
                                            "default; printed: its membrane=nodes (module doc)",
                                choices=("film", "channel", "printed"))
    epsilon_ratio: float = param(0.25, doc="film: blob size ε over the law's film thickness", positive=True)
    membrane: str = param("segments", doc="film: the membrane's forces spread along its segments, or each at its "
                                          "node (module doc)", choices=("segments", "nodes"))
    membrane_spacing_ratio: float = param(2.0, doc="film: membrane node spacing over ε (at most 1 with "
                                                   "membrane=nodes)", positive=True)
    quadrature_spacing_ratio: float = param(0.5, doc="film, segments: the forces' points at most this many ε "
                                                     "apart along the membrane", positive=True)
    wall_spacing_max: float = param(1.0, unit="µm", doc="film: largest wall spacing away from the body",
                                    positive=True)
    wall_grading: float = param(0.15, doc="film: growth of the wall spacing per µm beyond the body's menisci")
    wall_offset_ratio: float = param(0.3, doc="wall points moved this many ε outside the wall (channel-flow doc)")
    travel: float = param(16.0, doc="run length: the distance the body travels, over b",
                          positive=True)
    mobility_refresh_ratio: float = param(0.5, doc="the Jacobian's mobility is formed again once a node has "
                                                   "moved this many ε (0: at every Jacobian; lagrangian.comoving)")
    n_outputs: int = param(13, doc="samples of the series, both ends included")
    rtol: float = param(1e-4, doc="relative tolerance of BDF's error control", positive=True)
    atol: float = param(1e-5, unit="µm", doc="absolute tolerance on positions", positive=True)

    def validate(self, method: str) -> None:
        if self.n_outputs < 2:
            raise InputError(f"n_outputs = {self.n_outputs} must be at least 2 (the start and the end)")
        if min(self.wall_grading, self.k_repulsive, self.wall_offset_ratio, self.mobility_refresh_ratio) < 0:
            raise InputError("wall_grading, k_repulsive, wall_offset_ratio and mobility_refresh_ratio must be >= 0")
        if self.capillary_number > 0.5:
            raise InputError(f"capillary_number = {self.capillary_number} is not small: the film "
                             "would fill the channel (use at most 0.5)")
        if self.half_width < MIN_HALF_WIDTH:
            raise InputError(f"half_width = {self.half_width} µm is below {MIN_HALF_WIDTH} µm, where a film of "
                             "the law's thickness is thinner than a molecule")
        if self.length_ratio < 1.0:
            raise InputError(f"length_ratio = {self.length_ratio}: the body must be at least as long as the "
                             "channel is wide, for a film to form")
        if self.resolved and self.membrane == "nodes" and self.membrane_spacing_ratio > 1.0:
            raise InputError(f"membrane=nodes with nodes {self.membrane_spacing_ratio:g} ε apart: the fluid passes "
                             "between the blobs (use membrane_spacing_ratio <= 1, or membrane=segments)")

    @property
    def resolved(self) -> bool:
        return self.discretisation == "film"

    @property
    def law_thickness(self) -> float:
        """``h_law``: the law's film at the driving Ca (µm)."""
        return self.half_width * float(film_law(self.capillary_number))

    @property
    def radius(self) -> float:
        return self.half_width - self.law_thickness

    @property
    def flat_length(self) -> float:
        return 2.0 * self.length_ratio * self.half_width - 2.0 * self.radius

    @property
    def epsilon(self) -> float:
        return self.epsilon_ratio * self.law_thickness if self.resolved else CHANNEL_EPSILON

    @property
    def node_spacing(self) -> float:
        return self.membrane_spacing_ratio * self.epsilon if self.resolved else CHANNEL_NODE_SPACING

    @property
    def wall_spacing(self) -> float:
        return self.epsilon if self.resolved else CHANNEL_WALL_SPACING

    @property
    def channel_length(self) -> float:
        return 2.0 * self.length_ratio * self.half_width + 2.0 * self.buffer_ratio * self.half_width

    @property
    def spreading(self) -> tuple[str, float, float] | None:
        """How the forces are spread along the segments: the strategy, the ε and the quadrature
        points' spacing over it (``channel``'s, or ``film`` with ``segments``); ``None`` at the nodes."""
        if self.discretisation == "channel":
            return CHANNEL_MEMBRANE, CHANNEL_EPSILON, CHANNEL_SPACING_RATIO
        if self.resolved and self.membrane == "segments":
            return "segments", self.epsilon, self.quadrature_spacing_ratio
        return None

    @property
    def source_spacing(self) -> float:
        """The largest spacing of the forces' points along the membrane (µm)."""
        if self.spreading is None:
            return self.node_spacing
        _, epsilon, ratio = self.spreading
        return min(self.node_spacing, ratio * epsilon)

    @property
    def predicted_points(self) -> float:
        """The forces' points on the membrane plus wall points, before anything is built
        (:mod:`comparisons.guard`'s figure; the graded walls' far part counted at its finest spacing,
        an upper bound)."""
        perimeter = 2.0 * self.flat_length + 2.0 * math.pi * self.radius
        return perimeter / self.source_spacing + 2.0 * self.channel_length / self.wall_spacing

    @property
    def speed(self) -> float:
        """``U = Ca γ/μ`` (µm/s)."""
        return self.capillary_number * self.gamma / self.mu

    @property
    def t_end(self) -> float:
        return self.travel * self.half_width / self.speed


def build(p: BrethertonParams) -> tuple[ComovingMembrane, np.ndarray]:
    """The model and the start (module doc)."""
    b = p.half_width
    X0 = stadium(p.flat_length, p.radius, p.node_spacing)
    channel = straight_channel(b, p.channel_length, fine_half_length=(p.length_ratio + 1.0) * b,
                               fine_spacing=p.wall_spacing,
                               max_spacing=p.wall_spacing_max if p.resolved else p.wall_spacing,
                               grading=p.wall_grading if p.resolved else 0.0, mu=p.mu, force_epsilon=p.epsilon,
                               offset_ratio=p.wall_offset_ratio)
    lengths = membrane.segment_lengths(X0)
    spreading = None
    if p.spreading is not None:
        name, epsilon, ratio = p.spreading
        spreading = make_membrane(name, np.arange(len(X0)), len(X0), points_per_segment(lengths, epsilon, ratio))
    model = ComovingMembrane(lengths, p.gamma, p.membrane_stiffness, p.k_repulsive, p.delta_w, b, channel,
                             pressure_drop=0.0, speed_target=p.speed,
                             mobility_refresh=p.mobility_refresh_ratio * p.epsilon, spreading=spreading)
    return model, X0


def cross_section_fluxes(model: ComovingMembrane, X: np.ndarray, n: int = 48) -> dict[str, float]:
    """The fluid's flux (µm²/s, lab frame) across the vertical line through the body's centroid, by
    ``n`` Gauss-Legendre points on each interval: in each film (between the membrane and a wall),
    inside the body relative to its speed (a membrane the fluid cannot pass carries none) and the
    three together; and across the whole channel one ``b`` ahead of the front."""
    b = model.half_width
    x = float(polygon_centroid(X)[0])
    top, bottom = film_gaps(X, b, x)
    speed = model.speed(X, model.lab_velocity(X))
    solution = model.channel.solve(model.pressure_drop, *model.sources_and_forces(X))
    nodes, weights = np.polynomial.legendre.leggauss(n)

    def flux(y0: float, y1: float, at: float = x) -> float:
        y = 0.5 * (y0 + y1) + 0.5 * (y1 - y0) * nodes
        u = model.channel.velocity(solution, np.column_stack([np.full(n, at), y]))[:, 0]
        return float(0.5 * (y1 - y0) * weights @ u)

    films = flux(b - top, b), flux(-b, -b + bottom)
    inside = flux(-b + bottom, b - top)
    return {"film_flux_top": films[0], "film_flux_bottom": films[1],
            "through_flux": inside - speed * (2.0 * b - top - bottom), "body_flux": sum(films) + inside,
            "ahead_flux": flux(-b, b, at=float(X[:, 0].max()) + b)}


def steady_summary(p: BrethertonParams, model: ComovingMembrane, series: dict[str, np.ndarray],
                   X: np.ndarray, drift: float) -> dict:
    """The contract's fields (module doc) from the run's ``series``, its last state ``X`` and ``drift``, the
    area's largest ``|A/A0 - 1|`` over every accepted step."""
    b = p.half_width
    U, h = series["speed"][-1], series["film_thickness"][-1]
    tension = membrane.tensions(X, model.reference_lengths, p.gamma, p.membrane_stiffness)
    # The tips' tension: the mean of the two segments at the node furthest along x, and furthest back.
    front, rear = int(np.argmax(X[:, 0])), int(np.argmin(X[:, 0]))
    front_tension = float(0.5 * (tension[front] + tension[front - 1]))
    rear_tension = float(0.5 * (tension[rear] + tension[rear - 1]))
    fluxes = cross_section_fluxes(model, X)
    U_bar = fluxes["ahead_flux"] / (2.0 * b)
    U_section = fluxes["body_flux"] / (2.0 * b)
    couette = 0.5 * U * h  # one film's flux when it is flat and the interface moves at U (module doc)
    return {
        "capillary_number": p.mu * U / p.gamma, "half_width": b, "film_thickness": h,
        "neck_thickness": float(series["neck_thickness"][-1]),
        "mass_balance_thickness": 2.0 * b * (U - U_bar) / U,
        "section_mean_flow_speed": U_section, "section_mass_balance_thickness": 2.0 * b * (U - U_section) / U,
        "wall_leak": (fluxes["body_flux"] - fluxes["ahead_flux"]) / fluxes["ahead_flux"],
        "speed": U, "mean_flow_speed": U_bar, "film_law": b * float(film_law(p.mu * U / p.gamma)),
        "front_tension": front_tension, "rear_tension": rear_tension,
        "front_capillary_number": p.mu * U / front_tension,
        "front_film_law": b * float(film_law(p.mu * U / front_tension)),
        "film_steadiness": abs(h / series["film_thickness"][-2] - 1.0),
        "area_drift": drift,
        "film_flux_ratio": 0.5 * (fluxes["film_flux_top"] + fluxes["film_flux_bottom"]) / couette,
        "through_flux": fluxes["through_flux"], "ahead_flux": fluxes["ahead_flux"], "body_flux": fluxes["body_flux"],
        "epsilon_um": p.epsilon, "n_membrane_nodes": len(X), "n_wall_points": model.channel.n_wall,
        "pressure_drop_pa": model.pressure_drop, "n_rhs": model.n_evaluations, "n_mobilities": model.n_mobilities,
    }


def run_lagrangian(p: BrethertonParams, *, frames: bool = False, progress=None) -> RunResult:
    """The body driven to its steady state in its own frame (module doc)."""
    model, X0 = build(p)
    b = p.half_width
    rows: dict[str, list[float]] = {k: [] for k in ("t", "speed", "film_thickness", "neck_thickness", "area")}
    out_frames: list[Frame] = []
    near_wall = [0, 0]
    last: list[np.ndarray] = []
    areas = AreaRange(np.arange(len(X0)), np.reshape(X0, (-1, 2)))

    def record(t: float, y: np.ndarray) -> None:
        X = np.array(np.reshape(y, (-1, 2)))
        u = model.lab_velocity(X)
        top, bottom = film_gaps(X, b)
        distance, direction = model.wall_distance(X)
        rows["t"].append(t)
        rows["speed"].append(model.speed(X, u))
        rows["film_thickness"].append(0.5 * (top + bottom))
        rows["neck_thickness"].append(float(distance.min()))
        rows["area"].append(model.area(X))
        last[:] = [X]
        near_wall[0] += int(np.count_nonzero(distance < p.delta_w))
        near_wall[1] += len(X)
        if frames:
            lengths = model.reference_lengths
            out_frames.append(membrane_frame(
                t, X, u, membrane.tensions(X, lengths, p.gamma, p.membrane_stiffness),
                walls.repulsion_forces(distance, direction, membrane.node_lengths(lengths), p.k_repulsive,
                                       p.delta_w)))
        if progress is not None:
            progress(t)

    def check(t: float, y: np.ndarray) -> None:
        X = np.reshape(y, (-1, 2))
        distance, _ = model.wall_distance(X)
        walls.check_inside(t, X, distance > 0.0, nodes=np.arange(len(X)), distance=distance,
                           likely_cause=walls.DEFAULT_CAUSE)
        areas(X)  # every accepted step, not only the samples

    start = time.perf_counter()
    stats = integrate_adaptive(model, X0, np.linspace(0.0, p.t_end, p.n_outputs), scheme="bdf", rtol=p.rtol,
                               atol=p.atol, dt_min=1e-12 * p.t_end, jacobian=model.jacobian, on_output=record,
                               check=check)
    wall_s = time.perf_counter() - start
    series = {k: np.array(v) for k, v in rows.items()}
    extra = steady_summary(p, model, series, last[0], drift=areas.drift)
    extra.update(repulsion_share=near_wall[0] / near_wall[1], integration_wall_s=wall_s)
    half_length = 0.5 * p.channel_length
    walls_drawn = np.array([[[-half_length, -b], [half_length, -b]], [[half_length, b], [-half_length, b]]])
    return RunResult(series=series, errors={"film_thickness_rel": abs(extra["film_thickness"]
                                                                       / extra["front_film_law"] - 1.0)},
                     n_steps=stats.n_accepted, size={"n_nodes": len(X0)},
                     companion_frames={"membrane": out_frames} if frames else {}, extra=extra,
                     polylines={"walls": walls_drawn} if frames else {})


SCENE = register(
    Scene(
        name="bretherton",
        summary=("a membrane-only body pushed through a straight channel to its steady state: the film between "
                 "it and the walls against Bretherton's law for an interface that moves with the body"),
        params=BrethertonParams,
        methods={"lagrangian": run_lagrangian},
        vtk={"lagrangian": {"membrane": MEMBRANE_FIELDS, "walls": ()}},
    )
)
