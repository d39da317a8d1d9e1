"""What the command line shares besides its parser: exit statuses, what SIGINT and SIGTERM do,
argparse types for numbers, the cost-budget options, one-line option errors and the engine
check."""

from __future__ import annotations

import argparse
import contextlib
import math
import signal
from collections.abc import Callable, Iterator
from pathlib import Path
from types import FrameType
from typing import Any, NoReturn

from .errors import ConfigError

# Exit statuses: 0 done; 1 the machine cannot do it (or a bug); 2 bad input, nothing run or
# written; 3 a sweep finished but some of its points failed (each recorded with its error);
# 128 + N interrupted by signal N (130 Ctrl-C, 143 SIGTERM), what was finished kept.
EXIT_ENVIRONMENT = 1
EXIT_BAD_INPUT = 2
EXIT_POINTS_FAILED = 3
signalled: dict[str, int] = {"signum": int(signal.SIGINT), "received": 0}


def terminate(signum: int, frame: FrameType | None) -> None:
    """SIGTERM and Ctrl-C end the command alike: what is finished is kept, staging files are
    removed, workers are stopped."""
    signalled["signum"], signalled["received"] = signum, 1
    raise KeyboardInterrupt


def caused_by_interrupt(exc: BaseException) -> bool:
    """True if ``exc`` is what a library made of an interrupt (numpy turns a Ctrl-C during
    its import into ImportError, ctypes into ArgumentError)."""
    if signalled["received"]:
        return True
    seen: BaseException | None = exc
    for _ in range(20):
        if seen is None:
            return False
        if isinstance(seen, KeyboardInterrupt):
            return True
        seen = seen.__cause__ or seen.__context__
    return False


def interrupted() -> int:
    return 128 + int(signalled["signum"])


def positive(kind: type[int] | type[float], name: str) -> Callable[[str], float]:
    """An argparse type: a positive finite number of ``kind``."""

    def parse(text: str) -> float:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(value) or value <= 0:
            raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}")
        return value

    parse.__name__ = name
    return parse


def non_negative_time(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a time in seconds, got {text!r}") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"expected a finite time >= 0 s, got {text!r}")
    return value


def budget_options(command: argparse.ArgumentParser) -> None:
    from .harness.budget import DEFAULT_MAX_MEMORY_GB, DEFAULT_MAX_TICKS

    command.add_argument(
        "--max-ticks",
        type=positive(float, "max_ticks"),
        default=None,
        help=f"refuse runs of more control ticks, all controllers together (default {DEFAULT_MAX_TICKS:,})",
    )
    command.add_argument(
        "--max-memory-gb",
        type=positive(float, "max_memory_gb"),
        default=None,
        help=f"refuse runs whose logs need more memory (default {DEFAULT_MAX_MEMORY_GB:g} GB)",
    )


@contextlib.contextmanager
def command_signals() -> Iterator[None]:
    """A command's block: SIGTERM and Ctrl-C raise KeyboardInterrupt there (and are
    remembered); the previous handlers are put back after."""
    signalled.update(signum=int(signal.SIGINT), received=0)
    previous: dict[int, Any] = {}
    try:
        for signum in (signal.SIGTERM, signal.SIGINT):
            if signal.getsignal(signum) is not signal.SIG_IGN:
                previous[signum] = signal.signal(signum, terminate)
    except ValueError:  # not the main thread (e.g. called from a test's worker thread)
        pass
    try:
        yield
    finally:
        for restored, handler in previous.items():
            signal.signal(restored, handler)


class OneLineParser(argparse.ArgumentParser):
    """argparse with its errors on one line (``error: <command>: <what>``, exit 2) instead of
    the usage block; ``--help`` still prints the usage."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"error: {self.prog}: {message} (see {self.prog} --help)\n")

    def parse_args(self, args: Any = None, namespace: Any = None) -> Any:
        # argparse reports words no subcommand took as the top-level program's; they belong
        # to the command given, which the error names.
        parsed, extra = self.parse_known_args(args, namespace)
        if extra:
            command = getattr(parsed, "command", None)
            prog = f"{self.prog} {command}" if command else self.prog
            self.exit(2, f"error: {prog}: unrecognized arguments: {' '.join(extra)} (see {prog} --help)\n")
        return parsed


def check_engine(engine: str, address: str | None) -> None:
    """The engine asked for can run here (and its cluster answers), checked before any
    results folder is opened."""
    if engine == "ray":
        from .harness.engine.ray_ import check_ray

        check_ray(address)


def check_batch_options(args: argparse.Namespace) -> None:
    """--workers positive, --address only with --engine ray (sweep and benchmark)."""
    if args.workers is not None and args.workers < 1:
        raise ConfigError("command line", "--workers", f"expected a positive number of workers, got {args.workers}")
    if args.address is not None and args.engine != "ray":
        raise ConfigError("command line", "--address", "only meaningful with --engine ray")


def check_json_out(path: Path | None) -> None:
    """``bench --json``: a ``.json`` file name in a folder that exists and takes a file,
    checked before the timing run (which takes minutes), not after it.

    Raises:
        ConfigError: anything else, naming the option.
    """
    if path is None:
        return
    problem = None
    if path.suffix != ".json" or path.is_dir():
        problem = f"expected the name of a .json file, got {str(path)!r}"
    elif not path.parent.is_dir():
        problem = f"expected a file in an existing folder, and {str(path.parent)!r} is none"
    else:
        from .harness.results.locks import IN_USE, written_at_or_above  # the harness, loaded only for bench
        from .harness.results.permissions import write_problem

        reason, busy = write_problem(path.parent), written_at_or_above(path.parent)
        problem = None if reason is None else f"cannot write in {str(path.parent)!r} ({reason})"
        problem = problem if busy is None else f"{str(busy)!r} is {IN_USE}"
    if problem is not None:
        raise ConfigError("command line", "--json", problem)


def render_kind(args: argparse.Namespace) -> str:
    """What ``render`` writes: ``png`` (``--frame``), ``gif`` or ``mp4``; the options a frame
    has no use for are refused rather than ignored.

    Raises:
        ConfigError: ``--gif`` or ``--seconds`` with ``--frame``.
    """
    if args.frame is None:
        return "gif" if args.gif else "mp4"
    for flag, given in (("--gif", args.gif), ("--seconds", args.seconds is not None)):
        if given:
            raise ConfigError("qp-redundancy render", f"argument {flag}", "not with --frame (a frame is one instant)")
    return "png"
