"""The README's ParaView steps, word for word, in ``pvpython``: for anyone with ParaView to rerun.

Not part of the test suite (CI has no ParaView); ``tests/comparisons/test_vtk.py`` and
``tests/comparisons/test_frames.py`` check the same files and arrays with VTK's own reader.  Make
the output first, from the project root (any of these; every run folder under ``runs/`` is
drawn)::

    .venv/bin/pvcell run shear --set integrator=rk4 --set dt=1e-2 --out runs/shear-rk4
    .venv/bin/pvcell run expansion --out runs/expansion
    .venv/bin/pvcell run channel --out runs/channel
    .venv/bin/pvcell run channel --set relaxation=element --out runs/channel-element
    .venv/bin/pvcell run channel --set relaxation=ucm --out runs/channel-ucm
    .venv/bin/pvcell run cell-relaxation --out runs/cell-relaxation

then, with ParaView 5.11 or newer (Debian's ``paraview`` package; ``xvfb-run`` where there is no
display)::

    xvfb-run -a pvpython docs/paraview_steps.py [RUNS_FOLDER] [PICTURES_FOLDER]

For each run's network series (``vtk/<scene>.pvd``) it opens the series and steps to the README's
time (step 1: t = 4.25 for the shear, the last frame otherwise), colours by ``cauchy_stress`` ``XY``
and by ``displacement`` ``X`` (the picture's colour) and checks that ParaView took the components by their names (step
2), applies the Calculator ``reference_shape - coords`` and *Warp By Vector* and checks that the
warped points are ``reference_shape`` and sit over the cell, their centroid on the cell's (step 3),
and opens ``membrane.pvd`` coloured by ``tension`` and ``walls.vtu`` where the run has them (step
4).  It saves one picture per run, and stops at the first step that fails with one line naming the
run, the step and why, and exit code 1 (2 when there is no run to draw).
"""

import os
import sys
from pathlib import Path

RUNS = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("runs")
PICTURES = Path(sys.argv[2]) if len(sys.argv) > 2 else RUNS
#: The README's step 1 time per scene (the last frame where none is given).
TIMES = {"shear": 4.25}


class StepFailed(Exception):
    """A README step that did not do what the README says."""


def arrays(source, association: str) -> set:
    info = source.GetDataInformation().DataInformation
    data = info.GetPointDataInformation() if association == "POINTS" else info.GetCellDataInformation()
    return {data.GetArrayInformation(i).GetName() for i in range(data.GetNumberOfArrays())}


def fetched_points(source, array: str | None = None):
    from paraview import servermanager
    from vtkmodules.util.numpy_support import vtk_to_numpy

    data = servermanager.Fetch(source)
    points = vtk_to_numpy(data.GetPoints().GetData())
    return points, (None if array is None else vtk_to_numpy(data.GetPointData().GetArray(array)))


def steps(pvd: Path, picture: Path) -> str:
    from paraview.simple import (Calculator, ColorBy, CreateView, GetColorTransferFunction, OpenDataFile,
                                 ResetCamera, ResetSession, SaveScreenshot, Show, UpdatePipeline, WarpByVector)

    ResetSession()  # one run's pipeline at a time

    # Step 1: open the series and go to the README's frame.
    reader = OpenDataFile(str(pvd))
    if reader is None:
        raise StepFailed(f"step 1: ParaView cannot open {pvd}")
    times = list(reader.TimestepValues) or [0.0]
    wanted = TIMES.get(pvd.stem)
    time = times[-1] if wanted is None else min(times, key=lambda t: abs(t - wanted))
    view = CreateView("RenderView")
    view.ViewTime = time
    UpdatePipeline(time=time, proxy=reader)
    # Step 2: colour by displacement X, then by cauchy_stress XY.
    display = Show(reader, view)
    for association, name, component, index in (("CELLS", "cauchy_stress", "XY", 1),
                                                 ("POINTS", "displacement", "X", 0)):
        if name not in arrays(reader, association):
            raise StepFailed(f"step 2: no {name} array")
        ColorBy(display, (association, name, component))
        lut = GetColorTransferFunction(name)
        if lut.VectorMode != "Component" or lut.VectorComponent != index:
            raise StepFailed(f"step 2: ColorBy {name} '{component}' gave {lut.VectorMode} {lut.VectorComponent}")
    # Step 3: the Calculator and Warp By Vector, onto the reference shape over the cell.
    if "reference_shape" not in arrays(reader, "POINTS"):
        raise StepFailed("step 3: no reference_shape array (a run written before pvcell had it: run it again)")
    calculator = Calculator(Input=reader, ResultArrayName="Result", Function="reference_shape - coords")
    warp = WarpByVector(Input=calculator, Vectors=["POINTS", "Result"])
    UpdatePipeline(time=time, proxy=warp)
    warped, _ = fetched_points(warp)
    points, shape = fetched_points(reader, "reference_shape")
    scale = abs(points).max()
    if not abs(warped - shape).max() <= 1e-9 * scale + 1e-12:
        raise StepFailed("step 3: the warp did not land on reference_shape")
    if not abs(warped.mean(axis=0) - points.mean(axis=0)).max() <= 1e-9 * scale + 1e-12:
        raise StepFailed("step 3: the reference shape is not drawn over the cell (its centroid is elsewhere)")
    Show(warp, view).Representation = "Wireframe"
    done = [f"{len(times)} frames, t = {time:g}", "coloured by cauchy_stress XY and displacement X",
            f"reference shape over the cell (largest move {abs(warped - points).max():.3g})"]
    # Step 4 (the channel and the cell): the membrane by its tension, and the walls.
    for name in ("membrane.pvd", "walls.vtu"):
        beside = pvd.parent / name
        if beside.exists():
            source = OpenDataFile(str(beside))
            UpdatePipeline(time=time, proxy=source)
            shown = Show(source, view)
            if name == "membrane.pvd":
                if "tension" not in arrays(source, "CELLS"):
                    raise StepFailed("step 4: membrane.pvd has no tension array")
                ColorBy(shown, ("CELLS", "tension"))
            done.append(f"{name} opened")
    ResetCamera(view)
    SaveScreenshot(str(picture), view, ImageResolution=[800, 500])
    return "; ".join(done)


def main() -> int:
    series = sorted(p for p in RUNS.glob("*/vtk/*.pvd") if p.name != "membrane.pvd")
    if not series:
        print(f"paraview_steps: no run with a vtk/<scene>.pvd under {RUNS} (make one with pvcell run)",
              file=sys.stderr)
        return 2
    try:
        import paraview.simple  # noqa: F401
    except ImportError:
        print("paraview_steps: run this with pvpython (ParaView's Python)", file=sys.stderr)
        return 2
    PICTURES.mkdir(parents=True, exist_ok=True)
    for pvd in series:
        run = pvd.parent.parent.name
        try:
            print(f"{run}: {steps(pvd, PICTURES / f'paraview-{run}.png')}")
        except StepFailed as failure:
            print(f"paraview_steps: {run} ({pvd}): {failure}", file=sys.stderr)
            return 1
        except Exception as error:  # ParaView's own errors, in one line
            message = str(error).splitlines()[0] if str(error) else type(error).__name__
            print(f"paraview_steps: {run} ({pvd}): ParaView failed: {message}", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    code = main()
    if code:
        # sys.exit inside pvpython fails in ParaView's teardown (GLXBadContext under xvfb, exit
        # code 1 or a segfault whatever the code): leave at once, the output flushed.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
