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

from ._version import __version__
from .errors import ConfigError, InputError, QpRedundancyError
from .harness.config import builtin_experiments, find_config, load_experiment

EXIT_BAD_INPUT = 2
EXIT_ENVIRONMENT = 1


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="qp-redundancy", description=__doc__)
    parser.add_argument("--version", action="version", version=f"qp-redundancy {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run", help="run every controller of an experiment file")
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
    run.add_argument("--quiet", action="store_true", help="print only the summary")
    run.add_argument("--render", action="store_true", help="also write replay.mp4 into the results")
    render = commands.add_parser("render", help="write a video (or a frame) of a recorded run")
    render.add_argument("results", type=Path, help="a folder written by run")
    render.add_argument("--controller", action="append", default=None, help="only this controller; repeatable")
    render.add_argument("--out", type=Path, default=None, help="output file (default RESULTS/replay.mp4)")
    render.add_argument("--gif", action="store_true", help="a GIF instead of an MP4")
    render.add_argument("--side-by-side", action="store_true", help="controllers side by side, not one after another")
    render.add_argument("--seconds", type=float, default=None, help="only the first SECONDS of each run")
    render.add_argument("--frame", type=float, default=None, metavar="T", help="a PNG of the instant T (s) instead")
    replay = commands.add_parser("replay", help="play a recorded run in MuJoCo's viewer (needs a display)")
    replay.add_argument("results", type=Path)
    replay.add_argument("--controller", default=None)
    replay.add_argument("--speed", type=float, default=1.0)
    sweep = commands.add_parser("sweep", help="run a parameter sweep over a base experiment")
    sweep.add_argument("config", type=Path, help="sweep YAML")
    sweep.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY.PATH=VALUE",
        help="override a value of the base experiment; repeatable",
    )
    sweep.add_argument("--out", type=Path, default=None, help="results folder (default results/<name>/)")
    sweep.add_argument("--workers", type=int, default=None, help="worker processes (default: one per core)")
    sweep.add_argument("--force", action="store_true", help="recompute points already in the cache")
    _engine_arguments(sweep)
    benchmark = commands.add_parser("benchmark", help="run every controller of a base experiment on random scenes")
    benchmark.add_argument("config", type=Path, help="benchmark suite YAML, or the name of a shipped one")
    benchmark.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY.PATH=VALUE",
        help="override a value of the base experiment; repeatable",
    )
    benchmark.add_argument("--out", type=Path, default=None, help="results folder (default results/<name>/)")
    benchmark.add_argument("--workers", type=int, default=None, help="parallel workers (default: one per core)")
    benchmark.add_argument("--force", action="store_true", help="recompute scenes already in the cache")
    _engine_arguments(benchmark)
    report = commands.add_parser("report", help="(re)write report.md of a results folder")
    report.add_argument("results", type=Path, help="a folder written by run, sweep or benchmark")
    bench = commands.add_parser("bench", help="time the controllers of an experiment (default: the comparison)")
    bench.add_argument("config", type=Path, nargs="?", default=Path("compare"), help="experiment YAML or name")
    bench.add_argument("--ticks", type=int, default=None, help="ticks to time (default: the whole run)")
    bench.add_argument("--json", type=Path, default=None, help="also write every figure to this JSON file")
    bench.add_argument(
        "--skip-memory", action="store_true", help="do not run long_horizon.yaml for its peak memory (minutes)"
    )
    commands.add_parser("experiments", help="list the experiments shipped with the package")
    return parser


def _engine_arguments(command: argparse.ArgumentParser) -> None:
    command.add_argument(
        "--engine", choices=("local", "ray"), default="local", help="local process pool (default) or a Ray cluster"
    )
    command.add_argument(
        "--address", default=None, help="Ray cluster to connect to (--engine ray; default: start a local instance)"
    )


def _check_workers(args: argparse.Namespace) -> None:
    if args.workers is not None and args.workers < 1:
        raise ConfigError("--workers", "--workers", f"expected a positive number of workers, got {args.workers}")
    if args.address is not None and args.engine != "ray":
        raise ConfigError("--address", "--address", "only meaningful with --engine ray")


def _experiments(args: argparse.Namespace) -> int:
    for name, path in builtin_experiments().items():
        first = next((line for line in path.read_text().splitlines() if line.startswith("#")), "# ")
        print(f"{name:<20} {first.lstrip('# ').strip()}")
    return 0


def _run(args: argparse.Namespace) -> int:
    from .harness.runner import default_out_dir, run_experiment, save_result

    experiment = load_experiment(args.config, args.overrides)
    if args.render:
        from .control.scene import Scene
        from .harness.render import check_rendering

        check_rendering(Scene.load(experiment.scene_path))
    out_dir = args.out or default_out_dir(experiment)
    progress = None if args.quiet else (lambda msg: print(msg, file=sys.stderr, flush=True))
    result = run_experiment(experiment, progress)
    if not result.metrics:
        print("interrupted before any controller finished; nothing written", file=sys.stderr)
        return 130
    summary = save_result(result, out_dir)
    print(summary)
    print(f"results written to {out_dir}/", file=sys.stderr)
    if args.render and not result.interrupted:
        from .errors import RenderError
        from .harness.render import render_video

        try:
            print(f"video written to {render_video(out_dir)}", file=sys.stderr)
        except RenderError as exc:
            print(f"no video: {exc}", file=sys.stderr)
            return 1
    return 130 if result.interrupted else 0


def _render(args: argparse.Namespace) -> int:
    from .harness.render import render_frame, render_video

    if args.frame is not None:
        out = render_frame(args.results, args.out or args.results / "frame.png", args.frame, args.controller)
    else:
        out = render_video(
            args.results, args.out, args.controller, args.gif, args.side_by_side, max_seconds=args.seconds
        )
    print(f"wrote {out}")
    return 0


def _replay(args: argparse.Namespace) -> int:
    from .harness.render import replay

    replay(args.results, args.controller, args.speed)
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from .harness.sweep import load_sweep, print_progress, run_sweep, write_sweep_results

    _check_workers(args)
    sweep = load_sweep(find_config(args.config), args.overrides)
    out_dir = args.out or Path("results") / sweep.name
    outcome = run_sweep(sweep, out_dir, args.workers, args.force, print_progress, args.engine, args.address)
    markdown = write_sweep_results(outcome, out_dir)
    print(markdown)
    print(f"results written to {out_dir}/", file=sys.stderr)
    return 130 if outcome.interrupted else 0


def _benchmark(args: argparse.Namespace) -> int:
    import time

    from .harness.benchmark import load_suite, print_progress, run_benchmark, write_benchmark_results

    _check_workers(args)
    started = time.perf_counter()
    suite = load_suite(find_config(args.config), args.overrides)
    out_dir = args.out or Path("results") / suite.name
    outcome = run_benchmark(suite, out_dir, args.engine, args.workers, args.address, args.force, print_progress)
    wall_time_s = time.perf_counter() - started
    markdown = write_benchmark_results(outcome, out_dir, wall_time_s)
    print(markdown)
    print(f"results written to {out_dir}/ (wall time {wall_time_s:.0f} s)", file=sys.stderr)
    return 130 if outcome.interrupted else 0


def _report(args: argparse.Namespace) -> int:
    from .harness.results import write_report

    path = write_report(args.results)
    print(f"wrote {path}")
    return 0


def _bench(args: argparse.Namespace) -> int:
    import json

    from .harness.bench import format_benchmark, run_benchmark
    from .harness.results import write_atomic

    if args.ticks is not None and args.ticks < 1:
        raise ConfigError("--ticks", "--ticks", f"expected a positive number of ticks, got {args.ticks}")
    result = run_benchmark(args.config, args.ticks, memory=not args.skip_memory)
    print(format_benchmark(result))
    if args.json:
        write_atomic(args.json, json.dumps(result, indent=2))
        print(f"figures written to {args.json}", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    quiet = getattr(args, "quiet", False)
    logging.basicConfig(level=logging.ERROR if quiet else logging.WARNING, format="%(levelname)s: %(message)s")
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
        return 130
    except Exception as exc:  # a bug, not bad input: one line, unless asked for the trace
        if os.environ.get("QP_REDUNDANCY_DEBUG"):
            raise
        print(f"internal error: {type(exc).__name__}: {exc} (set QP_REDUNDANCY_DEBUG=1 for the trace)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
