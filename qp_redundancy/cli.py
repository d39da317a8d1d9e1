"""qp-redundancy: compare a QP differential-IK controller with a task hierarchy against the
classic pseudoinverse null-space law on a redundant arm, with numbers.

Commands run experiments written in YAML (or the shipped ones, by name: see `qp-redundancy
experiments`), sweep their parameters, time the controllers, and replay recorded runs."""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path
from typing import Any

from ._version import __version__
from .cli_help import DESCRIPTION, EXAMPLES, controller_defaults_yaml, experiments_listing, subcommand
from .cli_support import (
    EXIT_BAD_INPUT,
    EXIT_ENVIRONMENT,
    EXIT_POINTS_FAILED,
    OneLineParser,
    budget_options,
    caused_by_interrupt,
    check_batch_options,
    check_engine,
    check_json_out,
    command_signals,
    interrupted,
    non_negative_time,
    positive,
    render_kind,
)
from .errors import InputError, QpRedundancyError
from .harness.config import builtin_experiments, find_config, load_experiment


def _batch_arguments(parser: argparse.ArgumentParser, config_help: str, items: str) -> None:
    """The arguments every command over many cached runs (sweep, benchmark) takes."""
    parser.add_argument("config", type=Path, help=config_help)
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY.PATH=VALUE",
        help="override a value of the base experiment; repeatable",
    )
    parser.add_argument("--out", type=Path, default=None, help="results folder (default results/<name>/)")
    parser.add_argument("--workers", type=int, default=None, help="parallel workers (default: one per core)")
    parser.add_argument("--force", action="store_true", help=f"recompute {items} already in the cache")
    _engine_arguments(parser)


def _parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="qp-redundancy",
        description=DESCRIPTION,
        epilog=EXAMPLES[""],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"qp-redundancy {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=OneLineParser)
    run = subcommand(commands, "run", "run every controller of an experiment file")
    run.add_argument("config", type=Path, help="experiment YAML, or the name of a shipped experiment")
    run.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY.PATH=VALUE",
        help="override a config value (YAML syntax); repeatable",
    )
    run.add_argument("--out", type=Path, default=None, help="results folder (default results/<name>/)")
    _verbosity_options(run)
    budget_options(run)
    run.add_argument("--render", action="store_true", help="also write replay.mp4 into the results")
    render = subcommand(commands, "render", "write a video (or a frame) of a recorded run")
    render.add_argument("results", type=Path, help="a folder written by run")
    render.add_argument("--controller", action="append", default=None, help="only this controller; repeatable")
    render.add_argument("--out", type=Path, default=None, help="output file (default RESULTS/replay.mp4)")
    render.add_argument("--gif", action="store_true", help="a GIF instead of an MP4")
    render.add_argument("--side-by-side", action="store_true", help="controllers side by side, not one after another")
    render.add_argument(
        "--seconds", type=positive(float, "seconds"), default=None, help="only the first SECONDS of each run"
    )
    render.add_argument(
        "--frame", type=non_negative_time, default=None, metavar="T", help="a PNG of the instant T (s) instead"
    )
    replay = subcommand(commands, "replay", "play a recorded run in MuJoCo's viewer (needs a display)")
    replay.add_argument("results", type=Path, help="a folder written by run")
    replay.add_argument("--controller", default=None, help="only this controller (default: each in turn)")
    replay.add_argument(
        "--speed", type=positive(float, "speed"), default=1.0, help="playback speed, 1 = real time (default 1)"
    )
    sweep = subcommand(commands, "sweep", "run a parameter sweep over a base experiment")
    _batch_arguments(sweep, "sweep YAML, or the name of a shipped sweep", "points")
    budget_options(sweep)
    benchmark = subcommand(commands, "benchmark", "run every controller of a base experiment on random scenes")
    _batch_arguments(benchmark, "benchmark suite YAML, or the name of a shipped one", "scenes")
    budget_options(benchmark)
    report = subcommand(commands, "report", "(re)write report.md of a results folder")
    report.add_argument("results", type=Path, help="a folder written by run, sweep or benchmark")
    bench = subcommand(commands, "bench", "time the controllers of an experiment (default: the comparison)")
    bench.add_argument("config", type=Path, nargs="?", default=Path("compare"), help="experiment YAML or name")
    bench.add_argument(
        "--ticks", type=positive(int, "ticks"), default=None, help="ticks to time (default and at most: the whole run)"
    )
    bench.add_argument("--json", type=Path, default=None, help="also write every figure to this JSON file")
    bench.add_argument(
        "--skip-memory", action="store_true", help="do not run long_horizon.yaml for its peak memory (minutes)"
    )
    bench.add_argument("--components", action="store_true", help="also time the stages of one QP tick")
    subcommand(commands, "experiments", "list the experiments shipped with the package")
    defaults = subcommand(commands, "defaults", "print a controller type's parameters as YAML, ready to paste")
    defaults.add_argument("type", metavar="TYPE", help="a controller type (pseudoinverse, weighted_qp, ...)")
    defaults.add_argument("--name", default=None, help="the controller's name in the YAML (default: TYPE)")
    return parser


def _engine_arguments(command: argparse.ArgumentParser) -> None:
    command.add_argument(
        "--engine", choices=("local", "ray"), default="local", help="local process pool (default) or a Ray cluster"
    )
    command.add_argument(
        "--address", default=None, help="Ray cluster to connect to (--engine ray; default: start a local instance)"
    )


def _verbosity_options(command: argparse.ArgumentParser) -> None:
    """-q / -v: what a run prints besides the table (see :func:`_print_run`)."""
    group = command.add_mutually_exclusive_group()
    group.add_argument("-q", "--quiet", action="store_true", help="print only errors and the results folder")
    group.add_argument(
        "-v", "--verbose", action="store_true", help="also every arrival at PA / PB and every event, as they happen"
    )


def _experiments(args: argparse.Namespace) -> int:
    print(experiments_listing(builtin_experiments()))
    return 0


def _defaults(args: argparse.Namespace) -> int:
    print(controller_defaults_yaml(args.type, args.name), end="")
    return 0


def _run(args: argparse.Namespace) -> int:
    from .harness.budget import check_budget
    from .harness.progress import Progress
    from .harness.results import describe_results
    from .harness.results.folders import check_output_folder
    from .harness.runner import default_out_dir, run_and_save

    experiment = load_experiment(args.config, args.overrides)
    out_dir = check_output_folder(args.out or default_out_dir(experiment), experiment.input_files())
    check_budget(experiment, args.max_ticks, args.max_memory_gb)
    if args.render:
        from .control.scene import Scene
        from .harness.render import check_rendering

        check_rendering(Scene.load(experiment.scene_path))
    replaced = describe_results(out_dir)  # what the run replaces, in words
    # Each controller's CSV is written as its run ends; a long run's plots take a while after.
    writing = None if args.quiet else lambda: print(f"writing results to {out_dir}/ ...", file=sys.stderr, flush=True)
    saved = run_and_save(experiment, out_dir, Progress(enabled=not args.quiet), ["qp-redundancy", *args.argv], writing)
    if saved is None:
        print("interrupted before any controller finished; nothing written", file=sys.stderr)
        return interrupted()
    result, summary = saved
    _print_run(result.metrics, summary, out_dir, replaced, args.quiet, args.verbose)
    if args.render and not result.interrupted:
        from .errors import RenderError
        from .harness.render import render_video

        try:
            video = render_video(out_dir, progress=Progress(enabled=not args.quiet))
            print(f"video written to {video}", file=sys.stderr)
        except RenderError as exc:
            print(f"no video: {exc}", file=sys.stderr)
            return 1
    return interrupted() if result.interrupted else 0


def _print_run(
    metrics: dict[str, dict[str, Any]], summary: str, out_dir: Path, replaced: str | None, quiet: bool, verbose: bool
) -> None:
    """The terminal's account of a run: with ``verbose`` the whole summary.md (every arrival
    and event); by default one line per controller on the task, where the results are and the
    table last; with ``quiet`` only where the results are."""
    from .harness.results.tables import aligned_table, outcome_lines

    where = f"results written to {out_dir}/" + (f", replacing the {replaced}" if replaced else "")
    if quiet:
        print(where)
        return
    if verbose:
        print(summary)
    print("\n".join(outcome_lines(metrics)))
    print(f"{where} (summary.md, report.md, plots, one CSV per controller)")
    print()
    print(aligned_table(metrics), flush=True)


def _render(args: argparse.Namespace) -> int:
    from .harness.progress import Progress
    from .harness.render import check_render_out, render_frame, render_video

    out = check_render_out(args.out, args.results, render_kind(args))
    if args.frame is not None:
        out = render_frame(args.results, out, args.frame, args.controller)
    else:
        out = render_video(
            args.results,
            out,
            args.controller,
            args.gif,
            args.side_by_side,
            max_seconds=args.seconds,
            progress=Progress(),
        )
    print(f"wrote {out}")
    return 0


def _replay(args: argparse.Namespace) -> int:
    from .harness.render import replay

    replay(args.results, args.controller, args.speed)
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from .harness.budget import check_budget
    from .harness.progress import JobProgress, Progress
    from .harness.results import describe_results
    from .harness.results.folders import check_output_folder, results_kind, writing_in
    from .harness.sweep import load_sweep, run_sweep, write_sweep_results

    check_batch_options(args)
    sweep = load_sweep(find_config(args.config), args.overrides)
    out_dir = check_output_folder(args.out or Path("results") / sweep.name, sweep.input_files(), "sweep")
    for point in sweep.points:
        check_budget(point.experiment, args.max_ticks, args.max_memory_gb)
    replaced = describe_results(out_dir)  # a sweep's cached points are reused and its tables rewritten
    moved = results_kind(out_dir) not in (None, "sweep")  # another command's results go to previous/
    check_engine(args.engine, args.address)
    with writing_in(out_dir, "sweep"):  # one hold over the points and the tables
        progress = JobProgress(Progress(), sweep.name, "point")
        outcome = run_sweep(sweep, out_dir, args.workers, args.force, progress, args.engine, args.address)
        markdown = write_sweep_results(outcome, out_dir, ["qp-redundancy", *args.argv])
    print(markdown)
    tables = f", replacing the tables and plots of the {replaced}" if replaced else ""
    if replaced and moved:
        tables = f"; the {replaced} is kept in {out_dir}/previous/"
    print(f"results written to {out_dir}/{tables}", file=sys.stderr)
    if outcome.interrupted:
        return interrupted()
    if outcome.errors:
        print(
            f"{len(outcome.errors)} point(s) failed (see sweep.md); exit status {EXIT_POINTS_FAILED}", file=sys.stderr
        )
        return EXIT_POINTS_FAILED
    return 0


def _benchmark(args: argparse.Namespace) -> int:
    import time

    from .harness.benchmark import load_suite, run_benchmark, write_benchmark_results
    from .harness.budget import check_budget
    from .harness.progress import JobProgress, Progress
    from .harness.results import describe_results
    from .harness.results.folders import check_output_folder, results_kind, writing_in

    check_batch_options(args)
    started = time.perf_counter()
    suite = load_suite(find_config(args.config), args.overrides)
    out_dir = check_output_folder(args.out or Path("results") / suite.name, suite.input_files(), "benchmark")
    for scene in suite.scenes:  # each scene is one run of every controller, in one worker
        check_budget(scene.experiment, args.max_ticks, args.max_memory_gb)
    check_engine(args.engine, args.address)
    kept = describe_results(out_dir) if results_kind(out_dir) not in (None, "benchmark") else None
    with writing_in(out_dir, "benchmark"):  # one hold over the scenes and the tables
        progress = JobProgress(Progress(), suite.name, "scene")
        outcome = run_benchmark(suite, out_dir, args.engine, args.workers, args.address, args.force, progress)
        wall_time_s = time.perf_counter() - started
        markdown = write_benchmark_results(outcome, out_dir, wall_time_s)
    print(markdown)
    moved = f"; the {kept} is kept in {out_dir}/previous/" if kept else ""
    print(f"results written to {out_dir}/ (wall time {wall_time_s:.0f} s){moved}", file=sys.stderr)
    if outcome.interrupted:
        return interrupted()
    if outcome.errors:
        print(
            f"{len(outcome.errors)} scene(s) failed to run (see summary.md); exit status {EXIT_POINTS_FAILED}",
            file=sys.stderr,
        )
        return EXIT_POINTS_FAILED
    return 0


def _report(args: argparse.Namespace) -> int:
    from .harness.results import write_report

    path = write_report(args.results)
    print(f"wrote {path}")
    return 0


def _bench(args: argparse.Namespace) -> int:
    from .harness.bench import run_benchmark
    from .harness.bench_format import format_benchmark
    from .harness.results import write_atomic
    from .harness.results.files import json_text

    check_json_out(args.json)
    result = run_benchmark(args.config, args.ticks, memory=not args.skip_memory, components=args.components)
    print(format_benchmark(result))
    if args.json:
        write_atomic(args.json, json_text(result))
        print(f"figures written to {args.json}", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (see :mod:`.cli_support`)."""
    with command_signals():
        try:
            return _main(argv)
        except KeyboardInterrupt:  # e.g. during start-up, before a command could handle it
            print("interrupted", file=sys.stderr)
            return interrupted()


def _main(argv: list[str] | None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # a bad option (argparse printed why): a status, not an exit
        if exc.code in (0, None):  # --help, --version
            raise
        return exc.code if isinstance(exc.code, int) else EXIT_BAD_INPUT
    args.argv = argv  # recorded with the results (report.md: the command line)
    quiet, verbose = getattr(args, "quiet", False), getattr(args, "verbose", False)
    level = logging.ERROR if quiet else logging.INFO if verbose else logging.WARNING
    logging.basicConfig(level=level, format="%(levelname)s: %(message)s")
    try:
        commands = {
            "run": _run,
            "sweep": _sweep,
            "benchmark": _benchmark,
            "report": _report,
            "bench": _bench,
            "render": _render,
            "replay": _replay,
            "experiments": _experiments,
            "defaults": _defaults,
        }
        return commands[args.command](args)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except QpRedundancyError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_ENVIRONMENT
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return interrupted()
    except OSError as exc:  # the machine's, not the input's: a full disk, a file system gone
        print(f"error: {exc.filename}: {exc.strerror}" if exc.filename else f"error: {exc}", file=sys.stderr)
        return EXIT_ENVIRONMENT
    except Exception as exc:  # a bug, not bad input: one line, unless asked for the trace
        if caused_by_interrupt(exc):
            print("interrupted", file=sys.stderr)
            return interrupted()
        if os.environ.get("QP_REDUNDANCY_DEBUG"):
            raise
        text = " ".join(str(exc).split())[:200]
        print(
            f"internal error: {type(exc).__name__}: {text} (set QP_REDUNDANCY_DEBUG=1 for the trace)", file=sys.stderr
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
