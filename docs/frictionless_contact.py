"""Experiment: the barrier without its friction, to test what holds the membrane-only body.

Not part of the suite or the model.  A lodged membrane-only body carries a tension about 15 pN/µm
higher on its front than on its rear (the result's ``menisci_*`` fields), so its menisci hold a
third more than the exact Laplace threshold (:mod:`comparisons.menisci`; ``docs/channel-entrance.md``).
This run removes, from the barrier's forces collected at the membrane's nodes
(:meth:`lagrangian.contact.SegmentPoints.to_nodes`), their component along the membrane there
(the node's central-difference tangent), and reports the same fields.  The Jacobian keeps the
unprojected barrier's stiffness, so Newton converges more slowly; the result is a measurement,
not a contact to use::

    .venv/bin/python docs/frictionless_contact.py PRESSURE_DROP

prints one JSON line: passed or not, the final front and rear, the area drift, the deepest
penetration and the fitted menisci (front and rear radius and tension, the drive they carry with
two tensions and with one).
"""

import json
import os
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from comparisons.scenes.channel import CellChannelParams, transit  # noqa: E402
from lagrangian import cell, contact  # noqa: E402

_point_forces, _to_nodes = cell.CellModel._point_forces, contact.SegmentPoints.to_nodes
_membrane: dict[str, np.ndarray] = {}


def point_forces_seen(self, X):
    """The model's own barrier forces, the membrane's nodes kept for the projection below."""
    _membrane["nodes"] = X[self.loop]
    return _point_forces(self, X)


def to_nodes_along_normals(self, forces):
    """The hat-collected nodal forces less their component along the membrane at each node."""
    nodal = _to_nodes(self, forces)
    nodes = _membrane.get("nodes")
    if nodes is None or len(nodes) != len(nodal):
        return nodal
    tangent = np.roll(nodes, -1, axis=0) - np.roll(nodes, 1, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1)[:, None]
    return nodal - (nodal * tangent).sum(axis=1)[:, None] * tangent


if __name__ == "__main__":
    cell.CellModel._point_forces, contact.SegmentPoints.to_nodes = point_forces_seen, to_nodes_along_normals
    drive = float(sys.argv[1])
    run = transit(CellChannelParams(pressure_drop=drive, relaxation_time=float("inf"), shear_modulus=0.01,
                                    bulk_modulus=0.01))
    held = run.menisci
    print(json.dumps({
        "pressure_drop": drive, "passed": run.stats.t_event is not None,
        "front_x": run.trajectory["front_x"][-1], "rear_x": run.trajectory["rear_x"][-1],
        "area_drift": run.area_drift, "wall_penetration_max": run.penetration_max,
        "menisci": None if held is None else {
            "front_radius": held.front_radius, "rear_radius": held.rear_radius,
            "front_tension": held.front_tension, "rear_tension": held.rear_tension,
            "pressure": held.pressure, "single_tension_pressure": held.single_tension_pressure},
    }))
