"""Catching a particle run that has gone wrong, at the step where it happens.

A blown-up or inverted mesh would otherwise go on producing NaNs silently;
instead the run stops with a message naming the time, the triangle or node,
and the likely cause, which the scene supplies because it knows its own
stability limits.
"""

from __future__ import annotations

import numpy as np


class NumericalFailure(RuntimeError):
    """A run that cannot go on: blow-up, inverted triangle, membrane through a wall.

    The message names the time, the place and the likely cause.
    """


def signed_areas(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Signed area of every triangle: positive when counter-clockwise."""
    p0, p1, p2 = (points[triangles[:, k]] for k in range(3))
    e1, e2 = p1 - p0, p2 - p0
    return 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


def check_mesh(t: float, X: np.ndarray, s: np.ndarray, triangles: np.ndarray, likely_cause: str, *,
               reference_area: np.ndarray | None = None, relaxation: str = "node") -> None:
    """Raise :class:`NumericalFailure` if the state is not finite or a triangle is inverted.

    A triangle is inverted when its current or its reference orientation is
    not positive; ``J = det A`` is their ratio, so ``J <= 0`` is caught too.

    Parameters
    ----------
    t : float
        Time of the state, for the message.
    X : ndarray, shape (n_nodes, 2)
        Current positions.
    s : ndarray
        The reference: node positions ``(n_nodes, 2)``, or one reference per
        triangle ``(n_triangles, 2, 2)`` with ``reference_area`` given
        (:mod:`lagrangian.relaxation`).
    triangles : ndarray, shape (n_triangles, 3)
    likely_cause : str
        What the scene believes went wrong, appended to the message.
    reference_area : ndarray, shape (n_triangles,), optional
        Signed reference areas; by default those of the node positions ``s``.
    relaxation : str
        The relaxation strategy that evolved the reference, named when a
        reference triangle degenerates.
    """
    per_triangle = reference_area is not None
    for name, points, unit in (("position", X, "node"),
                               ("reference", s, "triangle") if per_triangle else ("reference position", s, "node")):
        bad = ~np.isfinite(points.reshape(len(points), -1)).all(axis=1)
        if bad.any():
            index = int(np.flatnonzero(bad)[0])
            raise NumericalFailure(
                f"blow-up at t = {t:.6g}: {name} of {unit} {index} is not finite "
                f"({int(bad.sum())} {unit}s affected); likely cause: {likely_cause}"
            )
    areas = (("current", X, signed_areas(X, triangles)),
             ("reference", X if per_triangle else s,
              reference_area if per_triangle else signed_areas(s, triangles)))
    for name, points, area in areas:
        bad = ~(area > 0)  # NaN (a metric that is not positive definite) counts as degenerate
        if bad.any():
            tri = int(np.flatnonzero(bad)[0])
            centre = points[triangles[tri]].mean(axis=0)
            which = f" (relaxation '{relaxation}')" if name == "reference" else ""
            raise NumericalFailure(
                f"inverted triangle at t = {t:.6g}: triangle {tri} near ({centre[0]:.4g}, {centre[1]:.4g}) "
                f"has {name} area {area[tri]:.3g} <= 0{which} (J <= 0; {int(bad.sum())} triangles affected); "
                f"likely cause: {likely_cause}"
            )
