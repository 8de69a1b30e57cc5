"""Every script of examples/ runs with its quick settings and writes its figure or ParaView output.

Each runs as a user runs it, ``python examples/NAME.py --quick --out ...``, in its own process.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

#: What each example writes under its --out: the path itself (a figure) or files inside it.
OUTPUTS = {
    "ex01_expansion": ["."],
    "ex02_shear": ["."],
    "ex03_stability": ["."],
    "ex04_channel_ring": ["channel_ring.png", "vtk/channel_ring.pvd", "vtk/channel_ring_00000.vtu", "vtk/walls.vtu"],
    "ex05_transit": ["transit.gif", "transit_last.png", "vtk/channel.pvd", "vtk/channel_00000.vtu", "vtk/walls.vtu"],
}


def test_every_example_is_listed_here():
    assert sorted(p.stem for p in EXAMPLES.glob("ex*.py")) == sorted(OUTPUTS)


@pytest.mark.parametrize("name", sorted(OUTPUTS))
def test_example_runs_quick_and_writes_its_output(name, tmp_path):
    out = tmp_path / (f"{name}.png" if OUTPUTS[name] == ["."] else name)
    # One BLAS thread: the suite runs two workers on two cores.
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    done = subprocess.run([sys.executable, str(EXAMPLES / f"{name}.py"), "--quick", "--out", str(out)],
                          capture_output=True, text=True, env=env, cwd=tmp_path, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "wrote" in done.stdout
    for relative in OUTPUTS[name]:
        path = out / relative if relative != "." else out
        assert path.is_file() and path.stat().st_size > 0, path


def test_each_example_states_its_physics_with_equations():
    # The scikit-fem convention: the docstring is the example's text, the equations in it.
    for path in EXAMPLES.glob("ex*.py"):
        doc = path.read_text().split('"""')[1]
        assert ".. math::" in doc and "Eq" in doc and "--quick" in doc, path.name
