"""Fuzzing ``pvcell run``: whatever the parameters, an exit code of 0, 1 or 2, one line, no half-written output.

Hypothesis draws a scene, a method and one to three of the scene's
parameters (any of them, including those of the other method), each set to
a value inside or outside its documented bounds: 0, negative, NaN, ±inf,
tiny, huge, a neighbour of the short-run value, or a wrong type (text,
booleans, a list or a table through a TOML ``--config``).  Every run is kept
short: ``t_end`` is never drawn (it stays at a tiny value) and the cost
guard's limits are lowered, so an expensive combination is one the guard
must refuse, in milliseconds.  The bugs the fuzzing found are the explicit
``@example`` cases.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from comparisons.cli import main
from comparisons.params import fields
from comparisons.registry import SCENES

import comparisons.scenes  # noqa: F401  (registers the scenes)

#: Short runs: each scene and method at a coarse resolution over a tiny t_end.
BASE = {
    ("shear", "lagrangian"): {"t_end": 0.05, "dt": 0.01, "output_dt": 0.01},
    ("shear", "fem"): {"t_end": 0.05, "dt": 0.01, "output_dt": 0.01, "mesh_size": 0.5},
    ("expansion", "lagrangian"): {"t_end": 0.001, "output_dt": 0.001, "dt": 1e-4, "mesh_size": 0.3},
    ("expansion", "fem"): {"t_end": 0.002, "output_dt": 0.001, "fem_dt": 0.001, "fem_mesh_size": 0.4},
    ("channel-flow", "lagrangian"): {"wall_spacing": 1.6},
    ("channel-flow", "fem"): {"fem_mesh_size": 4.0, "fem_corner_size": 0.5},
    ("channel", "lagrangian"): {"t_end": 0.002, "output_interval": 0.002, "mesh_size": 3.0, "wall_spacing": 1.6},
    ("channel", "fem"): {"t_end": 0.002, "output_interval": 0.002, "mesh_size": 3.0, "wall_spacing": 1.6,
                         "fem_mesh_size": 4.0, "fem_corner_size": 0.5, "fem_snapshots": 1},
    ("cell-relaxation", "lagrangian"): {"t_end": 0.002, "n_outputs": 2, "mesh_size": 4.0},
    ("cell-relaxation", "fem"): {"t_end": 0.002, "n_outputs": 2, "fem_mesh_size": 3.0, "fem_outer_ratio": 8.0,
                                 "fem_dt": 0.001},
    ("bretherton", "lagrangian"): {"travel": 0.2, "n_outputs": 2, "epsilon_ratio": 1.0},
}
#: Never drawn: the length of the run.
KEPT = {"t_end", "travel"}
#: The guard, lowered: anything bigger than a short run is refused before it starts.
LIMITS = ["--set", "max_nodes=3000", "--set", "max_dofs=30000", "--set", "max_steps=5000",
          "--set", "max_outputs=200"]

SPECIAL = [0, -1, math.nan, math.inf, -math.inf, 1e-300, 1e300, 1e-9, 1e9]
WRONG = ["abc", "", "1e400", "true", [1, 2], {"a": 1}, True]


def _values(name: str, kind: type, default, base):
    around = base if base is not None else default
    if kind is bool:
        return st.sampled_from([True, False, "yes", "no", "maybe", 0, 2, 1.5, "", [True]])
    if kind is str:
        spec = fields_of[name]
        choices = list(spec.metadata["choices"] or [default])
        return st.sampled_from(choices + ["", "none", "UNKNOWN", 1, 2.5, True])
    near = [around * f for f in (0.5, 2.0)] if isinstance(around, (int, float)) and around else [1, 2]
    if kind is int:
        near = [max(1, int(v)) for v in near]
    return st.sampled_from(SPECIAL + WRONG + near + [around])


fields_of: dict = {}
for _scene in SCENES.values():
    fields_of.update(fields(_scene.params))


@st.composite
def runs(draw):
    scene = draw(st.sampled_from(sorted(SCENES)))
    method = draw(st.sampled_from(list(SCENES[scene].methods)))
    base = BASE[(scene, method)]
    specs = {n: f for n, f in fields(SCENES[scene].params).items() if n not in KEPT}
    names = draw(st.lists(st.sampled_from(sorted(specs)), min_size=1, max_size=3, unique=True))
    import typing

    kinds = typing.get_type_hints(SCENES[scene].params)
    chosen = {n: draw(_values(n, kinds[n], specs[n].default, base.get(n))) for n in names}
    via_config = draw(st.booleans())
    return scene, method, chosen, via_config


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value == math.inf else "-inf" if value == -math.inf
                                                 else repr(value))
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return "{ " + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + " }"


def _text(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value) if not isinstance(value, (list, dict)) else json.dumps(value)


def _exercise(scene: str, method: str, chosen: dict, via_config: bool) -> None:
    base = {k: v for k, v in BASE[(scene, method)].items() if k not in chosen}
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder)
        out = root / "out"
        argv = ["run", scene, "--method", method, "--quiet", "--no-vtk", "--out", str(out), *LIMITS]
        for key, value in base.items():
            argv += ["--set", f"{key}={value!r}" if isinstance(value, float) else f"{key}={value}"]
        if via_config:
            config = root / "fuzz.toml"
            config.write_text("".join(f"{k} = {_toml(v)}\n" for k, v in chosen.items()))
            argv += ["--config", str(config)]
        else:
            for key, value in chosen.items():
                argv += ["--set", f"{key}={_text(value)}"]
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(argv)  # it holds back warnings itself
        err = err.getvalue()
        assert code in (0, 1, 2), f"{argv}: exit {code}"
        assert "Traceback" not in err, f"{argv}: {err}"
        if code:
            assert err.count("\n") == 1 and err.endswith("\n"), f"{argv}: not one line: {err!r}"
            # Classified: bad input, or a numerical failure; never an unforeseen exception.
            assert err.startswith(("pvcell: error: ", "pvcell: numerical failure: ")), f"{argv}: {err}"
            # Memory running out is caught, but the guard should have seen it coming (outside a
            # test, the kernel's OOM killer may strike before Python's MemoryError).
            assert "out of memory" not in err, f"{argv}: {err}"
        # Nothing half-written: the result is whole or absent, and no temporary sibling remains.
        left = sorted(p.name for p in root.iterdir() if p.name != "fuzz.toml")
        if code == 0:
            assert left == ["out"], f"{argv}: {left}"
            json.loads((out / "result.json").read_text())
        else:
            assert left in ([], ["out.failed"]), f"{argv}: {left}"
            if left:
                json.loads((root / "out.failed" / "failure.json").read_text())


#: 30 examples (and the explicit ones) take about 20 s of CPU, 0.5 s each, the channel's the
#: longest; 69 s of wall time for 40 in the full suite on the shared 2 cores.  Set
#: PVCELL_FUZZ_EXAMPLES=1000 for a longer search (seeds 1-4, 250-400 each, found the examples).
EXAMPLES = int(os.environ.get("PVCELL_FUZZ_EXAMPLES", "30"))


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(runs())
@example(("shear", "lagrangian", {"length": 1e300, "mesh_size": 1e299}, False))  # guard: inf nodes (overflow)
@example(("shear", "lagrangian", {"length": 1e-300, "mesh_size": 1e-301}, False))  # OpenCASCADE refuses
@example(("expansion", "lagrangian", {"radius": 1e-200, "mesh_size": 1e-201}, False))  # gmsh: no triangles
@example(("channel", "lagrangian", {"atol": 1e-300}, False))  # ZeroDivisionError in the first step's estimate
@example(("channel", "lagrangian", {"cell_epsilon_ratio": 1e300}, False))  # OverflowError in epsilon**2
@example(("channel-flow", "lagrangian", {"corner_radius": 1e-300}, False))  # NaN tangents of a 1e-300 arc
@example(("channel-flow", "lagrangian", {"load": "ring", "ring_points": 10**9}, False))  # 17 GB in validate
@example(("channel", "lagrangian", {"wall_offset_ratio": 1e9}, False))  # corners moved 1e8 µm out: 7 GiB
@example(("channel", "lagrangian", {"atol": 1e-300, "rtol": 1e-300}, False))  # scipy's warning: a 2nd line
def test_any_parameters_give_a_classified_exit_and_no_partial_output(case):
    _exercise(*case)
