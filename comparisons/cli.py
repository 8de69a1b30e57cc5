"""The ``pvcell`` command line.

``pvcell scenes`` lists the registered scenes and their parameters,
``pvcell run`` runs one scene with one method and writes the result contract
(``docs/result-contract.md``), ``pvcell report`` writes the verification report
(reusing cached results unless ``--fresh``; with ``--readme`` it also copies
the summary of claims into the README's marked block, as ``make report``
does), ``pvcell sweep`` runs a grid of
parameter sets on a process pool or a Dask cluster (:mod:`comparisons.sweep`),
``pvcell bench`` times the benchmark settings (:mod:`comparisons.bench`).

Exit codes: 0 success, 1 numerical failure during a run, 2 bad input (detected
before any work starts, the cost guard's predictions included; an input
that gmsh or the memory turns down during the run is named the same way),
3 any other error (:data:`EXIT_ERROR`: a bug, a library's error, a full
disk; its result is never cached, and a sweep reruns its point), 130 and
143 for SIGINT and SIGTERM.  Every error is one line on stderr; ``--debug``
adds the traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path
from typing import Sequence

from comparisons import guard, interrupts
from comparisons.params import InputError, fields, nearest, parse_assignments, read_config, resolve
from comparisons.registry import EXIT_ERROR, SCENES, NumericalFailure


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit code 2
        sys.stderr.write(f"pvcell: error: {message}\n")
        sys.exit(2)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="pvcell", description=__doc__.split("\n\n")[0])
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", help="show the traceback of an error")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    commands.add_parser("scenes", help="list scenes, their methods and parameters", parents=[common])

    run = commands.add_parser("run", help="run one scene with one method", parents=[common])
    run.add_argument("scene")
    run.add_argument("--method", help="method (default: the scene's first)")
    run.add_argument("--set", dest="assignments", action="append", default=[], metavar="KEY=VALUE",
                     help="override one parameter (repeatable)")
    run.add_argument("--config", help="TOML file of parameter values, applied before --set")
    run.add_argument("--out", help="output folder (default runs/SCENE-METHOD)")
    run.add_argument("--no-vtk", action="store_true", help="do not write the VTK series")
    run.add_argument("--quiet", action="store_true", help="no progress bar, no summary")

    report = commands.add_parser("report", help="write the verification report", parents=[common])
    report.add_argument("--out", default="report", help="report folder (default: report)")
    report.add_argument("--quick", action="store_true", help="coarse settings, for the test suite")
    report.add_argument("--quiet", action="store_true", help="no progress on stderr")
    report.add_argument("--fresh", action="store_true",
                        help="recompute every result instead of reusing the cache's")
    report.add_argument("--cache", default=".pvcell-cache",
                        help="folder of reusable results, keyed by scene, parameters, code version and the "
                             "numerical dependencies' versions "
                             "(default: .pvcell-cache); 'none' disables it")
    report.add_argument("--readme", metavar="FILE",
                        help="also copy the report's summary table of claims into FILE, between its "
                             "claims:start and claims:end markers (make report passes README.md)")

    bench = commands.add_parser("bench", help="time the benchmark settings against their targets", parents=[common])
    bench.add_argument("--only", action="append", metavar="NAME", help="run only this benchmark (repeatable)")
    bench.add_argument("--repeat", type=int, default=5, help="timed runs per benchmark (default 5)")
    bench.add_argument("--json", help="also write the measurements to this JSON file")
    bench.add_argument("--markdown", action="store_true",
                       help="print the measurements as Markdown tables (for docs/benchmarks.md)")

    sweep = commands.add_parser("sweep", help="run a scene over a grid of parameters, gather one table",
                                parents=[common])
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
    sweep.add_argument("--bisect", metavar="KEY=LOWER,UPPER",
                       help="instead of a grid: the largest KEY at which the cell does not pass by t_end, by "
                            "bisection from a lower end that does not pass to an upper end that does "
                            "(channel; comparisons.bisection)")
    sweep.add_argument("--tolerance", type=float, default=0.01,
                       help="with --bisect: stop when the bracket is narrower than this share of its upper "
                            "end (default 0.01)")
    sweep.add_argument("--out", required=True, help="sweep folder (points/, sweep.csv, convergence.csv)")
    sweep.add_argument("--fresh", action="store_true", help="recompute every point, finished or failed")
    sweep.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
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
    print("cost guard (every scene; comparisons.guard): a run predicted past a limit stops before it starts")
    for name, spec in fields(guard.GuardLimits).items():
        print(f"  {name} = {spec.default!r}: {spec.metadata['doc']}")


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
    layers, limits = guard.split_limits(config, parse_assignments(args.assignments))
    args.overrides = {k: v for layer in layers for k, v in layer.items()}
    check = guard.hook(scene.name, method, guard.limits_from(limits), frames=not args.no_vtk)
    params = resolve(scene.params, method, *layers, scene=scene.name, check=check)
    out = Path(args.out or f"runs/{scene.name}-{method}")
    args.out = str(out)  # for the messages
    _check_writable(out)

    from tqdm import tqdm

    t_end = getattr(params, "t_end", None)
    # The bar counts the run's share done: the simulated time's, or a scene's own measure (the
    # channel's: the rear's way to the transit line, which it reaches long before t_end), so that
    # tqdm's estimate of the time left is right from the start.  A steady scene (no t_end) has
    # nothing to count: the elapsed time only.
    # The clock starts at the first report, when the scene starts to integrate: the set-up before
    # it (meshing, the walls' factorisation) does no share of the work and would inflate the rate.
    name = f"{scene.name}/{method}"
    layout = "{desc}: {percentage:3.0f}%|{bar}| [{elapsed}<{remaining}]" if t_end else "{desc}: {elapsed}"
    with tqdm(total=1.0 if t_end else None, desc=name, delay=2.0, disable=args.quiet, bar_format=layout) as bar:
        started = []

        def progress(t: float, share: float | None = None) -> None:
            if not t_end:
                return
            if not started:
                started.append(True)
                bar.unpause()  # the clock from the last print (none yet: the bar's start), so set-up is not counted
            done = min(1.0, max(bar.n, t / t_end if share is None else share))
            bar.set_description_str(f"{name} t={t:.4g}/{t_end:.4g}", refresh=False)
            bar.update(done - bar.n)

        start = time.perf_counter()
        try:
            result = scene.methods[method](params, frames=not args.no_vtk, progress=progress)
        except NumericalFailure as failure:
            last = getattr(failure, "last_state", None)
            if last is not None:
                from comparisons.output import write_failure

                saved = write_failure(out, str(failure), last, times=getattr(failure, "times", {}), params=params)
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
    from comparisons.bench import format_markdown, format_rows, run_benchmarks

    if args.json:
        _check_writable(Path(args.json).absolute().parent)
    rows, ratios = run_benchmarks(args.only, args.repeat)
    print(format_markdown(rows, ratios) if args.markdown else format_rows(rows, ratios))
    if args.json:
        import json

        from comparisons.output import to_json, version

        document = to_json({"version": version(), "benchmarks": rows, "ratios": ratios})
        Path(args.json).write_text(json.dumps(document, indent=2) + "\n")
    return 0


#: The scenes whose result says whether the cell passed (``status``), which ``--bisect`` reads.
BISECTABLE = ("channel",)


def _bisect(args: argparse.Namespace, fixed: dict[str, str], limits) -> int:
    """``pvcell sweep SCENE --bisect KEY=LOWER,UPPER``: the threshold's bracket (:mod:`comparisons.bisection`)."""
    from comparisons import bisection, sweep

    if args.grids:
        raise InputError("--bisect and --grid are exclusive: a bisection chooses its own values")
    if args.scene not in BISECTABLE:
        raise InputError(f"--bisect needs a scene whose result says whether the cell passed: "
                         f"{', '.join(BISECTABLE)}, not '{args.scene}'")
    name, sep, ends = args.bisect.partition("=")
    bounds = ends.split(",")
    try:
        lower, upper = (float(v) for v in bounds)
    except ValueError:
        raise InputError(f"--bisect expects KEY=LOWER,UPPER with two numbers, got {args.bisect!r}") from None
    name = name.strip()
    if not sep or not name or not lower < upper:
        raise InputError(f"--bisect expects KEY=LOWER,UPPER with LOWER below UPPER, got {args.bisect!r}")
    if name in fixed:
        raise InputError(f"parameter '{name}' is both bisected and in --set")
    if not 0.0 < args.tolerance < 1.0:
        raise InputError(f"--tolerance must be between 0 and 1, got {args.tolerance}")
    limits = guard.limits_from(limits)

    def check(scene, method):
        return guard.hook(scene, method, limits, frames=False)

    # Both ends resolved and guarded before anything runs (the values between them are the same kind).
    sweep.plan_sweep(args.scene, args.method, {name: [repr(lower), repr(upper)]}, fixed, check=check)
    out, client, workers, make_executor = _executor(args)
    try:
        bracket, _ = bisection.bisect_sweep(args.scene, args.method, name, lower, upper, fixed, out,
                                            make_executor, rel_tol=args.tolerance, per_round=workers,
                                            fresh=args.fresh, check=check, quiet=args.quiet)
    except bisection.BracketError as error:
        sys.stderr.write(f"pvcell: {error} (the runs are in {out / 'bisection.csv'})\n")
        return 1
    except bisection.RunFailed as error:
        sys.stderr.write(f"pvcell: the bisection stopped: {error} (the runs are in {out / 'bisection.csv'})\n")
        return 1
    except KeyboardInterrupt as interrupt:
        return _points_kept(out, interrupt)
    finally:
        if client is not None:
            client.close()
    flag = "" if bracket.monotone else "; not monotone: a run above the upper end did not pass"
    print(f"{name}: does not pass at {bracket.lower:g}, passes at {bracket.upper:g}: threshold "
          f"{bracket.value:.5g} ± {bracket.half_width:.2g} ({len(bracket.tried)} runs, {bracket.rounds} rounds"
          f"{flag}); wrote {out / 'bisection.csv'}")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from comparisons import sweep

    # Everything is checked (every grid point resolved and guarded, the folder, the cluster) before any run.
    (fixed,), limits = guard.split_limits(parse_assignments(args.assignments))
    args.overrides = fixed
    if args.bisect is not None:
        return _bisect(args, fixed, limits)
    grids = sweep.parse_grids(args.grids, fixed)
    for name in grids:
        if name in guard.LIMITS:
            raise InputError(f"--grid {name}: a guard limit is not a grid parameter; set it with --set")
    limits = guard.limits_from(limits)
    plan = sweep.plan_sweep(args.scene, args.method, grids, fixed,
                            check=lambda scene, method: guard.hook(scene, method, limits, frames=False))
    out, client, _, make_executor = _executor(args)
    try:
        return sweep.sweep(plan, out, make_executor, fresh=args.fresh, debug=args.debug, quiet=args.quiet)
    except KeyboardInterrupt as interrupt:
        return _points_kept(out, interrupt)
    finally:
        if client is not None:
            client.close()


def _executor(args: argparse.Namespace):
    """A sweep's folder (checked writable), its Dask client or None, its workers and its executor
    factory: ``--jobs`` local processes, or the cluster at ``--scheduler``."""
    from comparisons import sweep

    jobs = sweep.default_jobs() if args.jobs is None else args.jobs
    if jobs < 1:
        raise InputError(f"--jobs must be at least 1, got {jobs}")
    out = Path(args.out)
    _check_writable(out)
    client = sweep.connect(args.scheduler) if args.scheduler else None
    workers = (len(client.scheduler_info().get("workers", {})) or 1) if client is not None else jobs
    make_executor = (lambda n: client.get_executor()) if client is not None else sweep.local_executor(jobs)
    return out, client, workers, make_executor


def _points_kept(out: Path, interrupt: KeyboardInterrupt) -> int:
    """A sweep's one-line message on an interrupt, and its exit code."""
    sys.stderr.write(f"pvcell: interrupted ({_signal_name(interrupt)}); the finished points are in "
                     f"{out / 'points'}, and the same command resumes from them\n")
    return interrupts.exit_code(interrupt)


def _check_readme(readme: Path) -> None:
    """Reject a ``--readme`` that cannot take the claims table, before the report is computed."""
    from comparisons.reporting import update_claims_block

    try:
        update_claims_block(readme.read_text(), "")
    except OSError as error:
        raise InputError(f"--readme '{readme}' cannot be read: {error.strerror}") from error
    except ValueError as error:
        raise InputError(f"--readme '{readme}': {error}") from error
    if not os.access(readme, os.W_OK):
        raise InputError(f"--readme '{readme}' is not writable")


def _copy_claims(report_readme: Path, readme: Path, *, quick: bool) -> None:
    """Write the report's table of claims, in its short form, into ``readme``'s claims block."""
    from comparisons.reporting import summary_block, table_columns, update_claims_block

    # The measured figures stay in the report: with them the README outgrew a newcomer's page.
    table = table_columns(summary_block(report_readme.read_text()), ("paper", "claim", "verdict"))
    held = sum(line.endswith("| **holds** |") for line in table.splitlines())
    total = len(table.splitlines()) - 2
    settings = "quick (coarse) settings, which measure no Fig. 9 transit" if quick else "full settings"
    source = (f"As the verification report measured them (`make report`, {settings}): {held} of {total} claims "
              "hold. The report's summary (`report/README.md`) gives for each the paper's figure, the measured one, "
              "the command that reproduces it and the section with its figure and table.")
    readme.write_text(update_claims_block(readme.read_text(), table, source=source))


def _signal_name(interrupt: BaseException) -> str:
    return str(interrupt) if isinstance(interrupt, interrupts.Interrupted) else "SIGINT"


def _one_line(error: BaseException, limit: int | None = 400) -> str:
    """The message on one line; cut to ``limit`` characters (a library's message can be pages)."""
    text = " ".join(str(error).split()) or type(error).__name__
    return text if limit is None or len(text) <= limit else text[: limit - 3] + "..."


def _from_gmsh(error: BaseException) -> bool:
    """Whether ``error`` was raised by the gmsh API (which raises bare ``Exception``s)."""
    tb = error.__traceback__
    while tb is not None:
        if Path(tb.tb_frame.f_code.co_filename).name == "gmsh.py":
            return True
        tb = tb.tb_next
    return False


def _inputs(args: argparse.Namespace) -> str:
    overrides = getattr(args, "overrides", None)
    if not overrides:
        return "the defaults"
    return ", ".join(f"{k} = {v}" for k, v in overrides.items())


def _warning_lines(caught: list[warnings.WarningMessage]) -> list[str]:
    """One line per distinct warning, those meant for users only (no deprecations)."""
    hidden = (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning)
    lines = [f"pvcell: warning: {w.category.__name__}: {' '.join(str(w.message).split())}"
             for w in caught if not issubclass(w.category, hidden)]
    return list(dict.fromkeys(lines))


def _dispatch(args: argparse.Namespace) -> int:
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
        readme = Path(args.readme) if args.readme else None
        if readme is not None:
            _check_readme(readme)
        written = write_report(out, quick=args.quick, cache=cache, fresh=args.fresh, progress=not args.quiet)
        if readme is not None:
            _copy_claims(written, readme, quick=args.quick)
        return 0
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pvcell`` console script.

    Every outcome is an exit code and, for an error, one line on stderr
    (module doc); ``--debug`` prints the traceback before that line.
    """
    import comparisons.scenes  # noqa: F401  (registers the scenes)

    args = _parser().parse_args(argv)

    held: list[str] = []

    def fail(code: int, line: str, error: BaseException) -> int:
        if args.debug:
            import traceback

            for warning in held:
                sys.stderr.write(warning + "\n")
            traceback.print_exception(error)
        sys.stderr.write(line + "\n")
        return code

    try:
        # Warnings are held back: after a success each is one line, after an error they would
        # add to its one line (numpy's overflow on the way to a blow-up), so only --debug shows them.
        with interrupts.handling(), warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("default")
            try:
                code = _dispatch(args)
            finally:
                held = _warning_lines(caught)
        for line in held:
            sys.stderr.write(line + "\n")
        return code
    except InputError as error:
        return fail(2, f"pvcell: error: {error}", error)
    except NumericalFailure as error:
        return fail(1, f"pvcell: numerical failure: {_one_line(error, limit=None)}", error)
    except KeyboardInterrupt as interrupt:
        from comparisons.progress import close_open_bars

        close_open_bars()
        out = getattr(args, "out", None)
        kept = f"; no partial result was written to {out}" if out and args.command in ("run", "report") else ""
        # A progress bar cut short may have left its line open: start a fresh one.
        fresh = "\n" if args.command in ("run", "report") and not args.quiet else ""
        if argv is None and not args.debug:  # the process's own command line: it exits next
            interrupts.silence_finalizers()
        return fail(interrupts.exit_code(interrupt), f"{fresh}pvcell: interrupted ({_signal_name(interrupt)}){kept}",
                    interrupt)
    except OverflowError as error:  # Python float arithmetic: an input of no physical size
        return fail(2, f"pvcell: error: a value left the floating-point range ({_one_line(error)}) with "
                       f"{_inputs(args)}; choose values of a physical size", error)
    except MemoryError as error:
        return fail(2, f"pvcell: error: out of memory ({_one_line(error)}) with {_inputs(args)}; "
                       f"ask for a smaller problem", error)
    except Exception as error:  # noqa: BLE001  (never a traceback without --debug)
        if _from_gmsh(error):
            return fail(2, f"pvcell: error: gmsh cannot mesh the domain with {_inputs(args)}: "
                           f"{_one_line(error)}", error)
        # Not a numerical failure: it says nothing of the physics, so nothing of it was cached.
        return fail(EXIT_ERROR, f"pvcell: unexpected error: {type(error).__name__}: {_one_line(error)} "
                                f"(with {_inputs(args)}; --debug shows the traceback)", error)


if __name__ == "__main__":
    sys.exit(main())
