"""The VTK output read back by VTK's own reader, as ParaView reads it.

Every scene and method is run briefly; each series it declares
(``Scene.vtk``) is opened with ``vtkXMLUnstructuredGridReader``, its
``.pvd`` time values parsed as ParaView's PVD reader parses them, and every
array checked against the contract (:data:`comparisons.vtk.FIELDS`, which
docs/result-contract.md lists): present, nothing undeclared, with its number
of components and its component names.  The README's Calculator expression
is evaluated with ``vtkArrayCalculator`` (ParaView's Calculator filter) on
each scene the README names.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkFiltersCore import vtkArrayCalculator
from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader

import comparisons.scenes  # noqa: F401  (registers the scenes)
from comparisons import vtk
from comparisons.cli import main
from comparisons.registry import SCENES
from comparisons.scenes.channel import CellChannelParams

ROOT = Path(__file__).resolve().parents[2]

#: Brief runs: a few output times each (the channel's a short stretch of its transit, where the
#: rear travels past a few frame distances).
RUNS = {
    ("shear", "lagrangian"): ["t_end=0.3", "dt=0.01", "output_dt=0.1"],
    ("shear", "fem"): ["t_end=0.3", "output_dt=0.1"],
    ("expansion", "lagrangian"): ["t_end=0.001", "output_dt=0.001", "dt=1e-4", "mesh_size=0.3"],
    ("expansion", "fem"): ["t_end=0.001", "output_dt=0.001"],
    ("channel-flow", "lagrangian"): ["wall_spacing=1.6"],
    ("channel-flow", "fem"): [],
    ("channel", "lagrangian"): ["t_end=0.004", "output_interval=0.002", "mesh_size=3.0", "wall_spacing=1.6"],
    ("channel", "fem"): ["t_end=0.004", "output_interval=0.002", "mesh_size=3.0", "wall_spacing=1.6",
                         "fem_snapshots=1"],
    ("cell-relaxation", "lagrangian"): ["t_end=0.002", "n_outputs=2", "mesh_size=4.0"],
    ("cell-relaxation", "fem"): ["t_end=0.002", "n_outputs=2"],
    ("bretherton", "lagrangian"): ["travel=0.2", "n_outputs=3", "epsilon_ratio=1.0"],
}


def _run(scene: str, method: str, settings: list[str], out: Path) -> Path:
    args = [a for setting in settings for a in ("--set", setting)]
    assert main(["run", scene, "--method", method, *args, "--quiet", "--out", str(out)]) == 0
    return out / "vtk"


def _read(path: Path):
    reader = vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(path))
    reader.Update()
    grid = reader.GetOutput()
    assert grid.GetNumberOfPoints() > 0, f"VTK read no points from {path}"
    return grid


def _series(pvd: Path) -> list[tuple[float, Path]]:
    """``(time, file)`` of each dataset of a ``.pvd``, as ParaView's PVD reader takes them."""
    datasets = ET.parse(pvd).getroot().find("Collection").findall("DataSet")
    return [(float(d.get("timestep")), pvd.parent / d.get("file")) for d in datasets]


def contract_problems(grid, names: tuple[str, ...]) -> list[str]:
    """Where ``grid``'s arrays depart from the contract for the declared ``names`` (empty: none)."""
    problems, found = [], {}
    for where, data in (("point", grid.GetPointData()), ("cell", grid.GetCellData())):
        for i in range(data.GetNumberOfArrays()):
            found[data.GetArrayName(i)] = (where, data.GetArray(i))
    for name in sorted(set(found) - set(names)):
        problems.append(f"'{name}' is written but not declared")
    for name in names:
        field = vtk.FIELDS[name]
        if name not in found:
            problems.append(f"'{name}' is declared but missing")
            continue
        where, array = found[name]
        components = tuple(array.GetComponentName(c) for c in range(array.GetNumberOfComponents())
                           if array.GetNumberOfComponents() > 1)
        if where != field.where or array.GetNumberOfComponents() != field.n_components \
                or components != field.components:
            problems.append(f"'{name}': {where} data with components {components or array.GetNumberOfComponents()}, "
                            f"the contract says {field.where} data with {field.components or 1}")
    return problems


@pytest.mark.parametrize("scene, method", list(RUNS))
def test_every_declared_series_reads_in_vtk_with_the_contract_s_arrays_and_component_names(
        scene, method, tmp_path):
    declared = SCENES[scene].vtk[method]
    folder = _run(scene, method, RUNS[scene, method], tmp_path / "r")
    written = {p.stem for p in folder.glob("*.pvd")} | {p.stem for p in folder.glob("*.vtu")
                                                         if not re.search(r"_\d{5}$", p.stem)}
    assert written == set(declared)
    for name, arrays in declared.items():
        pvd = folder / f"{name}.pvd"
        if not pvd.exists():  # fixed geometry (the walls): one file, lines only
            assert _read(folder / f"{name}.vtu").GetNumberOfCells() > 0
            continue
        series = _series(pvd)
        times = [t for t, _ in series]
        assert series and times == sorted(times) and len(set(times)) == len(times)  # a steady flow: one
        for _, path in series:
            assert contract_problems(_read(path), arrays) == []


def test_the_contract_reports_an_undeclared_an_unnamed_and_a_missing_array(tmp_path):
    # The check above must be able to fail: a frame as 93d58d2 wrote it (no component names) and
    # one array too many or too few are each reported.
    from vtkmodules.util.numpy_support import numpy_to_vtk

    folder = _run("shear", "lagrangian", RUNS["shear", "lagrangian"], tmp_path / "r")
    grid = _read(folder / "shear_00001.vtu")
    names = SCENES["shear"].vtk["lagrangian"]["shear"]
    assert contract_problems(grid, names) == []
    assert contract_problems(grid, names + ("pressure",)) == ["'pressure' is declared but missing"]
    assert contract_problems(grid, tuple(n for n in names if n != "J")) == ["'J' is written but not declared"]
    stress = grid.GetCellData().GetArray("cauchy_stress")
    unnamed = numpy_to_vtk(vtk_to_numpy(stress).copy(), deep=True)
    unnamed.SetName("cauchy_stress")
    grid.GetCellData().RemoveArray("cauchy_stress")
    grid.GetCellData().AddArray(unnamed)
    assert len(contract_problems(grid, names)) == 1


def test_the_result_contract_lists_every_array_as_the_writer_knows_it():
    text = (ROOT / "docs" / "result-contract.md").read_text()
    rows = re.findall(r"^\| `(\w+)` \| (point|cell) \| ([^|]+) \| ([^|]+) \|", text, flags=re.MULTILINE)
    documented = {name: (where, components.strip(), unit.strip()) for name, where, components, unit in rows}
    expected = {f.name: (f.where, " ".join(f.components) or "1", f.unit) for f in vtk.FIELDS.values()}
    assert documented == expected


def test_the_writer_refuses_an_array_the_contract_does_not_list(tmp_path):
    from comparisons.registry import Frame

    frame = Frame(t=0.0, points=np.eye(3)[:, :2], cells=np.array([[0, 1, 2]]), point_data={"speed": np.ones(3)})
    with pytest.raises(ValueError, match="'speed' is not in comparisons.vtk.FIELDS"):
        vtk.write_series([frame], tmp_path, "x")


def _readme_expression() -> str:
    """The Calculator expression of the README's ParaView steps."""
    text = (ROOT / "README.md").read_text()
    match = re.search(r"\*Calculator\*\s+with\s+the\s+expression\s+`([^`]+)`", text)
    assert match, "the README's ParaView steps name no Calculator expression"
    return match.group(1)


def _calculate(grid, expression: str) -> np.ndarray:
    """``expression`` on ``grid``'s points as ParaView's Calculator evaluates it: every point array a
    variable by its name, the coordinates as ``coords``."""
    calculator = vtkArrayCalculator()
    calculator.SetInputData(grid)
    calculator.SetAttributeTypeToPointData()
    data = grid.GetPointData()
    for i in range(data.GetNumberOfArrays()):
        name, n = data.GetArrayName(i), data.GetArray(i).GetNumberOfComponents()
        (calculator.AddScalarArrayName if n == 1 else calculator.AddVectorArrayName)(name)
    calculator.AddCoordinateVectorVariable("coords")
    calculator.SetFunction(expression)
    calculator.SetResultArrayName("Result")
    calculator.Update()
    result = calculator.GetOutput().GetPointData().GetArray("Result")
    assert result is not None, f"vtkArrayCalculator could not evaluate '{expression}'"
    return vtk_to_numpy(result)


#: The runs the README's ParaView steps name: the scene, its relaxation and the settings of its run.
README_RUNS = {
    "shear": ("shear", "node", RUNS["shear", "lagrangian"]),
    "channel": ("channel", "node", RUNS["channel", "lagrangian"]),
    "channel-element": ("channel", "element", RUNS["channel", "lagrangian"] + ["relaxation=element"]),
    "channel-ucm": ("channel", "ucm", RUNS["channel", "lagrangian"] + ["relaxation=ucm"]),
}


@pytest.mark.parametrize("run", list(README_RUNS))
def test_the_readme_s_calculator_expression_draws_the_reference_shape_over_the_network(run, tmp_path):
    scene, relaxation, settings = README_RUNS[run]
    expression = _readme_expression()
    assert f"vtk/{scene}.pvd" in (ROOT / "README.md").read_text()
    folder = _run(scene, "lagrangian", settings, tmp_path / "r")
    _, last = _series(folder / f"{scene}.pvd")[-1]
    grid = _read(last)
    way_back = _calculate(grid, expression)
    points = vtk_to_numpy(grid.GetPoints().GetData())
    shape = vtk_to_numpy(grid.GetPointData().GetArray("reference_shape"))
    # Warp By Vector adds the result to the points: it must land on the reference shape exactly
    # (one subtraction and one addition of doubles: round-off of the coordinates' size) ...
    np.testing.assert_allclose(points + way_back, shape, rtol=0, atol=1e-12 * np.abs(points).max())
    # ... which is drawn over the network, not where the network started (the channel's inlet).
    np.testing.assert_allclose(shape.mean(axis=0), points.mean(axis=0), rtol=0, atol=1e-12 * np.abs(points).max())
    triangles = vtk_to_numpy(grid.GetCells().GetConnectivityArray()).reshape(-1, 3)
    A = vtk_to_numpy(grid.GetCellData().GetArray("deformation_gradient")).reshape(-1, 3, 3)[:, :2, :2]
    if relaxation == "node":
        reference = vtk_to_numpy(grid.GetPointData().GetArray("reference_position"))
        assert np.abs(reference - points).max() > 0  # the network has moved off its reference
        # The shape is the reference the file's own deformation gradients map from: per triangle,
        # each current edge is A times its reference edge (Eq. 10).  A writer that put any other
        # positions there (the initial ones, say) fails here, not above.
        for a, b in ((1, 0), (2, 0)):
            current = points[triangles[:, a], :2] - points[triangles[:, b], :2]
            from_reference = np.einsum("kij,kj->ki", A, shape[triangles[:, a], :2] - shape[triangles[:, b], :2])
            # A is formed from the same doubles (E S⁻¹): round-off of an edge's size, about 1e-15 µm.
            np.testing.assert_allclose(from_reference, current, rtol=0, atol=1e-12 * np.abs(current).max())
    else:
        # Per triangle there are no reference positions: each triangle at rest in its reference metric,
        # fitted together.  Over 0.24 s the references have hardly relaxed, so they still fit together and
        # each fitted edge has the length the metric gives the current one (to the relaxed share of the
        # strain, t/λ_T = 0.24 s / 2 min = 2e-3, of the edges' size).
        metric = vtk_to_numpy(grid.GetCellData().GetArray("reference_metric")).reshape(-1, 3, 3)[:, :2, :2]
        for a, b in ((1, 0), (2, 0)):
            current = points[triangles[:, a], :2] - points[triangles[:, b], :2]
            at_rest = np.sqrt(np.einsum("ki,kij,kj->k", current, metric, current))
            fitted = np.linalg.norm(shape[triangles[:, a], :2] - shape[triangles[:, b], :2], axis=1)
            np.testing.assert_allclose(fitted, at_rest, rtol=2e-3)
    # At t = 0 the network is stress-free: the reference shape is the network itself.
    _, first = _series(folder / f"{scene}.pvd")[0]
    start = _read(first)
    np.testing.assert_allclose(vtk_to_numpy(start.GetPointData().GetArray("reference_shape")),
                               vtk_to_numpy(start.GetPoints().GetData()), rtol=0, atol=1e-12 * np.abs(points).max())


def test_a_default_transit_plays_as_a_movie_of_at_least_thirty_frames(tmp_path):
    # The default frame distance over the default cell's travel: what a default run writes.
    assert CellChannelParams().distance_frames >= 30
    # The default transit itself (`pvcell run channel`): a frame each frame_distance of the rear's
    # travel, so at least distance_frames of them, evenly spaced in its position.  Its travel is an
    # exact multiple of frame_distance, so the last crossing falls on the transit's own sample.
    folder = _run("channel", "lagrangian", [], tmp_path / "r")
    series = _series(folder / "channel.pvd")
    p = CellChannelParams()
    assert len(series) >= p.distance_frames
    # Each time once as ParaView reads it (the last distance frame falls on the transit's own sample).
    assert len({t for t, _ in series}) == len(series)
    rear = [vtk_to_numpy(_read(path).GetPoints().GetData())[:, 0].min() for _, path in series]
    assert np.all(np.diff(rear) > -0.05)  # the rear only moves downstream (within round-off of the shape)
    steps = np.diff(rear)
    # Most steps are one frame distance; the output times (every output_interval) and the
    # transit add a few frames in between, which only shorten a step.
    assert np.median(steps) == pytest.approx(p.frame_distance, rel=1e-6)
    assert steps.max() <= p.frame_distance * (1 + 1e-6)
    membrane = _series(folder / "membrane.pvd")
    assert [t for t, _ in membrane] == [t for t, _ in series]


def test_frames_at_one_time_to_round_off_are_written_once():
    from comparisons.registry import Frame
    from comparisons.scenes.channel import in_time_order

    frame = lambda t: Frame(t=t, points=np.zeros((3, 2)), cells=np.array([[0, 1, 2]]))  # noqa: E731
    # A crossing 1e-13 after the transit's sample (two roots of one time), and one well apart.
    kept = in_time_order([frame(0.5), frame(0.1), frame(0.1 * (1 + 1e-13)), frame(0.3)])
    assert [f.t for f in kept] == [0.1, 0.3, 0.5]


def test_a_frame_distance_that_asks_for_too_many_frames_is_refused_before_any_work(tmp_path, capsys):
    assert main(["run", "channel", "--set", "frame_distance=0.01", "--quiet", "--out", str(tmp_path / "r")]) == 2
    assert "more than max_frames" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()
