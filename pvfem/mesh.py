"""gmsh sessions and their meshes as arrays.

gmsh keeps global state; every mesh generator of the project (the curved P2
meshes of :mod:`pvfem.expansion`, the particle meshes in
:mod:`comparisons.meshing`) opens its model through :func:`gmsh_model`, so a
failed meshing never leaves gmsh initialised or a stale model behind, and
reads the generated elements through :func:`elements`.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager
from typing import Iterator

import gmsh
import numpy as np


@contextmanager
def gmsh_model(name: str) -> Iterator[None]:
    # gmsh keeps global state: initialise only if nobody else has, and always
    # clean up what was created here, even when meshing fails.
    owner = not gmsh.isInitialized()
    if owner:
        gmsh.initialize(interruptible=False)
        _restore_signal_handlers()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add(name)
        try:
            yield
        finally:
            gmsh.model.remove()
    finally:
        if owner:
            gmsh.finalize()
            _restore_signal_handlers()


def _restore_signal_handlers() -> None:
    # gmsh's initialisation puts back the default (fatal) SIGTERM action at the C level,
    # under Python's handler: install Python's handlers again, so that a SIGTERM still
    # unwinds and cleans up (comparisons.interrupts).
    if threading.current_thread() is not threading.main_thread():
        return
    for signum in (signal.SIGINT, signal.SIGTERM):
        handler = signal.getsignal(signum)
        if handler is not None:
            signal.signal(signum, handler)


def elements(element_type: int, nodes_per_element: int) -> tuple[np.ndarray, np.ndarray, dict[int, int]]:
    """The elements of one gmsh type in the current model, numbered from 0 over the nodes they use.

    Parameters
    ----------
    element_type : int
        gmsh element type (2: 3-node triangle, 9: 6-node triangle).
    nodes_per_element : int
        Its number of nodes.

    Returns
    -------
    points : ndarray, shape (n_nodes, 2)
        Coordinates of the used nodes, in gmsh's node order.
    connectivity : ndarray, shape (n_elements, nodes_per_element)
        Indices into ``points``, in gmsh's local node order.
    index : dict
        gmsh node tag -> index into ``points``, for mapping other node sets
        (boundary nodes, say); unused tags are absent.
    """
    tags, coords, _ = gmsh.model.mesh.getNodes()
    tags = tags.astype(np.int64)
    _, node_tags = gmsh.model.mesh.getElementsByType(element_type)
    position = np.full(int(tags.max()) + 1, -1, dtype=np.int64)
    position[tags] = np.arange(len(tags))
    connectivity = position[node_tags.astype(np.int64)].reshape(-1, nodes_per_element)
    used = np.unique(connectivity)  # gmsh keeps nodes (the disk's centre point) no element uses
    renumber = np.full(len(tags), -1, dtype=np.int64)
    renumber[used] = np.arange(len(used))
    points = coords.reshape(-1, 3)[used, :2]
    return np.ascontiguousarray(points), renumber[connectivity], {int(t): int(i) for i, t in enumerate(tags[used])}
