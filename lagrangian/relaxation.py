r"""Stress relaxation by relaxing the reference configuration (Eq. 35).

The paper's model of viscoelasticity is the deformation relaxation (Eq. 22)

.. math:: \lambda_T \overset{\nabla}{\mathcal{A}} = I - \mathcal{A},

which it realises, for a deformation gradient constant per triangle, as an
ODE for the reference positions (Eq. 23 = Eq. 35)

.. math:: \mathcal{A}\,\frac{\partial \mathbf{s}}{\partial t} = \frac{1}{\lambda_T}(\mathbf{X} - \mathbf{s}).

The reference positions ``s`` live at the nodes while ``A`` lives on the
triangles, so Eq. 35 needs ``A`` at a node; the paper leaves that open.

Node-level discretisation (the project's choice)
------------------------------------------------
``A^{-1} = ∂s/∂X`` is averaged over the triangles that share node ``k``,
weighted by their reference areas ``dA0(T)`` (the weights of Eq. 13):

.. math:: \dot{\mathbf{s}}_k = \frac{1}{\lambda_T}\,
   \frac{\sum_{T\ni k} dA_0(T)\,\mathcal{A}_T^{-1}}{\sum_{T\ni k} dA_0(T)}
   (\mathbf{X}_k - \mathbf{s}_k).

Averaging the inverse, not inverting the average, keeps the rate linear in
the quantity that is actually a gradient of ``s`` and needs no node-level
inversion; the alternative (``average="direct"``: invert the averaged ``A``)
is kept for measuring how much the choice matters.  Both are exact for a
homogeneous deformation, where every triangle has the same ``A``: then the
reference map stays affine, ``s = S(t) α``, and with ``A = F S^{-1}`` Eq. 35
gives ``λ_T (dA/dt - ∇U A) = I - A`` — Eq. 22 with ``U·∇A = 0`` — which the
tests check.  On the non-uniform expansion (paper mesh, ros2, dt = 1e-3,
numpy backend) the two averages change U_r at t = 0.1 by at most 5.5e-9 U0
for λ_T = 0.05 and 4e-10 U0 for λ_T = 2, against errors of 6e-4 U0: the
averages differ at second order in the strain, here 1e-3.

``relaxation_time = inf`` is the poroelastic (purely elastic) network: the
reference configuration does not move at all, and no rate is computed.
"""

from __future__ import annotations

import math

import numpy as np

from lagrangian.elasticity import ForceKernel, deformation_gradient, inverse, reference_gradients

AVERAGES = ("inverse", "direct")


def reference_rate(
    X: np.ndarray,
    s: np.ndarray,
    kernel: ForceKernel,
    relaxation_time: float,
    average: str = "inverse",
) -> np.ndarray:
    """Rate of change of the reference positions, ``ds/dt`` of Eq. 35 at the nodes.

    Parameters
    ----------
    X, s : ndarray, shape (n_nodes, 2)
        Current and reference node positions.
    kernel : ForceKernel
        The mesh's kernel (its triangles and node scatter).
    relaxation_time : float
        ``λ_T``; ``inf`` gives zero rate.
    average : {"inverse", "direct"}
        Average ``A^{-1}`` over the node's triangles, or invert the average of ``A``.

    Returns
    -------
    ndarray, shape (n_nodes, 2)
    """
    if math.isinf(relaxation_time):
        return np.zeros_like(s)
    grad_N, area0 = reference_gradients(s, kernel.triangles)
    A = deformation_gradient(X, s, kernel.triangles, grad_N)
    if average == "inverse":
        B = kernel.node_average(inverse(A), area0)
    elif average == "direct":
        B = inverse(kernel.node_average(A, area0))
    else:
        raise ValueError(f"unknown average '{average}'; expected one of {', '.join(AVERAGES)}")
    return np.einsum("nij,nj->ni", B, X - s) / relaxation_time
