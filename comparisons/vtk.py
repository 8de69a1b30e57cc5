"""VTK output of a run: one ``.vtu`` per output time and a ``.pvd`` index.

meshio writes each frame; a moving Lagrangian mesh needs its own points per
frame, which meshio's XDMF time series cannot hold, so the time series is the
small ``.pvd`` collection that ParaView reads (written here: meshio has none).
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import meshio
import numpy as np

from comparisons.registry import Frame


def _pad(values: np.ndarray, n_rows: int) -> np.ndarray:
    """Pad 2-vectors to 3 and 2x2 tensors to 3x3 (flattened to 9): VTK is 3D."""
    values = np.asarray(values, dtype=float).reshape(n_rows, -1)
    if values.shape[1] == 2:
        return np.column_stack([values, np.zeros(n_rows)])
    if values.shape[1] == 4:
        tensor = np.zeros((n_rows, 3, 3))
        tensor[:, :2, :2] = values.reshape(n_rows, 2, 2)
        return tensor.reshape(n_rows, 9)
    if values.shape[1] == 1:
        return values[:, 0]
    return values


def write_series(frames: list[Frame], directory: Path, name: str) -> Path:
    """Write ``frames`` as ``directory/name_NNNNN.vtu`` and ``directory/name.pvd``.

    Returns the path of the ``.pvd`` index.
    """
    directory.mkdir(parents=True, exist_ok=True)
    entries = []
    for i, frame in enumerate(frames):
        n_points, n_cells = len(frame.points), len(frame.triangles)
        mesh = meshio.Mesh(
            points=_pad(frame.points, n_points),
            cells=[("triangle", np.asarray(frame.triangles))],
            point_data={key: _pad(v, n_points) for key, v in frame.point_data.items()},
            cell_data={key: [_pad(v, n_cells)] for key, v in frame.cell_data.items()},
        )
        filename = f"{name}_{i:05d}.vtu"
        meshio.write(directory / filename, mesh, binary=True)
        entries.append(f'    <DataSet timestep="{frame.t:.12g}" part="0" file={quoteattr(filename)}/>')
    pvd = directory / f"{name}.pvd"
    pvd.write_text(
        '<?xml version="1.0"?>\n'
        '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
        "  <Collection>\n" + "\n".join(entries) + "\n  </Collection>\n</VTKFile>\n"
    )
    return pvd


def write_segments(segments: np.ndarray, path: Path) -> Path:
    """Write line segments, shape ``(n, 2, 2)``, as a ``.vtu`` of VTK lines (e.g. the channel walls)."""
    segments = np.asarray(segments, dtype=float)
    points = segments.reshape(-1, 2)
    lines = np.arange(len(points)).reshape(-1, 2)
    path.parent.mkdir(parents=True, exist_ok=True)
    meshio.write(path, meshio.Mesh(points=_pad(points, len(points)), cells=[("line", lines)]), binary=True)
    return path
