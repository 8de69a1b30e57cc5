"""A gmsh model session that cleans up after itself.

gmsh keeps global state; every mesh generator of the project (the curved P2
meshes here, the particle meshes in :mod:`comparisons.meshing`) opens its model
through :func:`gmsh_model`, so a failed meshing never leaves gmsh initialised
or a stale model behind.
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator

import gmsh


@contextmanager
def gmsh_model(name: str) -> Iterator[None]:
    # gmsh keeps global state: initialise only if nobody else has, and always
    # clean up what was created here, even when meshing fails.
    owner = not gmsh.isInitialized()
    if owner:
        gmsh.initialize(interruptible=False)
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
