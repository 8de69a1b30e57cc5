"""VTK frames of the particle method: one state, every field docs/result-contract.md lists."""

from __future__ import annotations

import numpy as np

from comparisons.registry import Frame
from lagrangian.elasticity import ConstitutiveLaw, ForceKernel, deformation_gradient, jacobians


def particle_frame(
    t: float, X: np.ndarray, X0: np.ndarray, s: np.ndarray, U: np.ndarray,
    kernel: ForceKernel, law: ConstitutiveLaw, xi: float, force: np.ndarray | None = None,
) -> Frame:
    """The frame of a particle state: positions ``X`` (initial ``X0``), reference ``s``, velocity ``U``.

    Point data: displacement, velocity, reference position, elastic force
    density (Eq. 13) and the drag velocity ``F_elastic/ξ``; cell data:
    deformation gradient (Eq. 10), Cauchy stress, ``J`` and the law's strain
    energy density.  ``force`` is the elastic force density when the caller
    already has it.
    """
    A = deformation_gradient(X, s, kernel.triangles)
    if force is None:
        force = kernel.force_density(X, s, law)
    return Frame(
        t=t, points=X, triangles=kernel.triangles,
        point_data={
            "displacement": X - X0, "velocity": U, "reference_position": s,
            "elastic_force_density": force, "drag_velocity": force / xi,
        },
        cell_data={
            "deformation_gradient": A, "cauchy_stress": law.cauchy(A), "J": jacobians(A),
            "strain_energy_density": law.energy_density(A),
        },
    )
