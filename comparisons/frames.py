"""VTK frames of the particle method: one state, every field docs/result-contract.md lists."""

from __future__ import annotations

import numpy as np

from comparisons.registry import Frame
from lagrangian.elasticity import ConstitutiveLaw, deformation_gradient, jacobians
from lagrangian.relaxation import Relaxation


def particle_frame(
    t: float, X: np.ndarray, X0: np.ndarray, reference: np.ndarray, U: np.ndarray,
    relaxation: Relaxation, law: ConstitutiveLaw, xi: float, force: np.ndarray | None = None,
) -> Frame:
    """The frame of a particle state: positions ``X`` (initial ``X0``), ``reference``, velocity ``U``.

    Point data: displacement, velocity, elastic force density (Eq. 13), the
    drag velocity ``F_elastic/ξ`` and, for the node-level relaxation, the
    reference position; cell data: deformation gradient (Eq. 10), Cauchy
    stress, ``J``, the law's strain energy density and the reference area
    ``dA0(T)`` (which every relaxation strategy has).  ``force`` is the
    elastic force density when the caller already has it.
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
        t=t, points=X, triangles=relaxation.triangles, point_data=point_data,
        cell_data={
            "deformation_gradient": A, "cauchy_stress": law.cauchy(A), "J": jacobians(A),
            "strain_energy_density": law.energy_density(A), "reference_area": area0,
        },
    )
