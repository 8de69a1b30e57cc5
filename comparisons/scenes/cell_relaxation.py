r"""A cell relaxing from a small shape mode in unbounded Stokes fluid (the whole cell model, Sections 2 and 4.1).

The paper's cell (Table 1, ``R0 = 8`` µm) alone in the plane: no channel, no
walls, no pressure drop.  At ``t = 0`` the membrane and the network are
displaced by the smooth map

.. math:: \mathbf X = \mathbf x + aR_0\,\nabla\Big(\frac{R_0}{n}\,\Re\big((x + iy)/R_0\big)^n\Big)
          = \mathbf x + aR_0\,(r/R_0)^{n-1}(\cos n\theta\,\mathbf e_r - \sin n\theta\,\mathbf e_\theta),

so that the membrane is :math:`r = R_0(1 + a\cos n\theta) + O(a^2)`, while
the network's reference ``s`` (Eq. 35) and the membrane's reference lengths
(Eq. 59) stay at the circle.  The cell relaxes back to the circle.  The map
is the gradient of a harmonic function: it keeps every area (to first
order) and the linearised network stress ``2G∇∇φ`` is divergence-free, so
the network starts in force balance inside and moves with the fluid.  (The
radial map :math:`\mathbf x(1 + a(r/R_0)^n\cos n\theta)`, exact on the
membrane, compresses the network inside; its force then drives a drainage
flow that must vanish at the membrane, a layer of width
:math:`\sqrt{(K+G)t/\xi}` (0.17 µm at 5 ms) that neither method resolves:
the FEM's amplitude at t = 0.1 s moved by 1.4e-7 and 2.7e-7 between meshes
2, 1.4 and 1 µm, away from convergence.)

Result: ``series.t`` (s) and ``series.amplitude``, the mode-``n`` Fourier
coefficient of the membrane's radius over ``R0``,

.. math:: a(t) = \frac1\pi\oint \frac{r(\theta, t)}{R_0}\cos n\theta\,d\theta,

and ``decay_rate_s``, the least-squares slope of :math:`-\ln a(t)` over the
samples before ``a`` falls below ``e^-2 a(0)`` (1/s; a single exponential
in the membrane-only limit, the dominant mode otherwise).

Methods
-------
``lagrangian``
    :class:`lagrangian.cell.CellModel`, the right-hand side of the channel
    scene (Eqs. 56-63 with Eq. 35), with
    :class:`lagrangian.free_space.FreeSpaceStokeslets` in place of the
    channel and no wall repulsion (``k_repulsive = 0``).  The membrane
    polygon's area and centroid drift are reported (both are conserved by the
    continuum: the flow is divergence-free and the forces sum to zero).
``fem``
    The problem linearised about the circular rest state on scikit-fem
    (:mod:`pvfem.cell`): Taylor-Hood fluid in a large disk, P2 network
    velocity and Maxwell network inside, membrane as the linearised
    Eqs. 58-59 traction on the circle.  Law ``standard`` only: the paper's
    Eq. 9 has the prestress ``P(I) = -G I`` at rest, whose linearisation
    (a second, geometric term on the membrane and in the bulk) is not derived
    here.

Exact membrane-only rate
------------------------
With negligible moduli and ``membrane_stiffness = 0`` the network exerts no
force and the membrane is an interface of constant tension ``γ`` between two
fluids of the same viscosity ``μ`` (the cytosol and the outside fluid are one
Stokes fluid, Eq. 56).  On :math:`r = R + \zeta(\theta)`,
:math:`\zeta = aR\cos n\theta`, the curvature is :math:`\kappa = 1/R +
(n^2-1)\zeta/R^2 + O(a^2)` and the membrane's force on the fluid,
:math:`\partial_s(\gamma\hat\tau) = -\gamma\kappa\hat n` (Eq. 58 with
``T = γ``), is the uniform :math:`-(\gamma/R)\hat n`, which only raises the
inside pressure by ``γ/R`` and drives no flow, plus

.. math:: \mathbf f = F\cos n\theta\,\mathbf e_r, \qquad F = -\frac{\gamma (n^2-1)\,a}{R}.

A line force on a circle in one unbounded fluid drives the flow of the
single-layer potential.  With stream functions
:math:`\psi = (A r^n + B r^{n+2})\sin n\theta` inside and
:math:`(C r^{-n} + D r^{2-n})\sin n\theta` outside (regular at 0 and
decaying at infinity for ``n >= 2``), continuity of both velocity
components and of the shear stress at ``r = R`` and the normal-stress jump
:math:`\sigma_{rr}^{out} - \sigma_{rr}^{in} = -F\cos n\theta` give four
linear equations for ``A, B, C, D`` (:func:`stream_function_coefficients`,
checked in the tests against the singular Stokeslet's line integral), whose
solution has the radial velocity at the circle

.. math:: u_r(R, \theta) = \frac{n}{4(n^2-1)}\,\frac{F R}{\mu}\cos n\theta .

With :math:`\partial_t\zeta = u_r`, :math:`R\,\dot a = -\gamma n a/(4\mu)`:

.. math:: a(t) = a(0)\,e^{-\sigma_n t}, \qquad \sigma_n = \frac{n\,\gamma}{4\mu R}

(:func:`membrane_only_rate`; 50 /s for ``n = 2`` with Table 1's ``γ``, ``μ``, ``R0``).

The particle method's error in that limit is that of the discrete
operator: the membrane force differenced on the polygon, its line density
(or, as printed, its blobs at the nodes) and the regularized kernel.
:func:`discrete_membrane_amplitude` gives the amplitude history of exactly
that operator linearised at the rest polygon, so that the run is judged
against its own discretisation (time integration, ``O(a)``) and the
discretisation against the continuum separately.

What the comparison gives (``pvcell report``, section "The cell relaxing in unbounded fluid")
--------------------------------------------------------------------------------------------
The report's section gives the membrane-only rates over four meshes, the
whole Table 1 cell against the FEM with and without relaxation, and the
fitted orders; the section "The closed membrane" sets every membrane
strategy side by side at the paper's 66 nodes.  What bounds the default at
66 nodes is the paper's own second-order difference of Eq. 58: on ``N``
membrane nodes it damps mode ``n`` by ``sinc²(nπ/N)`` (2.7 % and 6.0 % for
``n = 2, 3`` on 22 nodes), which the regularized single layer partly offsets.

Choices
-------
``law = standard``
    The stress-free neo-Hookean (:class:`lagrangian.elasticity.StandardNeoHookean`)
    so that the circle is a rest state the FEM can linearise about;
    ``paper`` is Eq. 9 as printed (:class:`lagrangian.elasticity.CompressibleNeoHookean`),
    lagrangian only.
``membrane = segments+correction`` and ``epsilon_ratio = 0.175``: the channel's cell
    The channel scene's membrane (:mod:`lagrangian.spreading`) with its blob
    size, 0.4 µm, which is 0.175 of the paper's 22-node membrane spacing;
    ``epsilon_ratio`` scales ε with the mesh, so that refining it refines the
    blobs too.  As printed (``membrane=nodes``), every force is a blob at a
    node, and at rest the membrane pulls every node inward with ``γ/R`` per
    unit length (the Laplace pressure).  In the continuum that force drives
    no flow; on the polygon of point forces it does, through the gaps
    between the blobs: the rest polygon's nodes move inward at (22 membrane
    nodes, spacing h = 2.28 µm, Table 1's γ and μ) 23.7, 14.5, 9.4, 2.4,
    0.14 and 0.008 µm/s for ε/h = 0.1, 0.175, 0.25, 0.5, 1 and 1.5.  With the
    channel's ε the printed membrane-only cell loses 13 % of its area in
    0.04 s; with ``ε = h`` (this scene's default before the closed membrane)
    the leak is a hundred times slower and the blobs' O(ε) = O(h) smoothing
    is what remains (a rate 12 % low at 66 nodes).  The line density of
    ``segments`` removes the gaps, and ε no longer has to match the spacing.
``relaxation_time`` in minutes, as in the channel scene (Table 1).
    The default ``inf`` is the poroelastic cell; ``1e-4`` (6 ms) is
    comparable to the whole cell's decay time (about 5 ms at Table 1: the
    network's elasticity, not only the membrane, restores the shape).
``dopri54``, ``rtol = 1e-9``
    The start's displacement is ``a R0 = 8e-3`` µm on positions of 8 µm, so
    the error control must be tight to resolve the amplitude; the explicit
    pair takes 40 steps over the membrane-only run (0.8 s) where ``bdf``
    took 400 (30 s, its Jacobian differenced in groups); ``rtol = 1e-11``
    changes the amplitude by 2e-7 relative.
``relaxation``
    Every strategy of :mod:`lagrangian.relaxation` (:func:`network_rates`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from comparisons import meshing
from comparisons.frames import CELL_FIELDS, MEMBRANE_FIELDS, cell_frames
from comparisons.params import InputError, param
from comparisons.registry import Frame, RunResult, Scene, register
from lagrangian import membrane
from lagrangian.adaptive import ADAPTIVE, integrate_adaptive
from lagrangian.cell import CellModel, boundary_loop
from lagrangian.elasticity import CompressibleNeoHookean, ConstitutiveLaw, ForceKernel, StandardNeoHookean
from lagrangian.free_space import FreeSpaceStokeslets
from lagrangian.rates import NetworkRates
from lagrangian.relaxation import RELAXATION_DOC, RELAXATIONS
from lagrangian.spreading import (MEMBRANE_DOC, MEMBRANES, AreaRange, make_membrane, points_per_segment,
                                 polygon_centroid)

SECONDS_PER_MINUTE = 60.0
LAWS = {"standard": StandardNeoHookean, "paper": CompressibleNeoHookean}
INTEGRATORS = ("bdf", "rkf45", "dopri54", "ros34pw2")
#: The network counts as negligible (the membrane-only limit, whose exact rate
#: is then reported as an error) when its restoring stress on the mode, ~ G a,
#: is below this fraction of the tension's, ~ γ a / R.
NEGLIGIBLE_NETWORK = 1e-6


@dataclass(frozen=True)
class CellRelaxationParams:
    """Parameters of the cell-relaxation scene: Table 1 where the paper gives a value (module doc)."""

    radius: float = param(8.0, unit="µm", doc="resting radius R0 (Table 1)", positive=True)
    mode: int = param(2, doc="shape mode n of the start R0 (1 + a cos nθ); n >= 2", positive=True)
    amplitude: float = param(1e-3, doc="relative amplitude a of the start", positive=True)
    t_end: float = param(0.025, unit="s", doc="simulated time (about five decay times at Table 1)", positive=True)
    n_outputs: int = param(25, doc="output intervals of the amplitude series", positive=True)
    shear_modulus: float = param(142.5, unit="Pa", doc="cytoskeletal shear modulus G (Table 1); >= 0")
    bulk_modulus: float = param(285.0, unit="Pa", doc="cytoskeletal bulk modulus K (Table 1); >= 0")
    gamma: float = param(400.0, unit="pN/µm", doc="membrane resting tension γ (Table 1); >= 0")
    membrane_stiffness: float = param(1600.0, unit="pN/µm", doc="membrane stiffness k (Table 1); >= 0")
    mu: float = param(0.5, unit="Pa·s", doc="fluid viscosity μ, inside and out (Table 1)", positive=True)
    permeability: float = param(0.0067, unit="µm²", doc="cytoplasmic permeability κ; ξ = μ/κ (Table 1)",
                                positive=True)
    relaxation_time: float = param(float("inf"), unit="min", positive=True, finite=False,
                                   doc="λ_T (Table 1: 2-17); inf: poroelastic, no relaxation")
    law: str = param("standard", doc="network law: standard (stress-free rest) or paper (Eq. 9)",
                     choices=tuple(LAWS))
    relaxation: str = param("node", doc=RELAXATION_DOC, choices=tuple(RELAXATIONS))
    mesh_size: float = param(2.3, unit="µm", doc="cell mesh target edge: 66 nodes, the paper's (channel doc)",
                             positive=True)
    epsilon_ratio: float = param(0.175, doc="blob size ε over the membrane's mean rest spacing: 0.175 is the "
                                            "channel's ε = 0.4 µm (scene doc)",
                                 positive=True, methods=("lagrangian",))
    membrane: str = param("segments+correction", doc=MEMBRANE_DOC + " (nodes: the paper as printed)",
                          choices=tuple(MEMBRANES), methods=("lagrangian",))
    membrane_spacing_ratio: float = param(0.5, doc="segments: quadrature points at most this many ε apart "
                                                   "(lagrangian.spreading)", positive=True, methods=("lagrangian",))
    integrator: str = param("dopri54", doc="adaptive scheme (lagrangian.adaptive)", choices=INTEGRATORS,
                            methods=("lagrangian",))
    rtol: float = param(1e-9, doc="relative tolerance (the displacement is a·R0 ~ 1e-3 of the positions)",
                        positive=True, methods=("lagrangian",))
    atol: float = param(1e-10, unit="µm", doc="absolute tolerance on positions", positive=True,
                        methods=("lagrangian",))
    fem_mesh_size: float = param(1.4, unit="µm", doc="FEM element size in the cell (pvfem.cell)",
                                 positive=True, methods=("fem",))
    fem_outer_ratio: float = param(256.0, doc="radius of the FEM's no-slip outer disk over R0 (report: its "
                                          "error goes like (R0/R∞)², 2e-5 a0 here)",
                                   positive=True, methods=("fem",))
    fem_dt: float = param(1.25e-4, unit="s", doc="FEM BDF2 time step (time error ~1e-4 a0, pvfem.cell)",
                          positive=True, methods=("fem",))

    @property
    def xi(self) -> float:
        """Drag coefficient ``ξ = μ/κ`` (pN·s/µm⁴)."""
        return self.mu / self.permeability

    @property
    def relaxation_s(self) -> float:
        """``λ_T`` in seconds (``inf`` stays ``inf``)."""
        return self.relaxation_time * SECONDS_PER_MINUTE

    @property
    def membrane_only(self) -> bool:
        """Whether the exact membrane-only rate applies (module doc; :data:`NEGLIGIBLE_NETWORK`)."""
        network = max(self.shear_modulus, self.bulk_modulus) * self.radius
        return self.membrane_stiffness == 0 and self.gamma > 0 and network <= NEGLIGIBLE_NETWORK * self.gamma

    def validate(self, method: str) -> None:
        for name in ("shear_modulus", "bulk_modulus", "gamma", "membrane_stiffness"):
            if not getattr(self, name) >= 0:
                raise InputError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.mode < 2:
            raise InputError(f"mode = {self.mode}: mode 1 is a translation, not a shape mode; use n >= 2")
        if self.amplitude >= 0.5:
            raise InputError(f"amplitude = {self.amplitude} is not small (the start must stay star-shaped)")
        if self.mesh_size > self.radius:
            raise InputError(f"mesh_size = {self.mesh_size} µm is larger than the cell radius {self.radius} µm")
        if method == "fem":
            if self.law != "standard":
                raise InputError("method fem linearises about a stress-free rest state: use law=standard "
                                 "(the paper's Eq. 9 is prestressed at rest, scene doc)")
            if self.fem_mesh_size > self.radius / 2:
                raise InputError(f"fem_mesh_size = {self.fem_mesh_size} µm is larger than R0/2")
            if self.fem_outer_ratio <= 1.5:
                raise InputError(f"fem_outer_ratio = {self.fem_outer_ratio} must exceed 1.5")
            if self.fem_dt > self.t_end / self.n_outputs:
                raise InputError(f"fem_dt = {self.fem_dt} s is longer than an output interval "
                                 f"{self.t_end / self.n_outputs} s")


# ---------------------------------------------------------------------------
# The exact membrane-only rate and its derivation (module doc)


def membrane_only_rate(n: int, gamma: float, mu: float, radius: float) -> float:
    """``σ_n = n γ / (4 μ R)`` (1/s): the exact decay rate of mode ``n`` (module doc)."""
    return n * gamma / (4.0 * mu * radius)


def stream_function_coefficients(n: int, radius: float, mu: float, force: float) -> np.ndarray:
    r"""``(A, B, C, D)`` of the module doc's stream functions for the line force ``F cos nθ e_r``.

    The four interface conditions at ``r = R`` as a linear system, from
    :math:`u_r = \psi_\theta/r`, :math:`u_\theta = -\psi_r`,
    :math:`\sigma_{r\theta} = \mu(r\partial_r(u_\theta/r) + \partial_\theta u_r/r)`
    and :math:`\sigma_{rr} = -p + 2\mu\partial_r u_r`, the pressure of each
    :math:`r^m\sin n\theta` term from the θ-momentum equation
    (:math:`r^{n}`: none; :math:`r^{n+2}`: :math:`4\mu(n+1) r^n\cos n\theta`;
    :math:`r^{-n}`: none; :math:`r^{2-n}`: :math:`4\mu(n-1) r^{-n}\cos n\theta`).
    Solved numerically so that the tests can hold the closed form
    :func:`membrane_only_rate` to it.
    """
    R = radius

    def rows(m: float, pressure: float) -> tuple[float, float, float, float]:
        # For psi = r^m sin(n th): u_r, u_th, s_rth, s_rr at r = R, divided by cos/sin(n th).
        ur = n * R ** (m - 1)
        ut = -m * R ** (m - 1)
        srt = mu * (-(m - 2) * m * R ** (m - 2) - n * n * R ** (m - 2))
        srr = -pressure * R ** (m - 2) + 2 * mu * n * (m - 1) * R ** (m - 2)
        return ur, ut, srt, srr

    inside = [rows(n, 0.0), rows(n + 2, 4 * mu * (n + 1))]
    outside = [rows(-n, 0.0), rows(2 - n, 4 * mu * (n - 1))]
    matrix = np.zeros((4, 4))
    for k in range(4):  # u_r, u_th, s_rth continuous; s_rr jumps by -F
        matrix[k, :2] = [inside[0][k], inside[1][k]]
        matrix[k, 2:] = [-outside[0][k], -outside[1][k]]
    rhs = np.array([0.0, 0.0, 0.0, force])  # s_rr(in) - s_rr(out) = F
    return np.linalg.solve(matrix, rhs)


def radial_velocity_factor(n: int, radius: float = 1.0, mu: float = 1.0) -> float:
    """``u_r(R) μ / (F R)`` from :func:`stream_function_coefficients` (module doc: ``n / (4(n²-1))``)."""
    A, B, _, _ = stream_function_coefficients(n, radius, mu, 1.0)
    return n * (A * radius ** (n - 1) + B * radius ** (n + 1)) * mu / radius


def discrete_membrane_amplitude(points: np.ndarray, n: int, a: float, gamma: float, mu: float, epsilon: float,
                                t: np.ndarray, membrane_name: str = "nodes", quadrature_points: int = 1) -> np.ndarray:
    """The mode-``n`` amplitude of the particle method's membrane-only limit, linearised: ``c^T e^{Jt} δX0``.

    ``points`` is the membrane's rest polygon (counter-clockwise, centred on
    the origin), the reference of its lengths.  ``J`` is the Jacobian of the
    node velocities ``U(X)`` of :func:`lagrangian.membrane.forces` with
    ``k = 0`` through the membrane strategy ``membrane_name`` with
    ``quadrature_points`` per segment (:mod:`lagrangian.spreading`; for
    ``nodes``, ``U = M_ε(X) F(X)`` with the free-space blob mobility) at the
    rest polygon, by central differences: it includes the change of the mobility
    with the nodes, which acts on the rest forces ``-γ/R n`` because their
    discrete flow does not vanish (the leak, module doc).  ``δX0`` is the
    start's displacement of the nodes (:func:`start_map`) and ``c`` the
    linearisation of :func:`mode_amplitude` (the radial displacement, the
    angle's change being second order).  The run's series should match this
    to ``O(a)`` and the integrator's tolerance; its distance from
    :func:`membrane_only_rate` is the discretisation's.
    """
    import scipy.linalg

    points = np.asarray(points, dtype=float)
    lengths = membrane.segment_lengths(points)
    strategy = make_membrane(membrane_name, np.arange(len(points)), len(points), quadrature_points)
    fluid = FreeSpaceStokeslets(epsilon, mu)

    def nodes_velocity(flat: np.ndarray) -> np.ndarray:
        X = flat.reshape(-1, 2)
        F = membrane.forces(X, lengths, gamma, 0.0)
        return strategy.velocity(fluid, 0.0, X, F)[0].ravel()

    flat = points.ravel()
    h = 1e-6 * float(np.mean(lengths))
    jac = np.empty((flat.size, flat.size))
    for j in range(flat.size):
        step = np.zeros(flat.size)
        step[j] = h
        jac[:, j] = (nodes_velocity(flat + step) - nodes_velocity(flat - step)) / (2 * h)
    radius = float(np.mean(np.linalg.norm(points, axis=1)))
    displacement = (start_map(points, radius, n, a) - points).ravel()
    theta = np.unwrap(np.arctan2(points[:, 1], points[:, 0]))
    width = 0.5 * (np.roll(theta, -1) - np.roll(theta, 1))
    width[0] = 0.5 * (theta[1] - theta[-1] + 2 * math.pi)
    width[-1] = 0.5 * (theta[0] + 2 * math.pi - theta[-2])
    e_r = points / np.linalg.norm(points, axis=1)[:, None]
    c = (e_r * (np.cos(n * theta) * width / (math.pi * radius))[:, None]).ravel()
    return np.array([c @ (scipy.linalg.expm(jac * ti) @ displacement) for ti in np.asarray(t, dtype=float)])


# ---------------------------------------------------------------------------
# Shared: the start and the amplitude


def start_map(points: np.ndarray, radius: float, n: int, a: float) -> np.ndarray:
    """``x + d0(x)`` with the start displacement of :func:`pvfem.cell.start_displacement` (module doc)."""
    from pvfem.cell import start_displacement

    return points + start_displacement(np.asarray(points, dtype=float).T, radius, n, a).T


def mode_amplitude(boundary: np.ndarray, radius: float, n: int) -> tuple[float, np.ndarray]:
    """The mode-``n`` coefficient of ``r(θ)/R0`` of the closed polygon ``boundary`` about its centroid.

    The trapezoidal rule on the nodes' own angles (exact for a trigonometric
    polynomial of degree below ``N - n`` on equally spaced nodes), applied to
    ``r/R0 - 1`` so that a tangential displacement of the nodes, which the
    flow makes, changes it only at second order.  Returns the coefficient and
    the polygon's area centroid.
    """
    centroid = polygon_centroid(boundary)
    offset = boundary - centroid
    theta = np.unwrap(np.arctan2(offset[:, 1], offset[:, 0]))
    r = np.hypot(offset[:, 0], offset[:, 1])
    width = 0.5 * (np.roll(theta, -1) - np.roll(theta, 1))
    width[0] = 0.5 * (theta[1] - theta[-1] + 2 * math.pi)
    width[-1] = 0.5 * (theta[0] + 2 * math.pi - theta[-2])
    # r/R0 - 1, not r/R0: the rule's sum of cos nθ alone is not zero once the nodes have
    # moved along the membrane, a first-order error in the nodes' tangential displacement.
    return float(np.sum((r / radius - 1.0) * np.cos(n * theta) * width) / math.pi), centroid


#: The decay rate is fitted while the amplitude is above this fraction of its start (e^-2):
#: the dominant mode, before a slow tail or the particle method's residual (scene doc) shows.
FIT_FLOOR = math.exp(-2.0)


def fit_decay_rate(t: np.ndarray, amplitude: np.ndarray) -> float:
    """Least-squares slope of ``-ln a(t)`` (1/s) over the samples before ``a`` first falls below
    ``FIT_FLOOR a(0)``; NaN with fewer than two such samples."""
    t, amplitude = np.asarray(t, dtype=float), np.asarray(amplitude, dtype=float)
    below = np.flatnonzero(amplitude < FIT_FLOOR * amplitude[0])
    stop = below[0] if below.size else len(t)
    if stop < 2:
        return float("nan")
    slope, _ = np.polyfit(t[:stop], np.log(amplitude[:stop]), 1)
    return float(-slope)


def output_times(p: CellRelaxationParams) -> np.ndarray:
    return np.linspace(0.0, p.t_end, p.n_outputs + 1)


def exact_amplitude(p: CellRelaxationParams, t: np.ndarray) -> np.ndarray:
    """``a e^{-σ_n t}``, the membrane-only limit (module doc)."""
    return p.amplitude * np.exp(-membrane_only_rate(p.mode, p.gamma, p.mu, p.radius) * np.asarray(t))


def _exact_errors(p: CellRelaxationParams, t: np.ndarray, amplitude: np.ndarray, rate: float) -> dict:
    if not p.membrane_only:
        return {}
    exact = membrane_only_rate(p.mode, p.gamma, p.mu, p.radius)
    return {"decay_rate_rel": abs(rate - exact) / exact,
            "amplitude_max_rel": float(np.max(np.abs(amplitude - exact_amplitude(p, t))) / p.amplitude)}


# ---------------------------------------------------------------------------
# lagrangian


def network_rates(kernel: ForceKernel, law, p: CellRelaxationParams) -> NetworkRates:
    """The network's rates with the chosen relaxation strategy (:mod:`lagrangian.relaxation`)."""
    return NetworkRates(kernel, law, p.relaxation_s, relaxation=p.relaxation)


@dataclass
class LagrangianSetup:
    model: CellModel
    y0: np.ndarray
    triangles: np.ndarray
    rest: np.ndarray          # the reference (circle) positions
    law: ConstitutiveLaw      # the network's law


def build(p: CellRelaxationParams) -> LagrangianSetup:
    """Mesh the cell, deform it by :func:`start_map` and wire :class:`CellModel` in free space."""
    mesh = meshing.disk(p.radius, p.mesh_size)
    rest = mesh.points
    loop = boundary_loop(rest, mesh.boundary)
    law = LAWS[p.law](p.shear_modulus, p.bulk_modulus)
    lengths = membrane.segment_lengths(rest[loop])
    epsilon = p.epsilon_ratio * float(np.mean(lengths))
    fluid = FreeSpaceStokeslets(epsilon, p.mu)
    model = CellModel(
        membrane=make_membrane(p.membrane, loop, mesh.n_nodes,
                               points_per_segment(lengths, epsilon, p.membrane_spacing_ratio)),
        rates=network_rates(ForceKernel(mesh.triangles, mesh.n_nodes), law, p),
        loop=loop, membrane_lengths=membrane.segment_lengths(rest[loop]), xi=p.xi,
        gamma=p.gamma, k=p.membrane_stiffness, k_repulsive=0.0, delta_w=1.0,
        channel=fluid, pressure_drop=0.0, wall_distance=fluid.wall_distance, contains=fluid.contains,
        likely_cause="time step or tolerance too large for the membrane and network stiffness",
    )
    X0 = start_map(rest, p.radius, p.mode, p.amplitude)
    return LagrangianSetup(model, model.rates.relaxation.pack(X0, model.rates.relaxation.initial(rest)),
                           mesh.triangles, rest, law)


def run_lagrangian(p: CellRelaxationParams, *, frames: bool = False, progress=None) -> RunResult:
    """The particle relaxation (module doc)."""
    setup = build(p)
    model, loop = setup.model, setup.model.loop
    t_out = output_times(p)
    rows: dict[str, list[float]] = {"t": [], "amplitude": [], "area": [], "centroid_drift": []}
    out_frames: list[Frame] = []
    membrane_frames: list[Frame] = []
    relaxation = model.rates.relaxation

    def positions(y: np.ndarray) -> np.ndarray:
        return relaxation.unpack(y)[0]

    areas = AreaRange(loop, positions(setup.y0))

    def record(t: float, y: np.ndarray) -> None:
        X, s = relaxation.unpack(y)
        a, centroid = mode_amplitude(X[loop], p.radius, p.mode)
        rows["t"].append(t)
        rows["amplitude"].append(a)
        rows["area"].append(areas.area(X))
        rows["centroid_drift"].append(float(np.linalg.norm(centroid)))
        if frames:
            network, boundary = cell_frames(t, X, setup.rest, s, model, setup.law, model.evaluate(t, X, s))
            out_frames.append(network)
            membrane_frames.append(boundary)
        if progress is not None:
            progress(t)

    scheme = ADAPTIVE[p.integrator]
    start = time.perf_counter()
    def check(t: float, y: np.ndarray) -> None:
        model.check(t, y)
        areas(positions(y))

    stats = integrate_adaptive(model, setup.y0, t_out, scheme=p.integrator, rtol=p.rtol, atol=p.atol,
                               dt_min=1e-14 * p.t_end, on_output=record, check=check,
                               likely_cause=model.likely_cause,
                               jacobian=model.jacobian if scheme.needs_jacobian else None)
    wall = time.perf_counter() - start
    t, amplitude = np.array(rows["t"]), np.array(rows["amplitude"])
    rate = fit_decay_rate(t, amplitude)
    summary = stats.summary()
    loop_rest = setup.rest[loop]
    extra = {
        "decay_rate_s": rate,
        "exact_membrane_only_rate_s": membrane_only_rate(p.mode, p.gamma, p.mu, p.radius),
        "discrete_membrane_only": discrete_membrane_amplitude(
            loop_rest, p.mode, p.amplitude, p.gamma, p.mu, model.channel.epsilon, t, p.membrane,
            getattr(model.membrane, "q", 1)).tolist(),
        "epsilon_um": model.channel.epsilon,
        "membrane_only": p.membrane_only,
        "area_drift": areas.drift,
        "centroid_drift_max_um": float(np.max(rows["centroid_drift"])),
        "n_membrane_nodes": int(len(loop)),
        "mean_membrane_spacing_um": float(np.mean(membrane.segment_lengths(loop_rest))),
        "n_rhs": summary["n_rhs"], "integration_wall_s": wall,
    }
    return RunResult(
        series={"t": t, "amplitude": amplitude, "area": np.array(rows["area"]),
                "centroid_drift": np.array(rows["centroid_drift"])},
        errors=_exact_errors(p, t, amplitude, rate), n_steps=stats.n_accepted,
        size={"n_nodes": int(len(setup.rest))}, frames=out_frames,
        companion_frames={"membrane": membrane_frames} if frames else {}, extra=extra,
    )


# ---------------------------------------------------------------------------
# fem


def run_fem(p: CellRelaxationParams, *, frames: bool = False, progress=None) -> RunResult:
    """The linearised continuum (:mod:`pvfem.cell`)."""
    from pvfem.cell import CellProblem, solve_cell_relaxation

    t_out = output_times(p)
    problem = CellProblem(radius=p.radius, mode=p.mode, amplitude=p.amplitude, shear_modulus=p.shear_modulus,
                          bulk_modulus=p.bulk_modulus, gamma=p.gamma, k=p.membrane_stiffness, mu=p.mu,
                          xi=p.xi, relaxation_time=p.relaxation_s)
    fields = solve_cell_relaxation(problem, mesh_size=p.fem_mesh_size, outer_radius=p.fem_outer_ratio * p.radius,
                                   t_out=t_out, dt=p.fem_dt)
    if progress is not None:
        progress(p.t_end)
    rate = fit_decay_rate(t_out, fields.amplitude)
    extra = {"decay_rate_s": rate,
             "exact_membrane_only_rate_s": membrane_only_rate(p.mode, p.gamma, p.mu, p.radius),
             "membrane_only": p.membrane_only, "outer_radius_um": p.fem_outer_ratio * p.radius,
             "n_steps": fields.n_steps}
    return RunResult(series={"t": t_out, "amplitude": fields.amplitude}, errors=_exact_errors(
        p, t_out, fields.amplitude, rate), n_steps=fields.n_steps, size={"n_dofs": fields.n_dofs}, extra=extra)


SCENE = register(
    Scene(
        name="cell-relaxation",
        summary=("the cell relaxing from a small shape mode in unbounded fluid: particle method against a "
                 "linearised FEM and the exact membrane-only rate nγ/(4μR)"),
        params=CellRelaxationParams,
        methods={"lagrangian": run_lagrangian, "fem": run_fem},
        vtk={"lagrangian": {"cell-relaxation": CELL_FIELDS, "membrane": MEMBRANE_FIELDS}, "fem": {}},
    )
)
