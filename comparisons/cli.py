"""The ``pvcell`` command line.

``pvcell scenes`` lists the registered scenes and their parameters,
``pvcell run`` runs one scene with one method and writes the result contract
(README, "Result contract"), ``pvcell report`` writes the verification report
(reusing cached results unless ``--fresh``), ``pvcell sweep`` runs a grid of
parameter sets on a process pool or a Dask cluster (:mod:`comparisons.sweep`),
``pvcell bench`` times the benchmark settings (:mod:`comparisons.bench`).

Exit codes: 0 success, 1 numerical failure during a run, 2 bad input (always
detected before any work starts).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Sequence

from comparisons.params import InputError, fields, nearest, parse_assignments, read_config, resolve
from comparisons.registry import SCENES, NumericalFailure


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit code 2
        sys.stderr.write(f"pvcell: error: {message}\n")
        sys.exit(2)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="pvcell", description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    commands.add_parser("scenes", help="list scenes, their methods and parameters")

    run = commands.add_parser("run", help="run one scene with one method")
    run.add_argument("scene")
    run.add_argument("--method", help="method (default: the scene's first)")
    run.add_argument("--set", dest="assignments", action="append", default=[], metavar="KEY=VALUE",
                     help="override one parameter (repeatable)")
    run.add_argument("--config", help="TOML file of parameter values, applied before --set")
    run.add_argument("--out", help="output folder (default runs/SCENE-METHOD)")
    run.add_argument("--no-vtk", action="store_true", help="do not write the VTK series")
    run.add_argument("--quiet", action="store_true", help="no progress bar, no summary")

    report = commands.add_parser("report", help="write the verification report")
    report.add_argument("--out", default="report", help="report folder (default: report)")
    report.add_argument("--quick", action="store_true", help="coarse settings, for the test suite")
    report.add_argument("--quiet", action="store_true", help="no progress on stderr")
    report.add_argument("--fresh", action="store_true",
                        help="recompute every result instead of reusing the cache's")
    report.add_argument("--cache", default=".pvcell-cache",
                        help="folder of reusable results, keyed by scene, parameters and code version "
                             "(default: .pvcell-cache); 'none' disables it")

    bench = commands.add_parser("bench", help="time the benchmark settings against their targets")
    bench.add_argument("--only", action="append", metavar="NAME", help="run only this benchmark (repeatable)")
    bench.add_argument("--repeat", type=int, default=5, help="timed runs per benchmark (default 5)")
    bench.add_argument("--json", help="also write the measurements to this JSON file")

    sweep = commands.add_parser("sweep", help="run a scene over a grid of parameters, gather one table")
    sweep.add_argument("scene")
    sweep.add_argument("--method", help="method (default: the scene's first)")
    sweep.add_argument("--grid", dest="grids", action="append", default=[], metavar="KEY=V1,V2,...",
                       help="values of one parameter (repeatable: the sweep is their Cartesian product)")
    sweep.add_argument("--set", dest="assignments", action="append", default=[], metavar="KEY=VALUE",
                       help="fix one parameter for every point (repeatable)")
    where = sweep.add_mutually_exclusive_group()
    where.add_argument("--jobs", type=int, help="local worker processes (default: the machine's cores)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on the Dask cluster at this address (tcp://host:port) instead")
    sweep.add_argument("--out", required=True, help="sweep folder (points/, sweep.csv, convergence.csv)")
    sweep.add_argument("--fresh", action="store_true", help="recompute every point, finished or failed")
    return parser


def _list_scenes() -> None:
    for scene in SCENES.values():
        print(f"{scene.name}: {scene.summary}")
        print(f"  methods: {', '.join(scene.methods)}")
        for name, spec in fields(scene.params).items():
            meta = spec.metadata
            unit = f" [{meta['unit']}]" if meta["unit"] else ""
            only = f" ({', '.join(meta['methods'])} only)" if meta["methods"] else ""
            choices = f" one of {', '.join(meta['choices'])};" if meta["choices"] else ""
            print(f"  {name} = {spec.default!r}{unit}:{choices} {meta['doc']}{only}")
        print()


def _check_writable(out: Path) -> None:
    """Reject an output folder that could not be created, before any work starts."""
    if out.exists() and not out.is_dir():
        raise InputError(f"--out '{out}' exists and is not a folder")
    ancestor = out.absolute().parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir() or not os.access(ancestor, os.W_OK | os.X_OK):
        raise InputError(f"--out '{out}' cannot be created: '{ancestor}' is not a writable folder")


def _run(args: argparse.Namespace) -> int:
    from comparisons.output import result_document, write_run

    if args.scene not in SCENES:
        raise InputError(f"unknown scene '{args.scene}'{nearest(args.scene, SCENES)}; see 'pvcell scenes'")
    scene = SCENES[args.scene]
    method = args.method or next(iter(scene.methods))
    if method not in scene.methods:
        raise InputError(
            f"unknown method '{method}' for scene '{scene.name}'{nearest(method, scene.methods)}; "
            f"available: {', '.join(scene.methods)}"
        )
    config = read_config(args.config) if args.config else {}
    params = resolve(scene.params, method, config, parse_assignments(args.assignments), scene=scene.name)
    out = Path(args.out or f"runs/{scene.name}-{method}")
    _check_writable(out)

    from tqdm import tqdm

    t_end = getattr(params, "t_end", None)
    # A steady scene (no t_end) has nothing to count: show the elapsed time only.
    layout = "{l_bar}{bar}| t={n:.4g}/{total:.4g} [{elapsed}<{remaining}]" if t_end else "{desc}: {elapsed}"
    with tqdm(total=t_end, desc=f"{scene.name}/{method}", unit="t", delay=2.0, disable=args.quiet,
              bar_format=layout) as bar:

        def progress(t: float) -> None:
            bar.update(t - bar.n)

        start = time.perf_counter()
        try:
            result = scene.methods[method](params, frames=not args.no_vtk, progress=progress)
        except NumericalFailure as failure:
            last = getattr(failure, "last_state", None)
            if last is not None:
                from comparisons.output import write_failure

                saved = write_failure(out, str(failure), last)
                raise NumericalFailure(f"{failure} (last accepted state saved in {saved})") from failure
            raise
        wall = time.perf_counter() - start
    document = result_document(scene.name, method, params, result, wall)
    write_run(out, document, result, write_vtk=not args.no_vtk)
    if not args.quiet:
        errors = ", ".join(f"{k} = {v:.3e}" for k, v in result.errors.items()) or "none measured"
        print(f"{scene.name}/{method}: {result.n_steps} steps in {wall:.3g} s; errors: {errors}; wrote {out}")
    return 0


def _bench(args: argparse.Namespace) -> int:
    from comparisons.bench import format_rows, run_benchmarks

    if args.json:
        _check_writable(Path(args.json).absolute().parent)
    rows, ratios = run_benchmarks(args.only, args.repeat)
    print(format_rows(rows, ratios))
    if args.json:
        import json

        from comparisons.output import to_json, version

        document = to_json({"version": version(), "benchmarks": rows, "ratios": ratios})
        Path(args.json).write_text(json.dumps(document, indent=2) + "\n")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from comparisons import sweep

    # Everything is checked (every grid point resolved, the folder, the cluster) before any run.
    fixed = parse_assignments(args.assignments)
    plan = sweep.plan_sweep(args.scene, args.method, sweep.parse_grids(args.grids, fixed), fixed)
    jobs = sweep.default_jobs() if args.jobs is None else args.jobs
    if jobs < 1:
        raise InputError(f"--jobs must be at least 1, got {jobs}")
    out = Path(args.out)
    _check_writable(out)
    client = sweep.connect(args.scheduler) if args.scheduler else None
    make_executor = (lambda n: client.get_executor()) if client is not None else sweep.local_executor(jobs)
    try:
        return sweep.sweep(plan, out, make_executor, fresh=args.fresh)
    except KeyboardInterrupt:
        sys.stderr.write(f"pvcell: interrupted; the finished points are in {out / 'points'}, "
                         f"and the same command resumes from them\n")
        return 130
    finally:
        if client is not None:
            client.close()


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pvcell`` console script."""
    import comparisons.scenes  # noqa: F401  (registers the scenes)

    args = _parser().parse_args(argv)
    try:
        if args.command == "scenes":
            _list_scenes()
            return 0
        if args.command == "run":
            return _run(args)
        if args.command == "bench":
            return _bench(args)
        if args.command == "sweep":
            return _sweep(args)
        if args.command == "report":
            from comparisons.report import write_report

            out = Path(args.out)
            _check_writable(out)
            cache = None if args.cache == "none" else Path(args.cache)
            if cache is not None:
                _check_writable(cache)
            write_report(out, quick=args.quick, cache=cache, fresh=args.fresh, progress=not args.quiet)
            return 0
    except InputError as error:
        sys.stderr.write(f"pvcell: error: {error}\n")
        return 2
    except NumericalFailure as error:
        sys.stderr.write(f"pvcell: numerical failure: {error}\n")
        return 1
    return 2


if __name__ == "__main__":
    sys.exit(main())
