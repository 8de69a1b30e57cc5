"""The pvcell command line: bad input, the result contract, VTK output, atomic writes."""

import json
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

from comparisons.cli import main
from comparisons.params import fields
from comparisons.registry import SCENES

FAST = ["--set", "t_end=0.2", "--set", "dt=0.01", "--quiet"]


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["run", "shaer"], "unknown scene 'shaer' (did you mean 'shear'?)"),
        (["run", "shear", "--method", "fm"], "unknown method 'fm' for scene 'shear' (did you mean 'fem'?)"),
        (["run", "shear", "--set", "relaxtion_time=1"], "unknown parameter 'relaxtion_time' for scene 'shear' (did you mean 'relaxation_time'?)"),
        (["run", "shear", "--set", "dt=fast"], "parameter 'dt' expects a number, got 'fast'"),
        (["run", "shear", "--set", "dt=-1e-3"], "parameter 'dt' must be positive"),
        (["run", "shear", "--set", "dt=0"], "parameter 'dt' must be positive"),
        (["run", "shear", "--set", "relaxation_time=0"], "parameter 'relaxation_time' must be positive"),
        (["run", "shear", "--set", "shear_modulus=-1"], "parameter 'shear_modulus' must be positive"),
        (["run", "shear", "--set", "t_end=-5"], "parameter 't_end' must be positive"),
        (["run", "shear", "--set", "dt=10"], "dt = 10.0 is larger than t_end = 5.0"),
        (["run", "shear", "--set", "mesh_size=1"], "mesh_size = 1.0 must be smaller than length = 1.0"),
        (["run", "expansion", "--set", "dt=1"], "dt = 1.0 is larger than t_end = 0.1"),
        (["run", "expansion", "--method", "fem", "--set", "output_dt=0.0015"], "does not fit the FEM time grid"),
        (["run", "shear", "--set", "t_end=inf"], "parameter 't_end' must be finite"),
        (["run", "shear", "--set", "omega=1e400"], "parameter 'omega' must be finite"),
        (["run", "expansion", "--set", "radius=inf"], "parameter 'radius' must be finite"),
        (["run", "shear", "--set", "dt=nan"], "parameter 'dt' must not be NaN"),
        (["run", "shear", "--set", "integrator=rk5"], "parameter 'integrator' must be one of euler, midpoint, rk4"),
        (["run", "shear", "--set", "model=ucm"], "parameter 'model' applies only to method fem"),
        (["run", "shear", "--set", "dt"], "--set expects key=value"),
        (["run", "shear", "--config", "missing.toml"], "cannot read config file 'missing.toml'"),
        (["run", "expansion", "--set", "integrator=ros3"], "parameter 'integrator' must be one of euler, midpoint, rk4, rosenbrock-euler, ros2"),
        (["run", "expansion", "--set", "backend=cuda"], "parameter 'backend' must be one of numba, numpy"),
        (["run", "expansion", "--set", "model=coupled"], "parameter 'model' applies only to method fem"),
        (["run", "expansion", "--method", "fem", "--set", "mu=0"], "parameter 'mu' must be positive"),
        (["bench", "--only", "expansion-papr"], "unknown benchmark 'expansion-papr'"),
        (["bench", "--repeat", "0"], "--repeat must be at least 1, got 0"),
    ],
)
def test_bad_input_exits_2_with_one_line_and_writes_nothing(argv, message, capsys, tmp_path):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.count("\n") == 1
    assert not (tmp_path / "runs").exists()


def test_unknown_command_exits_2_with_one_line(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["frobnicate"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'frobnicate'" in err and err.count("\n") == 1


def test_unreadable_config_is_rejected(tmp_path, capsys):
    (tmp_path / "bad.toml").write_text("dt = = 3\n")
    assert main(["run", "shear", "--config", "bad.toml"]) == 2
    assert "is not valid TOML" in capsys.readouterr().err


def test_non_utf8_config_is_rejected(tmp_path, capsys):
    (tmp_path / "latin1.toml").write_bytes("gamma = 0.5 # \xe9\n".encode("latin-1"))
    assert main(["run", "shear", "--config", "latin1.toml"]) == 2
    assert "is not UTF-8 text" in capsys.readouterr().err


def test_output_under_a_file_is_rejected_before_work(tmp_path, capsys):
    (tmp_path / "afile").write_text("")
    assert main(["run", "shear", "--out", "afile/sub"]) == 2
    assert "cannot be created" in capsys.readouterr().err


def test_infinite_relaxation_time_is_accepted(tmp_path):
    assert main(["run", "shear", *FAST, "--set", "relaxation_time=inf", "--no-vtk", "--out", "r"]) == 0
    assert json.loads((tmp_path / "r" / "result.json").read_text())["params"]["relaxation_time"] == "inf"


def test_other_methods_bounds_do_not_block_a_run(tmp_path):
    """fem_dt cannot be set for lagrangian, so its default must not reject a short lagrangian run."""
    argv = ["run", "expansion", "--set", "t_end=2e-5", "--set", "output_dt=1e-5", "--quiet", "--no-vtk", "--out", "r"]
    assert main(argv) == 0


def test_expansion_result_has_snapshots_and_vtk_fields(tmp_path):
    argv = ["run", "expansion", "--set", "t_end=2e-4", "--set", "output_dt=1e-4", "--set", "mesh_size=0.3",
            "--quiet", "--out", "r"]
    assert main(argv) == 0
    doc = json.loads((tmp_path / "r" / "result.json").read_text())
    assert {"U_r_L2_rel", "U_r_Linf_rel"} <= set(doc["errors"])
    assert [s["t"] for s in doc["snapshots"]] == pytest.approx([0.0, 1e-4, 2e-4])
    assert all(len(s["r0"]) == len(s["U_r"]) == doc["n_nodes"] for s in doc["snapshots"])
    mesh = meshio.read(tmp_path / "r" / "vtk" / "expansion_00002.vtu")
    assert {"displacement", "velocity", "reference_position", "elastic_force_density", "drag_velocity"} <= set(
        mesh.point_data)
    assert {"deformation_gradient", "cauchy_stress", "J", "strain_energy_density"} <= set(mesh.cell_data)


def test_config_is_applied_and_set_overrides_it(tmp_path):
    (tmp_path / "c.toml").write_text("t_end = 0.3\ndt = 0.01\ngamma = 0.25\n")
    assert main(["run", "shear", "--config", "c.toml", "--set", "gamma=0.125", "--quiet", "--no-vtk", "--out", "r"]) == 0
    params = json.loads((tmp_path / "r" / "result.json").read_text())["params"]
    assert params["t_end"] == 0.3 and params["gamma"] == 0.125


@pytest.mark.parametrize("method", ["lagrangian", "fem"])
def test_result_json_has_every_contract_field(method, tmp_path):
    assert main(["run", "shear", "--method", method, *FAST, "--out", "r"]) == 0
    doc = json.loads((tmp_path / "r" / "result.json").read_text())
    for key in ("scene", "method", "params", "version", "wall_time_s", "n_steps", "series", "errors"):
        assert key in doc
    assert ("n_nodes" if method == "lagrangian" else "n_dofs") in doc
    assert set(doc["params"]) == set(fields(SCENES["shear"].params))
    series = doc["series"]
    assert set(series) == {"t", "A11", "A12", "A21", "A22", "sigma11", "sigma12", "sigma22"}
    assert len({len(v) for v in series.values()}) == 1
    # Sampled every output_dt = 0.01 from 0 to t_end = 0.2 inclusive.
    np.testing.assert_allclose(series["t"], np.linspace(0, 0.2, 21), atol=1e-12)
    assert doc["errors"]["A12_max_rel"] < 1e-6


def test_vtk_series_reads_back_with_meshio(tmp_path):
    assert main(["run", "shear", *FAST, "--out", "r"]) == 0
    pvd = tmp_path / "r" / "vtk" / "shear.pvd"
    entries = ET.parse(pvd).getroot().find("Collection").findall("DataSet")
    assert len(entries) == 21
    times = [float(e.get("timestep")) for e in entries]
    np.testing.assert_allclose(times, np.linspace(0, 0.2, 21), atol=1e-12)
    doc = json.loads((tmp_path / "r" / "result.json").read_text())
    for entry in entries:
        mesh = meshio.read(pvd.parent / entry.get("file"))
        assert mesh.points.shape == (doc["n_nodes"], 3)
        assert {"displacement", "velocity", "reference_position"} <= set(mesh.point_data)
        assert {"deformation_gradient", "cauchy_stress", "J", "strain_energy_density"} <= set(mesh.cell_data)
    last = meshio.read(pvd.parent / entries[-1].get("file"))
    # Mean A12 of the last frame equals the series' last value (binary VTK keeps doubles exactly).
    A = last.cell_data["deformation_gradient"][0].reshape(-1, 3, 3)
    assert abs(A[:, 0, 1].mean() - doc["series"]["A12"][-1]) < 1e-12


def test_no_vtk_writes_only_the_result(tmp_path):
    assert main(["run", "shear", *FAST, "--no-vtk", "--out", "r"]) == 0
    assert sorted(p.name for p in (tmp_path / "r").iterdir()) == ["result.json"]


def test_numerical_failure_exits_1_and_leaves_previous_output_intact(tmp_path, capsys):
    assert main(["run", "shear", *FAST, "--no-vtk", "--out", "r"]) == 0
    before = (tmp_path / "r" / "result.json").read_text()
    with np.errstate(all="ignore"):
        rc = main(["run", "shear", "--set", "integrator=euler", "--set", "relaxation_time=1e-4",
                   "--set", "dt=1e-3", "--set", "t_end=1", "--quiet", "--out", "r"])
    assert rc == 1
    err = capsys.readouterr().err
    assert "numerical failure" in err and "t = " in err and "likely cause" in err
    assert (tmp_path / "r" / "result.json").read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]  # no half-written sibling left


def test_scenes_lists_every_parameter_with_unit_and_meaning(capsys):
    assert main(["scenes"]) == 0
    out = capsys.readouterr().out
    for scene in SCENES.values():
        assert scene.name in out
        for name, spec in fields(scene.params).items():
            assert f"  {name} = {spec.default!r}" in out
            assert spec.metadata["doc"] in out


def test_a_steady_scene_shows_a_progress_line_without_a_total(monkeypatch, tmp_path, capsys):
    """channel-flow has no t_end: the bar must not format a missing total (it crashed once)."""
    import re

    import tqdm

    class Immediate(tqdm.tqdm):
        def __init__(self, *args, **kwargs):
            kwargs["delay"] = 0  # draw at once, as a run longer than the real 2 s delay would
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(tqdm, "tqdm", Immediate)
    assert main(["run", "channel-flow", "--set", "wall_spacing=1.6", "--no-vtk", "--out", str(tmp_path / "cf")]) == 0
    assert (tmp_path / "cf" / "result.json").exists()
    err = capsys.readouterr().err
    # The bar was drawn on stderr, as the steady layout: the run's name and the elapsed time only,
    # no count against a total.
    assert re.search(r"channel-flow/lagrangian: \d\d:\d\d", err), err
    assert "t=" not in err and "/None" not in err


@pytest.mark.parametrize("umask, folder_mode, file_mode", [(0o022, 0o755, 0o644), (0o027, 0o750, 0o640)])
def test_a_run_folder_gets_the_permissions_of_the_umask(umask, folder_mode, file_mode, tmp_path):
    """A run or report written for a group is readable by it: its folder is not mkdtemp's 0700."""
    import os
    import stat

    previous = os.umask(umask)
    try:
        assert main(["run", "shear", *FAST, "--no-vtk", "--out", "r"]) == 0
    finally:
        os.umask(previous)
    assert stat.S_IMODE((tmp_path / "r").stat().st_mode) == folder_mode
    assert stat.S_IMODE((tmp_path / "r" / "result.json").stat().st_mode) == file_mode
