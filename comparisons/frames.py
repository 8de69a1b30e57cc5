"""VTK frames of the particle method: one state, every field docs/result-contract.md lists.

Every scene with a particle network writes the same fields
(:func:`particle_frame`), and every scene with a membrane adds it as a
series of lines (:func:`membrane_frame`), so a ParaView pipeline built on
one scene's output works on another's.
"""

from __future__ import annotations

import numpy as np

from comparisons.registry import Frame
from lagrangian.cell import CellModel, Evaluation
from lagrangian.elasticity import ConstitutiveLaw, deformation_gradient, inverse, jacobians
from lagrangian.relaxation import Relaxation

#: The arrays of :func:`particle_frame` with the node-level relaxation (the others have no
#: ``reference_position``), of :func:`cell_frames`' network and of :func:`membrane_frame`.
PARTICLE_FIELDS = ("displacement", "velocity", "elastic_force_density", "drag_velocity", "reference_position",
                   "deformation_gradient", "cauchy_stress", "J", "strain_energy_density", "reference_area",
                   "reference_metric")
CELL_FIELDS = PARTICLE_FIELDS + ("force",)
MEMBRANE_FIELDS = ("velocity", "wall_force", "tension")


def reference_metric(A: np.ndarray) -> np.ndarray:
    """``C⁻¹ = (A Aᵀ)⁻¹`` per triangle: with ``dx = A dX``, ``|dX|² = dxᵀ C⁻¹ dx``.

    It is how long each current edge was in the reference, which every
    relaxation strategy defines, the per-triangle ones (whose reference
    triangles need not fit together into node positions) included; for a
    ``ucm`` reference it is also independent of the Cholesky factor chosen
    (:mod:`lagrangian.relaxation`: ``A' = A Rᵀ`` leaves ``A Aᵀ`` unchanged).
    """
    return inverse(A @ np.swapaxes(A, -1, -2))


def particle_frame(
    t: float, X: np.ndarray, X0: np.ndarray, reference: np.ndarray, U: np.ndarray,
    relaxation: Relaxation, law: ConstitutiveLaw, xi: float, force: np.ndarray | None = None,
) -> Frame:
    """The frame of a particle state: positions ``X`` (initial ``X0``), ``reference``, velocity ``U``.

    Point data: displacement, velocity, elastic force density (Eq. 13), the
    drag velocity ``F_elastic/ξ`` and, for the node-level relaxation, the
    reference position; cell data: deformation gradient (Eq. 10), Cauchy
    stress, ``J``, the law's strain energy density, the reference area
    ``dA0(T)`` and the reference metric (:func:`reference_metric`), which
    every relaxation strategy has.  ``force`` is the elastic force density
    when the caller already has it.
    """
    grad_N, area0 = relaxation.geometry(reference)
    A = deformation_gradient(X, None, relaxation.triangles, grad_N)
    if force is None:
        force = relaxation.kernel.force_density_from(X, grad_N, area0, law)
    point_data = {"displacement": X - X0, "velocity": U, "elastic_force_density": force,
                  "drag_velocity": force / xi}
    if not relaxation.per_triangle:
        point_data["reference_position"] = reference
    return Frame(
        t=t, points=X, cells=relaxation.triangles, point_data=point_data,
        cell_data={
            "deformation_gradient": A, "cauchy_stress": law.cauchy(A), "J": jacobians(A),
            "strain_energy_density": law.energy_density(A), "reference_area": area0,
            "reference_metric": reference_metric(A),
        },
    )


def membrane_frame(t: float, boundary: np.ndarray, velocity: np.ndarray, tension: np.ndarray,
                   wall_force: np.ndarray) -> Frame:
    """The membrane as closed lines: its nodes ``boundary`` (in loop order) with their
    ``velocity`` and ``wall_force`` (the contact's: :mod:`lagrangian.contact`), and each segment
    ``j -> j+1`` with its ``tension``
    (Eq. 59)."""
    n = len(boundary)
    segments = np.column_stack([np.arange(n), np.roll(np.arange(n), -1)])
    return Frame(t=t, points=np.array(boundary), cells=segments,
                 point_data={"velocity": velocity, "wall_force": wall_force},
                 cell_data={"tension": tension})


def cell_frames(t: float, X: np.ndarray, X0: np.ndarray, reference: np.ndarray, model: CellModel,
                law: ConstitutiveLaw, evaluation: Evaluation) -> tuple[Frame, Frame]:
    """A cell's two frames at time ``t``: its network (:func:`particle_frame`, with ``force``, every
    force its nodes exert on the fluid) and its membrane (:func:`membrane_frame`), from the
    state's ``evaluation`` (:meth:`lagrangian.cell.CellModel.evaluate`)."""
    X, reference = np.array(X), np.array(reference)  # the frames outlive the integrator's buffers
    network = particle_frame(t, X, X0, reference, evaluation.velocity, model.rates.relaxation, law, model.xi)
    network.point_data["force"] = evaluation.forces
    tension, wall_force = model.membrane_fields(X, reference)
    loop = model.loop
    return network, membrane_frame(t, X[loop], evaluation.velocity[loop], tension, wall_force)
