"""The cost guard: impossible combinations refused before any work, with limits a user can raise."""

import resource
import subprocess
import sys

import pytest

from comparisons import guard, meshing
from comparisons.cli import main
from comparisons.params import InputError, resolve
from comparisons.registry import SCENES
from comparisons.scenes.channel_flow import ChannelFlowParams

FAST = ["--set", "t_end=0.2", "--set", "dt=0.01", "--quiet", "--no-vtk"]


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)


# The issue's table: each hung for 60 s or ended in a traceback.
TABLE = [
    (["shear", "--set", "mesh_size=1e-9"], "mesh_size = 1e-09", "max_nodes"),
    (["expansion", "--set", "dt=1e-12", "--set", "t_end=1"], "dt = 1e-12", "max_steps"),
    (["channel-flow", "--set", "wall_spacing=1e-4"], "wall_spacing = 0.0001", "max_memory_fraction"),
    (["shear", "--set", "length=1e308"], "length = 1e+308", "max_nodes"),
    # The CLI's fuzz test: DOP853, explicit, stepped at most 6 relaxation times, hung in solve_ivp.
    (["shear", "--method", "fem", "--set", "relaxation_time=1e-300"], "relaxation_time = 1e-300", "max_steps"),
]


@pytest.mark.parametrize("args, named, limit", TABLE,
                         ids=["mesh_size", "dt", "wall_spacing", "length", "fem_relaxation_time"])
def test_the_issues_commands_exit_2_at_once_with_one_line_naming_the_parameter(args, named, limit, tmp_path):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    done = subprocess.run([sys.executable, "-m", "comparisons.cli", "run", *args, "--no-vtk", "--quiet",
                           "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and named in done.stderr and limit in done.stderr
    assert f"--set {limit}=" in done.stderr  # how to raise it
    # CPU time, not wall time (a shared runner's load stretches the latter): about 0.8 s, nearly
    # all of it imports; 1.2-1.4 s of wall time alone on the machine.
    assert (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime) < 4.0
    assert not (tmp_path / "out").exists()


def test_a_limit_is_a_parameter_that_can_be_raised(capsys):
    assert main(["run", "shear", *FAST, "--set", "max_nodes=10"]) == 2
    err = capsys.readouterr().err
    assert "mesh_size = 0.2 gives about 45 mesh nodes; the limit is max_nodes = 10" in err
    assert main(["run", "shear", *FAST, "--set", "max_nodes=100"]) == 0
    assert main(["run", "shear", *FAST, "--set", "max_steps=10"]) == 2
    assert "about 20 time steps; the limit is max_steps = 10" in capsys.readouterr().err


@pytest.mark.parametrize("value, message", [("-1", "parameter 'max_nodes' must be positive"),
                                            ("many", "parameter 'max_nodes' expects an integer")])
def test_a_bad_limit_is_bad_input(value, message, capsys):
    assert main(["run", "shear", *FAST, "--set", f"max_nodes={value}"]) == 2
    assert message in capsys.readouterr().err


def test_a_limit_in_a_config_file_is_taken_too(tmp_path, capsys):
    (tmp_path / "c.toml").write_text("max_outputs = 5\n")
    assert main(["run", "shear", *FAST, "--config", "c.toml"]) == 2
    assert "the limit is max_outputs = 5" in capsys.readouterr().err


def test_sweep_guards_every_point_before_any_runs(tmp_path, capsys):
    code = main(["sweep", "shear", "--grid", "mesh_size=0.5,1e-9", "--set", "t_end=0.2", "--set", "dt=0.01",
                 "--jobs", "1", "--out", "S"])
    assert code == 2
    err = capsys.readouterr().err
    assert "grid point mesh_size=1e-9: mesh_size = 1e-09 gives about" in err and err.count("\n") == 1
    assert not (tmp_path / "S").exists()  # not even the first point ran


def test_sweep_takes_the_limits_from_set_only(capsys):
    assert main(["sweep", "shear", "--grid", "max_nodes=10,20", "--out", "S"]) == 2
    assert "a guard limit is not a grid parameter" in capsys.readouterr().err


def test_scenes_lists_the_limits_with_their_defaults(capsys):
    assert main(["scenes"]) == 0
    out = capsys.readouterr().out
    for name, spec in guard.fields(guard.GuardLimits).items():
        assert f"  {name} = {spec.default!r}: " in out


@pytest.mark.parametrize("make, size, predicted_shape", [
    (lambda: meshing.square(1.0, 0.05), 0.05, (1.0, 1.0, 4.0)),
    (lambda: meshing.disk(1.0, 0.04), 0.04, (1.0, 3.141592653589793, 6.283185307179586)),
    (lambda: meshing.disk(8.0, 2.3), 2.3, (8.0, 3.141592653589793, 6.283185307179586)),
])
def test_predicted_nodes_are_within_a_tenth_of_gmsh(make, size, predicted_shape):
    extent, area, perimeter = predicted_shape
    assert guard.mesh_nodes(extent, size, area, perimeter) == pytest.approx(make().n_nodes, rel=0.1)


def test_predicted_dense_system_matches_the_stokeslet_unknowns():
    p = ChannelFlowParams(wall_spacing=1.6)
    n = p.stokeslets().n_unknowns
    predicted = (guard._stokeslet_bytes(p) / (guard.DENSE_PEAK_FACTOR * 8.0)) ** 0.5
    assert predicted == pytest.approx(n, rel=0.05)


def test_predicted_fem_dofs_of_the_channel_are_near_the_measured_79951():
    # README: `pvcell run channel-flow --method fem` has 79,951 DOFs.
    assert guard._channel_fem_dofs(ChannelFlowParams(), 0, 1e-3) == pytest.approx(79_951, rel=0.25)


def test_memory_is_held_to_its_fraction_of_what_is_available():
    p = resolve(ChannelFlowParams, "lagrangian", {})
    guard.check("channel-flow", "lagrangian", p, memory=10**12)
    with pytest.raises(InputError, match=r"wall_spacing = 0.4 needs about .* GiB .*max_memory_fraction = 0.5"):
        guard.check("channel-flow", "lagrangian", p, memory=10**8)


def test_every_scene_and_method_is_guarded_and_its_defaults_pass():
    for name, scene in SCENES.items():
        assert name in guard.PREDICTIONS
        for method in scene.methods:
            guard.check(name, method, resolve(scene.params, method, {}))


def test_an_input_gmsh_refuses_is_bad_input_naming_it(capsys):
    assert main(["run", "shear", *FAST, "--set", "length=1e-300", "--set", "mesh_size=1e-301"]) == 2
    err = capsys.readouterr().err
    assert "gmsh cannot mesh the square of length 1e-300 at mesh_size 1e-301" in err and err.count("\n") == 1


def test_running_out_of_memory_is_one_line_naming_the_inputs(monkeypatch, capsys):
    def exhausted(params, **kwargs):
        raise MemoryError("Unable to allocate 535. TiB")

    monkeypatch.setitem(SCENES["shear"].methods, "lagrangian", exhausted)
    assert main(["run", "shear", *FAST, "--set", "gamma=0.1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pvcell: error: out of memory (Unable to allocate 535. TiB)") and "gamma = 0.1" in err
    assert err.count("\n") == 1


def test_an_unforeseen_exception_is_one_line_with_its_own_code_and_debug_shows_the_traceback(monkeypatch, capsys):
    from comparisons.cli import EXIT_ERROR

    def broken(params, **kwargs):
        raise ValueError("something\nunexpected")

    monkeypatch.setitem(SCENES["shear"].methods, "lagrangian", broken)
    # Neither a numerical failure (1) nor bad input (2): a code of its own.
    assert EXIT_ERROR not in (0, 1, 2)
    assert main(["run", "shear", *FAST]) == EXIT_ERROR
    err = capsys.readouterr().err
    assert err == ("pvcell: unexpected error: ValueError: something unexpected (with t_end = 0.2, dt = 0.01; "
                   "--debug shows the traceback)\n")
    assert main(["run", "shear", *FAST, "--debug"]) == EXIT_ERROR
    err = capsys.readouterr().err
    assert "Traceback" in err and err.splitlines()[-1].startswith("pvcell: unexpected error: ValueError")
