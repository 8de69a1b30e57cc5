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
#: ``reference_position``; every one has ``reference_shape``), of :func:`cell_frames`' network and of :func:`membrane_frame`.
PARTICLE_FIELDS = ("displacement", "velocity", "elastic_force_density", "drag_velocity", "reference_position",
                   "reference_shape", "deformation_gradient", "cauchy_stress", "J", "strain_energy_density", "reference_area",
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


def _edge_operator(triangles: np.ndarray, n_nodes: int):
    """``G`` with ``(G P)[2t + e]`` edge ``e`` (``x_1 - x_0``, ``x_2 - x_0``) of triangle ``t``."""
    import scipy.sparse as sp

    n_tri = len(triangles)
    rows = np.repeat(np.arange(2 * n_tri), 2)
    cols = np.column_stack([triangles[:, 1], triangles[:, 0], triangles[:, 2], triangles[:, 0]]).ravel()
    return sp.csr_matrix((np.tile([1.0, -1.0], 2 * n_tri), (rows, cols)), shape=(2 * n_tri, n_nodes))


def fitted_positions(edges: np.ndarray, triangles: np.ndarray, n_nodes: int, *, turn: bool = False,
                     tolerance: float = 1e-10, max_iterations: int = 200) -> np.ndarray:
    """The node positions whose triangles' edges best fit ``edges`` (least squares), centred at 0.

    ``edges[t]`` holds triangle ``t``'s edges ``x_1 - x_0`` and ``x_2 - x_0`` as columns; the fit is
    exact when they fit together (a compatible reference), and otherwise the closest mesh to
    them.  The translation the edges leave free is set by the centroid.  With ``turn`` each
    triangle's edges may also turn (a reference known up to a rotation, ``ucm``'s): the fit
    alternates the least-squares positions with each triangle's best rotation onto them, the
    local-global iteration of as-rigid-as-possible shape fitting (Sorkine & Alexa, SGP 2007),
    from the orientation ``edges`` has, until no node moves more than ``tolerance`` times the
    mesh's size (it converges linearly: on the paper's cell with each triangle turned at random
    by up to half a radian, 30 iterations leave the edges 2e-5 from their lengths) or
    ``max_iterations`` have run.
    """
    from scipy.sparse.linalg import factorized

    G = _edge_operator(triangles, n_nodes)
    # The normal equations GᵀG P = Gᵀ e with node 0 held at the origin (GᵀG is a graph Laplacian:
    # singular by the translation), factorised once for every iteration.
    solve = factorized((G.T @ G)[1:, 1:].tocsc())
    target = np.array(edges, dtype=float)

    def positions(E: np.ndarray) -> np.ndarray:
        rhs = G.T @ np.swapaxes(E, -1, -2).reshape(-1, 2)  # row 2t + e: edge e of triangle t
        P = np.zeros((n_nodes, 2))
        P[1:] = np.column_stack([solve(rhs[1:, k]) for k in range(2)])
        return P

    P = positions(target)
    size = np.ptp(P, axis=0).max()
    for _ in range(max_iterations if turn else 0):
        fitted = np.swapaxes((G @ P).reshape(-1, 2, 2), -1, -2)
        M = fitted @ np.swapaxes(edges, -1, -2)  # the rotation R maximising tr(Rᵀ M) is M's polar factor
        angle = np.arctan2(M[:, 1, 0] - M[:, 0, 1], M[:, 0, 0] + M[:, 1, 1])
        c, s = np.cos(angle), np.sin(angle)
        R = np.stack([np.stack([c, -s], axis=-1), np.stack([s, c], axis=-1)], axis=-2)
        target = R @ edges
        P, before = positions(target), P
        if np.abs(P - before).max() <= tolerance * size:
            break
    return P - P.mean(axis=0)


def reference_shape(X: np.ndarray, reference: np.ndarray, relaxation: Relaxation) -> np.ndarray:
    """The network's reference configuration drawn over the current one, as node positions.

    With the node-level relaxation it is the reference positions ``s`` moved so that their centroid
    is the current one's (in the channel the reference hardly relaxes during a transit, and ``s``
    itself stays back at the inlet).  The per-triangle references need not fit together into node
    positions: their edges (:meth:`~lagrangian.relaxation.Relaxation.reference_edges`: ``element``'s
    ``S_T``, in the fixed frame; ``ucm``'s triangles at rest, turned as they are now, since its metric
    carries no orientation) are fitted together by least squares (:func:`fitted_positions`, with the
    turns free where the reference leaves them so) and moved onto the current centroid.
    ``reference_shape - coords`` is the way from the cell to its reference shape, for every
    relaxation (the README's ParaView step 3).
    """
    centroid = X.mean(axis=0)
    if not relaxation.per_triangle:
        return reference - reference.mean(axis=0) + centroid
    edges, oriented = relaxation.reference_edges(X, reference)
    return fitted_positions(edges, relaxation.triangles, len(X), turn=not oriented) + centroid


def particle_frame(
    t: float, X: np.ndarray, X0: np.ndarray, reference: np.ndarray, U: np.ndarray,
    relaxation: Relaxation, law: ConstitutiveLaw, xi: float, force: np.ndarray | None = None,
) -> Frame:
    """The frame of a particle state: positions ``X`` (initial ``X0``), ``reference``, velocity ``U``.

    Point data: displacement, velocity, elastic force density (Eq. 13), the
    drag velocity ``F_elastic/ξ``, the reference shape over the current one
    (:func:`reference_shape`) and, for the node-level relaxation, the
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
    point_data["reference_shape"] = reference_shape(X, reference, relaxation)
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
