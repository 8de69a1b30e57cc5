"""The cost guard: refuse a run whose predicted size would hang the machine or exhaust its memory.

Parameters that are valid one by one can be impossible together: ``mesh_size
= 1e-9`` on the unit square asks gmsh for ~10¹⁸ nodes, ``dt = 1e-12`` with
``t_end = 1`` for 10¹² steps, ``wall_spacing = 1e-4`` for a dense Stokeslet
matrix of 535 TiB.  Before any work starts, :func:`check` predicts from the
resolved parameters alone (nothing is meshed or allocated):

* the nodes of every gmsh mesh, from its area and perimeter over the target
  edge length (gmsh's Frontal-Delaunay meshes have about ``1.16 A/h² + 0.75
  P/h`` nodes: 253 predicted for the paper's disk's 255, 3,051 for the
  square's 3,012 at ``h = 0.02``, 61 for the cell's 66); graded FEM meshes
  add the refinement disks around corners and loads;
* the FEM degrees of freedom (P2 vectors: 8 per vertex; Taylor-Hood: 9);
* the bytes of the dense Stokeslet matrix (``(2 n_points + 1)²`` doubles,
  times 3.5 for the kernel's temporaries: 3.2 measured at wall spacings 0.4
  and 0.2), of the FEM (8 kB per DOF: 5 and 6.6 measured) and of the stored
  outputs, against the memory available now (psutil, else ``os.sysconf``);
* the number of fixed time steps and of output times.

A prediction past its limit is an :class:`~comparisons.params.InputError`
naming the parameters, the predicted figure and the limit.  The limits are
:class:`GuardLimits`, set like any parameter (``--set max_nodes=5e6``) and
listed by ``pvcell scenes``; they are not scene parameters, so they are
neither saved with a result nor part of a sweep point's identity.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping

from comparisons.params import InputError, fields, param, resolve


@dataclass(frozen=True)
class GuardLimits:
    """The cost guard's limits (module doc); raise one on purpose with ``--set NAME=VALUE``."""

    max_nodes: int = param(1_000_000, positive=True,
                           doc="most nodes of any mesh, particle or FEM (predicted before meshing)")
    max_dofs: int = param(2_000_000, positive=True, doc="most FEM degrees of freedom")
    max_steps: int = param(10_000_000, positive=True, doc="most time steps of a fixed-step scheme")
    max_outputs: int = param(100_000, positive=True, doc="most output times (samples and VTK frames)")
    max_memory_fraction: float = param(0.5, positive=True,
                                       doc="largest share of the available memory the predicted arrays may take")


LIMITS = tuple(fields(GuardLimits))

#: Bytes per stored node and output time: a VTK frame's fields, or the series alone.
FRAME_BYTES_PER_NODE = 400
SERIES_BYTES_PER_NODE = 16
#: Bytes per FEM degree of freedom (assembly and sparse factorisation).
FEM_BYTES_PER_DOF = 8_000
#: Peak over the dense Stokeslet matrix's own bytes (velocity_matrix's temporaries, the LU).
DENSE_PEAK_FACTOR = 3.5


def split_limits(*layers: Mapping[str, Any]) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Take the guard's limits out of parameter layers: ``(scene layers, limit values)``."""
    scene_layers, limits = [], {}
    for layer in layers:
        scene_layers.append({k: v for k, v in layer.items() if k not in LIMITS})
        limits.update({k: v for k, v in layer.items() if k in LIMITS})
    return scene_layers, limits


def limits_from(values: Mapping[str, Any]) -> GuardLimits:
    """The limits with ``values`` applied (strings as from ``--set``); bad values are InputErrors."""
    return resolve(GuardLimits, "", values)


def available_memory() -> int:
    """Bytes of memory available to a new allocation now."""
    try:
        import psutil

        return int(psutil.virtual_memory().available)
    except (ImportError, OSError):
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def _safe(compute: Callable[[], float]) -> float:
    """``compute()``, with an overflow or a division by zero taken as infinitely large."""
    try:
        value = float(compute())
    except (OverflowError, ZeroDivisionError):
        return math.inf
    return math.inf if math.isnan(value) else value


def mesh_nodes(extent: float, h: float, area: float, perimeter: float) -> float:
    """Nodes of a gmsh mesh of target edge ``h`` of a domain of area ``area extent²`` and
    perimeter ``perimeter extent`` (module doc); from the ratio ``extent / h``, so that a
    huge domain with a huge mesh size is not taken for a huge mesh."""
    return _safe(lambda: 1.16 * area * (extent / h) ** 2 + 0.75 * perimeter * (extent / h) + 1.0)


def graded_triangles(h_fine: float, h: float, distance: float) -> float:
    """Triangles of a disk of radius ``distance`` whose size grows linearly from ``h_fine`` to ``h``."""
    if h_fine >= h:
        return 0.0
    k = (h - h_fine) / distance
    return _safe(lambda: 2.0 * math.pi / k**2 * (math.log(h / h_fine) + h_fine / h - 1.0) / 0.433)


@dataclass(frozen=True)
class Cost:
    """One predicted figure, the limit it is held to and the parameters that set it."""

    figure: float
    what: str
    limit: str
    names: tuple[str, ...]


def _describe(params: Any, names: Iterable[str]) -> tuple[str, bool]:
    """``a = 1 and b = 2``: those of ``names`` changed from their defaults (else the first);
    and whether there are several."""
    names = list(names)
    defaults = type(params)()
    shown = [n for n in names if getattr(params, n) != getattr(defaults, n)] or names[:1]
    return " and ".join(f"{n} = {getattr(params, n)}" for n in shown), len(shown) > 1


def _gib(n_bytes: float) -> str:
    return f"{n_bytes / 2**30:.3g} GiB"


def _fixed_steps(t_end: float, output_dt: float, dt: float) -> float:
    """Steps of :func:`lagrangian.integrators.integrate`: each output interval split into steps <= dt."""
    intervals = _safe(lambda: math.ceil(t_end / output_dt * (1 - 1e-12)))
    per_interval = _safe(lambda: max(1.0, math.ceil(min(output_dt, t_end) / dt * (1 - 1e-9))))
    return _safe(lambda: max(1.0, intervals) * per_interval)


def _outputs(t_end: float, interval: float) -> float:
    return _safe(lambda: math.floor(t_end / interval) + 2.0)


def _disk_nodes(radius: float, h: float) -> float:
    return mesh_nodes(radius, h, math.pi, 2.0 * math.pi)


def _channel(p) -> dict[str, float]:
    """Area, wall length and inlet-plus-outlet length of the stepped channel (µm², µm)."""
    wide = p.inlet_length + p.outlet_length
    return {
        "area": _safe(lambda: p.height * wide + p.narrow_width * p.narrow_length),
        "walls": _safe(lambda: 2.0 * (wide + p.narrow_length) + 2.0 * abs(p.height - p.narrow_width)),
        "ends": _safe(lambda: 2.0 * p.height),
    }


def _wall_length(p) -> float:
    """Length of the Stokeslet walls: the channel's walls moved ``wall_offset_ratio ε`` outward
    (a large offset pushes the corners far out), or the straight walls' if the geometry is invalid."""
    import numpy as np

    from lagrangian.stokeslets import offset_segments

    try:
        segments = p.geometry.wall_segments()
    except ValueError:  # the validation will say why
        return _channel(p)["walls"]
    with np.errstate(all="ignore"):
        moved = offset_segments(segments, p.wall_offset_ratio * p.epsilon)
        return _safe(lambda: np.linalg.norm(moved[:, 1] - moved[:, 0], axis=1).sum() + len(segments) * p.wall_spacing)


def _stokeslet_bytes(p) -> float:
    """Peak bytes of the dense Stokeslet system: ``(2 n_points + 1)²`` doubles, times the peak factor."""
    n_points = _safe(lambda: (_wall_length(p) + _channel(p)["ends"]) / p.wall_spacing)
    return _safe(lambda: DENSE_PEAK_FACTOR * 8.0 * (2.0 * n_points + 1.0) ** 2)


def _channel_fem_dofs(p, refine_points: float, refine_size: float) -> float:
    """Taylor-Hood DOFs of the graded channel mesh (:func:`pvfem.channel.channel_mesh`)."""
    from comparisons.scenes.channel_flow import FEM_GRADING_DISTANCE as D

    c = _channel(p)
    h = p.fem_mesh_size
    triangles = _safe(lambda: c["area"] / (0.433 * h * h) + 3.0 * graded_triangles(p.fem_corner_size, h, D)
                      + refine_points * graded_triangles(refine_size, h, D))
    return _safe(lambda: 4.5 * triangles)


def _stored(n_out: float, nodes: float, frames: bool) -> float:
    per_node = FRAME_BYTES_PER_NODE if frames else SERIES_BYTES_PER_NODE
    return _safe(lambda: n_out * nodes * per_node)


def _shear(p, method: str, frames: bool) -> list[Cost]:
    nodes = mesh_nodes(p.length, p.mesh_size, 1.0, 4.0)
    n_out = _outputs(p.t_end, p.output_dt)
    geometry = ("mesh_size", "length")
    costs = [Cost(nodes, "mesh nodes", "max_nodes", geometry),
             Cost(n_out, "output times", "max_outputs", ("output_dt", "t_end"))]
    if method == "lagrangian":
        costs.append(Cost(_fixed_steps(p.t_end, p.output_dt, p.dt), "time steps", "max_steps",
                          ("dt", "t_end", "output_dt")))
        costs.append(Cost(_stored(n_out, nodes, frames), "bytes of stored outputs", "max_memory_fraction",
                          ("output_dt", "mesh_size", "t_end", "length")))
    else:
        costs.append(Cost(_safe(lambda: 8.0 * nodes), "degrees of freedom", "max_dofs", geometry))
        # DOP853 is explicit: on the relaxation's ds/dt = -(s - .)/λ its stability interval, about
        # [-6, 0] in h/λ, caps its step at 6 λ whatever its tolerance (a λ of 1e-300 hung the CLI's fuzz
        # test in solve_ivp).
        costs.append(Cost(_safe(lambda: 0.0 if math.isinf(p.relaxation_time)
                                else math.ceil(p.t_end / (6.0 * p.relaxation_time))),
                          "time steps (DOP853's stability bound, 6 relaxation times)", "max_steps",
                          ("relaxation_time", "t_end")))
        # DOP853 keeps 4 stresses at 6 quadrature points per triangle (~2 per node) at every output.
        costs.append(Cost(_safe(lambda: 3 * 8.0 * 48.0 * nodes * n_out), "bytes of stored stress states",
                          "max_memory_fraction", ("output_dt", "mesh_size", "t_end", "length")))
    return costs


def _expansion(p, method: str, frames: bool) -> list[Cost]:
    n_out = _outputs(p.t_end, p.output_dt)
    costs = [Cost(n_out, "output times", "max_outputs", ("output_dt", "t_end"))]
    if method == "lagrangian":
        nodes = _disk_nodes(p.radius, p.mesh_size)
        costs += [
            Cost(nodes, "mesh nodes", "max_nodes", ("mesh_size", "radius")),
            Cost(_fixed_steps(p.t_end, p.output_dt, p.dt), "time steps", "max_steps",
                 ("dt", "t_end", "output_dt")),
            Cost(_stored(n_out, nodes, frames), "bytes of stored outputs", "max_memory_fraction",
                 ("output_dt", "mesh_size", "t_end", "radius")),
        ]
    else:
        vertices = _disk_nodes(p.radius, p.fem_mesh_size)
        dofs = _safe(lambda: (17.0 if p.model == "coupled" else 8.0) * vertices)
        steps = _safe(lambda: math.ceil(p.t_end / p.fem_dt * (1 - 1e-9)))
        costs += [
            Cost(vertices, "mesh nodes", "max_nodes", ("fem_mesh_size", "radius")),
            Cost(dofs, "degrees of freedom", "max_dofs", ("fem_mesh_size", "radius", "model")),
            Cost(steps, "time steps", "max_steps", ("fem_dt", "t_end")),
            Cost(_safe(lambda: FEM_BYTES_PER_DOF * dofs + 8.0 * 4.0 * dofs * n_out), "bytes (FEM and outputs)",
                 "max_memory_fraction", ("fem_mesh_size", "output_dt", "radius")),
        ]
    return costs


def _channel_flow(p, method: str, frames: bool) -> list[Cost]:
    n_load = p.ring_points if p.load == "ring" else 0
    # The ring is built by the validation itself (its points must lie inside the channel).
    ring = Cost(float(n_load), "ring forces", "max_nodes", ("ring_points",))
    if method == "lagrangian":
        return [ring, Cost(_stokeslet_bytes(p), "bytes for the dense Stokeslet system", "max_memory_fraction",
                           ("wall_spacing", "wall_offset_ratio", "height", "inlet_length", "outlet_length",
                            "narrow_length"))]
    dofs = _channel_fem_dofs(p, n_load, max(p.fem_corner_size, p.epsilon))
    names = ("fem_mesh_size", "fem_corner_size", "ring_points")
    return [ring, Cost(_safe(lambda: dofs / 9.0), "mesh nodes", "max_nodes", names),
            Cost(dofs, "degrees of freedom", "max_dofs", names),
            Cost(_safe(lambda: FEM_BYTES_PER_DOF * dofs), "bytes for the FEM", "max_memory_fraction", names)]


def _cell_channel(p, method: str, frames: bool) -> list[Cost]:
    nodes = _disk_nodes(p.radius, p.mesh_size)
    n_out = _outputs(p.t_end, p.output_interval)
    costs = [
        Cost(nodes, "cell mesh nodes", "max_nodes", ("mesh_size", "radius")),
        Cost(n_out, "output times", "max_outputs", ("output_interval", "t_end")),
        Cost(_safe(lambda: _stokeslet_bytes(p) + _stored(n_out, nodes, frames)),
             "bytes for the dense Stokeslet system and the outputs", "max_memory_fraction",
             ("wall_spacing", "wall_offset_ratio", "height", "inlet_length", "outlet_length", "narrow_length",
              "output_interval")),
    ]
    if method == "fem":
        dofs = _channel_fem_dofs(p, nodes, max(p.fem_corner_size, 0.5 * p.cell_epsilon))
        costs.append(Cost(dofs, "degrees of freedom", "max_dofs", ("fem_mesh_size", "fem_corner_size",
                                                                    "mesh_size")))
    return costs


def _cell_relaxation(p, method: str, frames: bool) -> list[Cost]:
    n_out = _safe(lambda: float(p.n_outputs) + 1.0)
    costs = [Cost(n_out, "output times", "max_outputs", ("n_outputs",))]
    if method == "lagrangian":
        nodes = _disk_nodes(p.radius, p.mesh_size)
        # A segments membrane puts about spacing / (membrane_spacing_ratio ε) = 1 / (membrane_spacing_ratio
        # epsilon_ratio) sources on each of its ~2πR/h segments (lagrangian.spreading.points_per_segment).
        sources = _safe(lambda: 2.0 * math.pi * p.radius / p.mesh_size
                        * (1.0 / (p.membrane_spacing_ratio * p.epsilon_ratio) if p.membrane.startswith("segments")
                           else 1.0))
        costs += [Cost(nodes, "cell mesh nodes", "max_nodes", ("mesh_size", "radius")),
                  Cost(sources, "membrane sources", "max_nodes", ("epsilon_ratio", "membrane_spacing_ratio",
                                                                  "mesh_size", "radius")),
                  # The free-space mobility is dense over the nodes (lagrangian.free_space).
                  Cost(_safe(lambda: DENSE_PEAK_FACTOR * 8.0 * (2.0 * nodes) ** 2 + _stored(n_out, nodes, frames)),
                       "bytes for the dense mobility and the outputs", "max_memory_fraction",
                       ("mesh_size", "radius", "n_outputs"))]
        return costs
    # pvfem.cell: size h in the cell, h r / R outside to the outer disk; triangles per area
    # 1 / (0.433 h_local^2), so the annulus adds 2 pi (R/h)^2 ln(R_inf / R) / 0.433 triangles.
    inside = _disk_nodes(p.radius, p.fem_mesh_size)
    outside = _safe(lambda: math.pi * (p.radius / p.fem_mesh_size) ** 2 * math.log(max(p.fem_outer_ratio, 1.0))
                    / 0.433)
    # Taylor-Hood fluid (~9 unknowns per vertex) everywhere, the P2 network (~8) inside.
    dofs = _safe(lambda: 9.0 * (inside + outside) + 8.0 * inside)
    names = ("fem_mesh_size", "fem_outer_ratio", "radius")
    costs += [Cost(_safe(lambda: inside + outside), "mesh nodes", "max_nodes", names),
              Cost(dofs, "degrees of freedom", "max_dofs", names),
              Cost(_safe(lambda: math.ceil(p.t_end / p.fem_dt * (1 - 1e-9))), "time steps", "max_steps",
                   ("fem_dt", "t_end")),
              Cost(_safe(lambda: FEM_BYTES_PER_DOF * dofs), "bytes for the FEM", "max_memory_fraction", names)]
    return costs


def _bretherton(p, method: str, frames: bool) -> list[Cost]:
    n_out = _safe(lambda: float(p.n_outputs))
    points = _safe(lambda: p.predicted_points)
    names = ("epsilon_ratio", "membrane_spacing_ratio", "quadrature_spacing_ratio", "capillary_number",
             "length_ratio", "buffer_ratio")
    # Dense: the channel's system (two unknowns a point), the sources' mobility and BDF's Newton matrix.
    return [Cost(n_out, "output times", "max_outputs", ("n_outputs",)),
            Cost(points, "membrane sources and wall points", "max_nodes", names),
            Cost(_safe(lambda: DENSE_PEAK_FACTOR * 8.0 * (2.0 * points) ** 2 + _stored(n_out, points, frames)),
                 "bytes for the dense channel, the mobility and the outputs", "max_memory_fraction", names)]


#: The predictions of each scene, by name; a scene without an entry is not guarded.
PREDICTIONS: dict[str, Callable[[Any, str, bool], list[Cost]]] = {
    "shear": _shear,
    "expansion": _expansion,
    "channel-flow": _channel_flow,
    "channel": _cell_channel,
    "cell-relaxation": _cell_relaxation,
    "bretherton": _bretherton,
}


def check(scene: str, method: str, params: Any, limits: GuardLimits | None = None, *,
          frames: bool = True, memory: int | None = None) -> None:
    """Raise :class:`InputError` if any prediction for ``params`` exceeds its limit (module doc).

    ``params`` need not be validated yet (the guard runs first, so that
    validation itself never builds anything huge); ``frames`` says whether
    the VTK frames are kept; ``memory`` overrides the available bytes (tests).
    """
    predict = PREDICTIONS.get(scene)
    if predict is None:
        return
    limits = limits or GuardLimits()
    for cost in predict(params, method, frames):
        if cost.limit == "max_memory_fraction":
            available = available_memory() if memory is None else memory
            bound = limits.max_memory_fraction * available
            if not cost.figure <= bound:
                named, several = _describe(params, cost.names)
                raise InputError(
                    f"{named} need{'' if several else 's'} about {_gib(cost.figure)} ({cost.what}); the limit "
                    f"is max_memory_fraction = {limits.max_memory_fraction:g} of the {_gib(available)} "
                    f"available (--set max_memory_fraction=... raises it)"
                )
        elif not cost.figure <= getattr(limits, cost.limit):
            named, several = _describe(params, cost.names)
            about = f"about {cost.figure:.2g}" if math.isfinite(cost.figure) else "more than 1e308"
            raise InputError(
                f"{named} give{'' if several else 's'} {about} {cost.what}; the limit is "
                f"{cost.limit} = {getattr(limits, cost.limit):g} (--set {cost.limit}=... raises it)"
            )


def hook(scene: str, method: str, limits: GuardLimits | None = None, *, frames: bool = True):
    """:func:`check` as the ``check`` callback of :func:`comparisons.params.resolve`."""
    return lambda params: check(scene, method, params, limits, frames=frames)
