"""VTK output of a run: one ``.vtu`` per output time and a ``.pvd`` index, and the arrays' contract.

Each frame is written by VTK's own XML writer (``vtkXMLUnstructuredGridWriter``,
binary, appended), not by meshio: meshio writes no component names, and
without them ParaView offers a 3×3 tensor's components as ``0``–``8``, so
``ColorBy(..., ('CELLS', 'cauchy_stress', 'XY'))`` silently colours by the
magnitude.  meshio and pyvista still read the files.

A moving Lagrangian mesh needs its own points per frame, which an XDMF time
series cannot hold, so the time series is the small ``.pvd`` collection that
ParaView reads (written here: neither meshio nor VTK's Python writes one).

:data:`FIELDS` is the contract: every array a frame may carry, with where it
lives, its components and its meaning.  ``docs/result-contract.md`` lists
the same (a test holds the two together), and :func:`write_series` refuses
an array that is not in it, so no field reaches a user undocumented.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path
from types import SimpleNamespace
from xml.sax.saxutils import quoteattr

import numpy as np

from comparisons.registry import Frame

#: ParaView's names for a 3-vector's and a row-major 3×3 tensor's components:
#: component ``XY`` of ``cauchy_stress`` is σ12 (row x, column y).
VECTOR = ("X", "Y", "Z")
TENSOR = ("XX", "XY", "XZ", "YX", "YY", "YZ", "ZX", "ZY", "ZZ")
SCALAR: tuple[str, ...] = ()


@dataclass(frozen=True)
class Field:
    """One array of the VTK output: its ``name``, ``where`` it lives (``point`` or ``cell``), its
    component names (empty for a scalar), its unit and what it is."""

    name: str
    where: str
    components: tuple[str, ...]
    unit: str
    meaning: str

    @property
    def n_components(self) -> int:
        return max(1, len(self.components))


#: Every array a frame may carry (module doc).  The units are the cell scenes' (µm, s, Pa =
#: pN/µm²; the channel's frame times are in minutes, its velocities still µm/s); ``shear`` and
#: ``expansion`` keep their own arbitrary units.
FIELDS: dict[str, Field] = {f.name: f for f in (
    Field("displacement", "point", VECTOR, "µm", "position minus the initial position"),
    Field("velocity", "point", VECTOR, "µm/s", "node velocity (particle methods: Eqs. 62-63 in the channel); "
          "FEM: the velocity at the mesh's nodes"),
    Field("elastic_force_density", "point", VECTOR, "pN/µm³", "the network's elastic force density (Eq. 13)"),
    Field("drag_velocity", "point", VECTOR, "µm/s", "elastic force density over the drag, F/ξ: the network's "
          "velocity relative to the fluid (Eq. 34)"),
    Field("reference_position", "point", VECTOR, "µm", "the relaxing reference position s of each node "
          "(relaxation=node, Eq. 35); `reference_position - coords` is the way back to it"),
    Field("reference_shape", "point", VECTOR, "µm", "the reference configuration drawn over the current one, "
          "centroid on the current centroid: s moved there (node), or the triangles' reference edges fitted "
          "together by least squares (element: S_T; ucm: each triangle at rest, turned as it is now, its turn "
          "free; comparisons.frames.reference_shape); "
          "`reference_shape - coords` is the way from the cell to its reference shape"),
    Field("force", "point", VECTOR, "pN/µm", "every force the node exerts on the fluid (network, membrane, "
          "wall repulsion and the closure's pressure)"),
    Field("wall_force", "point", VECTOR, "pN/µm", "the walls' push on a membrane node: Eq. 60 (`contact=paper`), "
          "or the barrier's forces at the membrane's points collected at the node with the hat weights "
          "(`contact=barrier`), without their part along the membrane (`contact=frictionless`, the default); "
          "zero beyond δ_w"),
    Field("fluid_velocity", "point", VECTOR, "µm/s", "the fluid's velocity (coupled expansion FEM)"),
    Field("pressure", "point", SCALAR, "Pa", "the fluid's pressure"),
    Field("disturbance", "point", VECTOR, "µm/s", "the velocity minus the empty channel's (examples/ex04)"),
    Field("deformation_gradient", "cell", TENSOR, "1", "the deformation gradient A of the triangle (Eq. 10), "
          "from its reference to its current shape; padded to 3×3"),
    Field("cauchy_stress", "cell", TENSOR, "Pa", "the triangle's Cauchy stress from its law: P Aᵀ/J (Eq. 19), "
          "G A Aᵀ for the incompressible one (Eq. 14); XY is σ12"),
    Field("J", "cell", SCALAR, "1", "det A, current over reference area"),
    Field("strain_energy_density", "cell", SCALAR, "Pa", "the law's strain energy density W(A) (Eq. 9), per "
          "unit reference area"),
    Field("reference_area", "cell", SCALAR, "µm²", "the triangle's reference area dA0(T), the weight of Eq. 13"),
    Field("reference_metric", "cell", TENSOR, "1", "C⁻¹ = (A Aᵀ)⁻¹, the reference's metric in the current "
          "configuration: a current edge dx had length √(dxᵀ C⁻¹ dx) in the reference. Every relaxation "
          "strategy has it, the per-triangle ones (element, ucm) only this; padded to 3×3"),
    Field("tension", "cell", SCALAR, "pN/µm", "membrane segment tension T = γ + k (L/ds − 1) (Eq. 59)"),
)}


@cache
def _vtk() -> SimpleNamespace:
    """VTK's data, numpy and XML-writer modules, imported once with SIGINT and SIGTERM held back:
    VTK's C++ loader dereferences the result of a nested import that an interrupt made fail
    (:func:`comparisons.pictures.off_screen` has the same guard)."""
    from comparisons.interrupts import deferred

    with deferred():
        from vtkmodules import vtkCommonCore, vtkCommonDataModel, vtkIOXML
        from vtkmodules.util import numpy_support
    return SimpleNamespace(numpy=numpy_support, core=vtkCommonCore, data=vtkCommonDataModel, xml=vtkIOXML)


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


def _array(name: str, values: np.ndarray, n_rows: int, where: str):
    """A VTK array of ``values`` named ``name``, its component names from :data:`FIELDS`."""
    field = FIELDS.get(name)
    if field is None or field.where != where:
        raise ValueError(f"VTK {where} array '{name}' is not in comparisons.vtk.FIELDS (document it there "
                         f"and in docs/result-contract.md)")
    padded = np.ascontiguousarray(_pad(values, n_rows))
    if (padded.shape[1] if padded.ndim == 2 else 1) != field.n_components:
        raise ValueError(f"VTK array '{name}' has shape {padded.shape}; the contract says "
                         f"{field.n_components} components")
    array = _vtk().numpy.numpy_to_vtk(padded, deep=True)
    array.SetName(name)
    for i, component in enumerate(field.components):
        array.SetComponentName(i, component)
    return array


def _cells(cells: np.ndarray):
    """``(VTK cell type, vtkCellArray)`` of triangles or lines (``cells``' width)."""
    vtk = _vtk()
    cells = np.asarray(cells, dtype=np.int64)
    width = cells.shape[1]
    ids = vtk.numpy.numpy_to_vtkIdTypeArray
    connectivity = vtk.data.vtkCellArray()
    connectivity.SetData(ids(np.arange(0, width * len(cells) + 1, width, dtype=np.int64), deep=True),
                         ids(np.ascontiguousarray(cells.ravel()), deep=True))
    return {3: vtk.data.VTK_TRIANGLE, 2: vtk.data.VTK_LINE}[width], connectivity


def _grid(points: np.ndarray, cells, point_data: dict, cell_data: dict):
    """A ``vtkUnstructuredGrid`` of 2-D ``points`` (z = 0) and ``cells`` (:func:`_cells`)."""
    vtk = _vtk()
    grid = vtk.data.vtkUnstructuredGrid()
    vtk_points = vtk.core.vtkPoints()
    vtk_points.SetData(vtk.numpy.numpy_to_vtk(np.ascontiguousarray(_pad(points, len(points))), deep=True))
    grid.SetPoints(vtk_points)
    grid.SetCells(*cells)
    for name, values in point_data.items():
        grid.GetPointData().AddArray(_array(name, values, len(points), "point"))
    n_cells = grid.GetNumberOfCells()
    for name, values in cell_data.items():
        grid.GetCellData().AddArray(_array(name, values, n_cells, "cell"))
    return grid


def _writer():
    writer = _vtk().xml.vtkXMLUnstructuredGridWriter()
    writer.SetDataModeToAppended()
    writer.EncodeAppendedDataOff()  # raw bytes: a third smaller than base64
    # Uncompressed: zlib doubled the time per frame (3.5 against 1.6 ms for a channel frame of
    # 43 nodes) to save a few kB of a file that small.
    writer.SetCompressorTypeToNone()
    return writer


def _write_vtu(writer, grid, path: Path) -> None:
    writer.SetFileName(str(path))
    writer.SetInputData(grid)
    if writer.Write() != 1:
        raise OSError(f"VTK could not write {path}")


def write_series(frames: list[Frame], directory: Path, name: str) -> Path:
    """Write ``frames`` as ``directory/name_NNNNN.vtu`` and ``directory/name.pvd``, in time order.

    Returns the path of the ``.pvd`` index.
    """
    directory.mkdir(parents=True, exist_ok=True)
    entries, writer, last = [], _writer(), None
    for i, frame in enumerate(sorted(frames, key=lambda f: f.t)):
        filename = f"{name}_{i:05d}.vtu"
        if last is None or not np.array_equal(frame.cells, last[0]):  # a Lagrangian mesh keeps its cells
            last = (frame.cells, _cells(frame.cells))
        _write_vtu(writer, _grid(frame.points, last[1], frame.point_data, frame.cell_data), directory / filename)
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
    path.parent.mkdir(parents=True, exist_ok=True)
    _write_vtu(_writer(), _grid(points, _cells(np.arange(len(points)).reshape(-1, 2)), {}, {}), path)
    return path
