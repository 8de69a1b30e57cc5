"""SIGINT and SIGTERM part way through run, report and sweep; two runs writing one folder at once.

Each test starts ``pvcell`` as a subprocess, waits until it is visibly at
work (its progress bar, or its temporary folder, has appeared) and sends the
signal.  The command must exit with 128 + the signal and one line, leave no
temporary sibling folder, and keep the older result in its folder.
"""

import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import meshio
import numpy as np
import pytest

CLI = [sys.executable, "-m", "comparisons"]
CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}


def _start(args, cwd: Path) -> tuple[subprocess.Popen, Path]:
    err = cwd / "stderr.txt"
    process = subprocess.Popen([*CLI, *args], cwd=cwd, stdout=(cwd / "stdout.txt").open("w"),
                               stderr=err.open("w"))
    return process, err


def _wait_for(condition, process: subprocess.Popen, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert process.poll() is None, "the command ended before it could be interrupted"
        assert time.monotonic() < deadline, "the command never got to work"
        time.sleep(0.05)


def _finish(process: subprocess.Popen, signum: int, err: Path) -> list[str]:
    process.send_signal(signum)
    try:
        code = process.wait(timeout=60)
    except subprocess.TimeoutExpired:
        process.kill()
        raise
    text = err.read_text()
    assert code == CODES[signum], text
    assert "Traceback" not in text
    # Only the progress bar (carriage-return updates) may precede the message.
    lines = [line for line in text.replace("\r", "\n").split("\n") if line.startswith("pvcell:")]
    assert len(lines) == 1 and lines[0].startswith(f"pvcell: interrupted ({signal.Signals(signum).name})"), text
    return lines


def _old_result(folder: Path) -> None:
    folder.mkdir()
    (folder / "result.json").write_text('{"old": true}\n')


def _siblings(root: Path) -> list[str]:
    return sorted(p.name for p in root.iterdir() if p.name.startswith("."))


@pytest.fixture(autouse=True)
def _no_limit_on_threads(monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "1")


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_run_interrupted_while_computing_keeps_the_older_result(signum, tmp_path):
    _old_result(tmp_path / "r")
    # Half a minute of stepping or more; the progress bar shows after 2 s of it.
    process, err = _start(["run", "shear", "--set", "dt=2e-5", "--no-vtk", "--out", "r"], tmp_path)
    _wait_for(lambda: "shear/lagrangian" in err.read_text(), process)
    _finish(process, signum, err)
    assert (tmp_path / "r" / "result.json").read_text() == '{"old": true}\n'
    assert sorted(p.name for p in (tmp_path / "r").iterdir()) == ["result.json"]
    assert _siblings(tmp_path) == []


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_run_interrupted_while_writing_leaves_no_temporary_folder(signum, tmp_path):
    _old_result(tmp_path / "r")
    # 2,501 VTK frames: seconds of writing into the temporary sibling.
    process, err = _start(["run", "shear", "--set", "t_end=2.5", "--set", "dt=1e-3", "--set", "output_dt=1e-3",
                           "--quiet", "--out", "r"], tmp_path)
    _wait_for(lambda: any(p.name.endswith(".partial") for p in tmp_path.iterdir()), process)
    _finish(process, signum, err)
    assert (tmp_path / "r" / "result.json").read_text() == '{"old": true}\n'
    assert _siblings(tmp_path) == []


def _swallowed_by_a_c_callback(signum: int) -> None:
    """Send ``signum`` to this process from inside a ctypes callback, which swallows what the
    handler raises (Python reports it through ``sys.unraisablehook`` and goes on), as llvmlite's
    object-cache callback does while numba compiles."""
    import ctypes

    ctypes.CFUNCTYPE(None)(lambda: signal.raise_signal(signum))()


def test_an_interrupt_swallowed_by_a_c_callback_is_raised_again_and_not_printed():
    from comparisons import interrupts

    seen = []
    hook, sys.unraisablehook = sys.unraisablehook, seen.append
    try:
        with pytest.raises(interrupts.Interrupted) as raised:
            with interrupts.handling():
                _swallowed_by_a_c_callback(signal.SIGINT)
                # Python went on after the callback: only a later check finds the interrupt.
                with pytest.raises(interrupts.Interrupted):
                    interrupts.check()
                interrupts.exit_code(KeyboardInterrupt())  # handled: forgotten
                interrupts.check()
                _swallowed_by_a_c_callback(signal.SIGTERM)
        assert raised.value.signum == signal.SIGTERM  # raised again as the block ends
    finally:
        sys.unraisablehook = hook
    assert seen == []  # the swallowed interrupts printed no "Exception ignored" traceback
    interrupts.check()  # nothing kept once out of handling()


def test_an_interrupt_that_an_extension_turned_into_another_error_is_still_the_interrupt():
    from comparisons import interrupts

    with pytest.raises(interrupts.Interrupted) as raised:
        with interrupts.handling():
            try:
                signal.raise_signal(signal.SIGINT)
            except interrupts.Interrupted as error:  # what a C extension's module init does with it
                raise ImportError("initialization failed") from error
    assert raised.value.signum == signal.SIGINT
    assert isinstance(raised.value.__cause__, ImportError)
    # An error with no interrupt behind it stays itself.
    with pytest.raises(ImportError):
        with interrupts.handling():
            raise ImportError("a missing module")


#: When, after comparisons.launch has installed its handler, the launch test sends SIGINT (s): while
#: the interpreter imports numpy, scipy, scikit-fem and the scenes (the first second), and as the
#: report starts.  Before comparisons.launch installed the handler ahead of those imports, 0.5 and
#: 1.0 s ended in Python's KeyboardInterrupt traceback, raised from inside an import, with exit -2.
LAUNCH = (0.05, 0.2, 0.5, 1.0, 2.0)


def _catches_sigterm(pid: int) -> bool:
    """Whether the process has its own SIGTERM handler (Linux's ``SigCgt`` mask): the interpreter
    installs none, comparisons.launch's first statement does, so this is the instant the program's
    own code has taken the signals over.  Before it the interpreter is still starting (runpy finding
    the package), where a SIGINT is Python's own KeyboardInterrupt: on a loaded machine that start
    took longer than a fixed 0.05 s after the launch (a CI run's exit -2 from runpy)."""
    status = Path(f"/proc/{pid}/status")
    if not status.exists():
        return True  # no /proc: the delay counts from the launch
    caught = next(line for line in status.read_text().splitlines() if line.startswith("SigCgt:"))
    return bool(int(caught.split()[1], 16) >> (signal.SIGTERM - 1) & 1)


@pytest.mark.parametrize("delay", LAUNCH)
def test_a_report_interrupted_from_its_first_instant_exits_130_with_the_message_last(delay, tmp_path):
    process, err = _start(["report", "--quick", "--cache", "none", "--out", "R"], tmp_path)
    deadline = time.monotonic() + 30.0
    while not _catches_sigterm(process.pid):
        assert process.poll() is None and time.monotonic() < deadline, "the handler was never installed"
        time.sleep(0.001)
    time.sleep(delay)
    assert process.poll() is None, "the report ended before the delay"
    _finish(process, signal.SIGINT, err)
    # The message is the last thing on stderr: no progress bar's refresh after it.
    text = err.read_text()
    last = [line for line in text.replace("\r", "\n").split("\n") if line.strip()][-1]
    assert last.startswith("pvcell: interrupted (SIGINT)"), text
    assert not (tmp_path / "R").exists() and _siblings(tmp_path) == []


#: When, after the report's temporary folder appears, the early-interrupt test sends SIGINT (s):
#: spread over the first section's first run and its first pictures, where VTK loads its
#: rendering modules (comparisons.pictures.off_screen).  Before those loads were held back from
#: interrupts, 3 of 18 tries between 0.9 and 1.1 s ended with SIGSEGV and 2 with exit 1.
#: 3.5 to 4.5 s: about when numba compiles, where a SIGINT was swallowed (WHOLE_RUN).
EARLY = (0.0, 0.3, 0.6, 0.8, 0.9, 0.95, 1.0, 1.05, 1.1, 1.5, 3.5, 3.8, 4.1, 4.5)


def _interrupt_a_cold_quick_report(delay: float, tmp_path: Path) -> None:
    """SIGINT ``delay`` s after a cold quick report's temporary folder appears: exit 130 with the
    one-line message (:func:`_finish`), the older report kept whole and nothing left beside it."""
    (tmp_path / "R").mkdir()
    (tmp_path / "R" / "README.md").write_text("old report\n")
    process, err = _start(["report", "--quick", "--cache", "none", "--out", "R"], tmp_path)
    _wait_for(lambda: any(p.name.endswith(".partial") for p in tmp_path.iterdir()), process)
    time.sleep(delay)
    assert process.poll() is None, "the report ended before the delay"
    _finish(process, signal.SIGINT, err)
    assert (tmp_path / "R" / "README.md").read_text() == "old report\n"
    assert sorted(p.name for p in (tmp_path / "R").iterdir()) == ["README.md"]
    assert _siblings(tmp_path) == []


@pytest.mark.parametrize("delay", EARLY)
def test_a_report_interrupted_during_its_first_run_keeps_the_older_report(delay, tmp_path):
    _interrupt_a_cold_quick_report(delay, tmp_path)


#: Where in a cold quick report the whole-run test sends SIGINT, as fractions of its length
#: (measured by :func:`quick_report_seconds`): twenty, evenly over the whole run (its sections in
#: order: the expansion, shear, linear expansion and relaxation studies, the channel's flow, the
#: closed membrane, the cell in the channel, the free cell, Fig. 9's readings and the failures).
#: One SIGINT in 6 between 6.5 and 7.2 s after launch was lost: it came while numba compiled,
#: inside llvmlite's ctypes callback, which swallowed it, and the report ran to its end with exit
#: 0 (comparisons.interrupts).  Before the fix, 1 of the first 2 tries at 6.5-6.6 s was lost.
#: Fixed delays do not do: the report took 60 s on an idle machine and 190 s on a loaded one.
WHOLE_RUN = tuple((k + 0.5) / 20 for k in range(20))
WHOLE_RUN_ENABLED = bool(os.environ.get("PVCELL_INTERRUPT_WHOLE_RUN"))


@pytest.fixture(scope="module")
def quick_report_seconds(tmp_path_factory) -> float:
    """How long a cold quick report runs after its temporary folder appears: the second of two
    runs, the first having filled numba's on-disk cache as every later try finds it."""
    for _ in range(2):
        root = tmp_path_factory.mktemp("whole-run")
        process, _ = _start(["report", "--quick", "--cache", "none", "--out", "R"], root)
        _wait_for(lambda: any(p.name.endswith(".partial") for p in root.iterdir()), process)
        start = time.monotonic()
        assert process.wait(timeout=1200) == 0
        seconds = time.monotonic() - start
    return seconds


@pytest.mark.skipif(not WHOLE_RUN_ENABLED,
                    reason="twenty cold quick reports cut short, about 20 min: set PVCELL_INTERRUPT_WHOLE_RUN=1")
@pytest.mark.parametrize("fraction", WHOLE_RUN)
def test_a_report_interrupted_anywhere_in_its_run_exits_130_and_keeps_the_older_report(
        fraction, quick_report_seconds, tmp_path):
    # 0.9: a margin for the run-to-run spread of the report's length, so the last try lands inside it.
    _interrupt_a_cold_quick_report(0.9 * fraction * quick_report_seconds, tmp_path)


#: Where in a cold quick report the in-suite whole-run test sends SIGINT: at the start of the
#: section 0.1 and 0.3 of the way through the report's sections in order (shear, the three
#: relaxations), recognised by that section's progress bar appearing on stderr
#: (:meth:`comparisons.progress.ReportProgress.begin`).  An event of the report's own, not a
#: time: the timed fractions above need two timing runs first, and a loaded machine stretched a
#: report from 60 s to 190 s, so a fraction of one run's length can land after another's end.
#: Not later: at 0.875 (the converged section) the last start alone took 129 s and the suite
#: 14:24 of its 15 min on a fresh clone; at 0.7 (the free cell) 127-150 s on a machine that ran
#: the suite in 15:02-15:31 with it; at 0.5 (the film) 107-117 s, the suite 15:45 with it on a
#: fresh clone.  The opt-in timed fractions reach the end.
SECTION_POINTS = (0.1, 0.3)


def _section_at(fraction: float) -> str:
    """The progress bar's label of the section ``fraction`` of the way through the report."""
    import comparisons.studies  # noqa: F401  (registers the sections)
    from comparisons.reporting import SECTIONS

    ordered = sorted(SECTIONS.values(), key=lambda s: s.order)
    return ordered[int(fraction * len(ordered))].title.split(" (")[0]


@pytest.mark.parametrize("fraction", SECTION_POINTS)
def test_a_report_interrupted_as_a_later_section_starts_exits_130_and_keeps_the_older_report(
        fraction, tmp_path):
    label = _section_at(fraction)
    (tmp_path / "R").mkdir()
    (tmp_path / "R" / "README.md").write_text("old report\n")
    process, err = _start(["report", "--quick", "--cache", "none", "--out", "R"], tmp_path)

    def started() -> bool:
        lines = err.read_text().replace("\r", "\n").split("\n")
        return any(line.startswith(f"{label}: ") for line in lines)

    # 900 s: a cold quick report takes about a minute alone and three on a loaded machine.
    _wait_for(started, process, timeout=900.0)
    _finish(process, signal.SIGINT, err)
    assert (tmp_path / "R" / "README.md").read_text() == "old report\n"
    assert sorted(p.name for p in (tmp_path / "R").iterdir()) == ["README.md"]
    assert _siblings(tmp_path) == []


def test_a_report_interrupted_inside_a_section_keeps_the_older_report(tmp_path):
    (tmp_path / "R").mkdir()
    (tmp_path / "R" / "README.md").write_text("old report\n")
    process, err = _start(["report", "--quick", "--cache", "none", "--out", "R"], tmp_path)
    # Inside a section, once its first run is done (the progress bar says so).
    _wait_for(lambda: re.search(r"done [1-9]", err.read_text()) is not None, process)
    _finish(process, signal.SIGINT, err)
    assert (tmp_path / "R" / "README.md").read_text() == "old report\n"
    assert sorted(p.name for p in (tmp_path / "R").iterdir()) == ["README.md"]
    assert _siblings(tmp_path) == []


def test_a_sweep_interrupted_keeps_its_tables_and_leaves_no_temporary_file(tmp_path):
    out = tmp_path / "S"
    (out / "points").mkdir(parents=True)
    (out / "sweep.csv").write_text("old table\n")
    process, err = _start(["sweep", "shear", "--grid", "dt=2e-6,3e-6", "--jobs", "1", "--out", "S"], tmp_path)
    _wait_for(lambda: "2 points, 2 new" in (tmp_path / "stdout.txt").read_text(), process)
    time.sleep(1.0)  # the worker is computing
    _finish(process, signal.SIGTERM, err)
    assert (out / "sweep.csv").read_text() == "old table\n"
    assert [p.name for p in out.rglob(".*")] == []


# ``pvcell run`` with its frames' writer followed by a two-phase barrier in the staging folder:
# each run, its frames written, waits for the other's, counts the staging siblings both then
# hold, and waits for the other's count.  Without it the two runs' writing phases (about a
# tenth of their five seconds) overlap only by chance.  ``delay`` orders the swaps: the later
# one replaces a complete folder holding more frames than its own, which shows any merge.
_STAGED_RUN = textwrap.dedent("""
    import sys
    import time
    from pathlib import Path

    from comparisons import cli, vtk

    barrier, token, delay = Path(sys.argv[1]), sys.argv[2], float(sys.argv[3])
    write_series = vtk.write_series

    def wait_for(prefix):
        deadline = time.monotonic() + 120.0
        while len(list(barrier.glob(prefix + "*"))) < 2:
            assert time.monotonic() < deadline, "the other run never reached its swap"
            time.sleep(0.01)

    def write_then_wait(frames, folder, name):
        write_series(frames, folder, name)
        (barrier / f"staged-{token}").touch()
        wait_for("staged-")
        staging = sorted(p.name for p in Path.cwd().iterdir() if p.name.endswith(".partial"))
        (barrier / f"seen-{token}").write_text(" ".join(staging))
        wait_for("seen-")
        time.sleep(delay)

    vtk.write_series = write_then_wait
    sys.exit(cli.main(sys.argv[4:]))
""")


def test_two_runs_to_one_folder_end_with_one_whole_result(tmp_path):
    barrier = tmp_path / "barrier"
    barrier.mkdir()
    work = tmp_path / "work"
    work.mkdir()
    # Two runs told apart by gamma (their stress differs by a factor of two) and by their number
    # of frames (51 and 31).
    settings = {0.5: ("0.5", 0.0), 0.25: ("0.3", 0.5)}
    runs = [subprocess.Popen([sys.executable, "-c", _STAGED_RUN, str(barrier), str(gamma), str(delay),
                              "run", "shear", "--set", f"t_end={t_end}", "--set", "dt=0.01",
                              "--set", f"gamma={gamma}", "--quiet", "--out", "r"], cwd=work, stderr=subprocess.PIPE)
            for gamma, (t_end, delay) in settings.items()]
    for process in runs:
        assert process.wait(timeout=120) == 0, process.stderr.read().decode()[-2000:]
    # Both were writing at once: each saw two staging folders before either swapped.
    for gamma in settings:
        assert len((barrier / f"seen-{gamma}").read_text().split()) == 2
    document = json.loads((work / "r" / "result.json").read_text())
    t = np.array(document["series"]["t"])
    frames = sorted((work / "r" / "vtk").glob("shear_*.vtu"))
    assert document["params"]["gamma"] in settings
    assert len(frames) == len(t) == round(float(settings[document["params"]["gamma"]][0]) / 0.01) + 1
    pvd = (work / "r" / "vtk" / "shear.pvd").read_text()
    assert all(f.name in pvd for f in frames)
    np.testing.assert_allclose([float(v) for v in re.findall(r'timestep="([^"]+)"', pvd)], t, rtol=0, atol=1e-12)
    # Every frame from the run that wrote result.json: the homogeneous shear's stress is the same
    # in every triangle to round-off, so each frame's mean σ12 is the run's recorded (area-weighted)
    # mean; the other run's is half or twice it.
    for k, frame in enumerate(frames):
        sigma12 = meshio.read(frame).cell_data["cauchy_stress"][0][:, 1]
        np.testing.assert_allclose(sigma12.mean(), document["series"]["sigma12"][k], rtol=1e-9, atol=1e-15,
                                   err_msg=frame.name)
    assert sorted(p.name for p in work.iterdir()) == ["r"]


# Three processes swapping their folders onto one ``out`` as fast as they can: without the
# lock, one renames the other's folder away between its two renames (or onto a non-empty
# folder) and fails; with it, every swap succeeds and the folder is always one writer's.
_SWAPPER = textwrap.dedent("""
    import sys
    import time
    from pathlib import Path
    from comparisons.output import atomic_folder

    token, out, start = sys.argv[1], Path(sys.argv[2]), float(sys.argv[3])
    time.sleep(max(0.0, start - time.time()))  # both at once, after their imports
    for i in range(400):
        with atomic_folder(out) as staging:
            for name in ("a", "b", "c"):
                (staging / name).write_text(f"{token} {i}")
""")


def test_concurrent_swaps_onto_one_folder_never_fail_or_mix(tmp_path):
    out = tmp_path / "out"
    start = str(time.time() + 6.0)
    swappers = [subprocess.Popen([sys.executable, "-c", _SWAPPER, token, str(out), start], stderr=subprocess.PIPE)
                for token in ("first", "second", "third")]
    for process in swappers:
        assert process.wait(timeout=120) == 0, process.stderr.read().decode()[-2000:]
    contents = {(out / name).read_text() for name in ("a", "b", "c")}
    assert len(contents) == 1 and contents.pop().endswith(" 399")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
