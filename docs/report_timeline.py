"""The cold report's schedule: which process used the cores when (``docs/benchmarks.md``).

Run from a fresh clone after ``make setup``::

    python docs/report_timeline.py OUT

It runs ``make report`` with a hook (a ``sitecustomize`` on ``PYTHONPATH``) that
logs each section's start and end in the report's process and each task of the
transit pool in its worker (wall and CPU time, the run's main parameters), and
samples every process's CPU time each 5 s with ``ps``.  ``OUT`` gets
``timeline.txt`` (the hook's lines), ``samples.txt`` and ``report.out``; the
script prints the cores in use per minute, each section's span and the CPU of
the report's process and of the pool's tasks.  The hook changes no number: it
wraps ``comparisons.studies.channel._run`` and
``comparisons.progress.ReportProgress.begin``/``end``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

HOOK = '''
import builtins, os, sys, time
LOG = os.environ["PVCELL_TIMELOG"]
def _log(*parts):
    with open(LOG, "a") as fh:
        fh.write(" ".join(str(p) for p in parts) + "\\n")
_import, _done = builtins.__import__, set()
def _hook(name, *a, **k):
    module = _import(name, *a, **k)
    channel = sys.modules.get("comparisons.studies.channel")
    if "run" not in _done and channel is not None and hasattr(channel, "_run"):
        _done.add("run")
        def _run(p, frames=False, _orig=channel._run):
            t0, c0 = time.time(), time.process_time()
            try:
                return _orig(p, frames)
            finally:
                _log("TASK", os.getpid(), f"{t0:.2f}", f"{time.time():.2f}", f"{time.process_time() - c0:.2f}",
                     p.integrator, p.pressure_drop, p.relaxation_time, p.mesh_size, p.wall_spacing)
        _run.__module__, _run.__qualname__ = channel.__name__, "_run"  # pickled by reference, as before
        channel._run = _run
    progress = sys.modules.get("comparisons.progress")
    if "progress" not in _done and progress is not None and hasattr(progress, "ReportProgress"):
        _done.add("progress")
        cls = progress.ReportProgress
        def begin(self, name, title, _orig=cls.begin):
            _log("BEGIN", os.getpid(), f"{time.time():.2f}", f"{time.process_time():.2f}", name)
            return _orig(self, name, title)
        def end(self, _orig=cls.end):
            _log("END", os.getpid(), f"{time.time():.2f}", f"{time.process_time():.2f}")
            return _orig(self)
        cls.begin, cls.end = begin, end
    return module
builtins.__import__ = _hook
'''


def _sample(path: Path, stop: subprocess.Popen) -> None:
    with path.open("w") as out:
        while stop.poll() is None:
            listing = subprocess.run(["ps", "-eo", "pid,ppid,cputimes,args", "--no-headers"],
                                     capture_output=True, text=True).stdout
            out.write(f"T {time.time():.1f}\n")
            out.writelines(line[:120] + "\n" for line in listing.splitlines()
                           if "pvcell report" in line or "multiprocessing" in line)
            out.flush()
            time.sleep(5.0)


def summary(folder: Path) -> None:
    """Cores in use per minute, the sections' spans and the CPU totals."""
    samples, current = [], None
    for line in (folder / "samples.txt").read_text().splitlines():
        parts = line.split()
        if parts[0] == "T":
            current = (float(parts[1]), {})
            samples.append(current)
        elif current is not None and parts[0].isdigit():
            current[1][int(parts[0])] = int(parts[2])
    start = samples[0][0]
    previous = samples[0]
    for sample in samples[1:]:
        if sample[0] - previous[0] >= 60.0 or sample is samples[-1]:
            used = sum(c - previous[1].get(pid, 0) for pid, c in sample[1].items())
            print(f"{previous[0] - start:6.0f}-{sample[0] - start:6.0f} s: {used / (sample[0] - previous[0]):.2f} cores")
            previous = sample
    tasks, begun = 0.0, None
    for line in (folder / "timeline.txt").read_text().splitlines():
        parts = line.split()
        if parts[0] == "TASK":
            tasks += float(parts[4])
        elif parts[0] == "BEGIN":
            begun = (parts[4], float(parts[2]) - start, float(parts[3]))
        elif parts[0] == "END" and begun:
            print(f"section {begun[0]:16s} {begun[1]:6.0f}-{float(parts[2]) - start:6.0f} s, "
                  f"its process's CPU {float(parts[3]) - begun[2]:6.0f} s")
    print(f"the pool's tasks: {tasks:.0f} s of CPU")


def main(folder: Path) -> int:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "hook").mkdir(exist_ok=True)
    (folder / "hook" / "sitecustomize.py").write_text(HOOK)
    for name in ("timeline.txt",):
        (folder / name).unlink(missing_ok=True)
    env = dict(os.environ, PVCELL_TIMELOG=str(folder / "timeline.txt"),
               PYTHONPATH=str(folder / "hook") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    with (folder / "report.out").open("w") as out:
        report = subprocess.Popen(["/usr/bin/time", "-v", "make", "report"], stdout=out, stderr=subprocess.STDOUT,
                                  env=env)
        _sample(folder / "samples.txt", report)
    summary(folder)
    return report.returncode


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python docs/report_timeline.py OUT")
    sys.exit(main(Path(sys.argv[1])))
