"""report.md: what a reader needs to trust and reproduce a results folder (tables, plots,
configuration, package versions, machine)."""

from __future__ import annotations

import functools
import json
import math
import os
import platform
import sys
from collections.abc import Callable
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

import yaml

from ...errors import ResultsError
from ..config.yaml_io import path_problem, shown_path
from .files import write_atomic
from .locks import IN_USE, written_elsewhere
from .provenance import provenance_lines
from .tables import definition_lines, event_lines, per_period_table, summary_table, trend_lines

PACKAGES = ("qp-redundancy", "mujoco", "mink", "osqp", "qpsolvers", "numpy", "scipy", "matplotlib", "pyyaml")
PLOTS = ("ee_error.png", "clearance.png", "joints.png", "joint_speed.png", "periods.png")


def environment_lines() -> list[str]:
    lines = [
        f"- Python {sys.version.split()[0]} ({platform.python_implementation()})",
        f"- {platform.platform()}, {platform.machine()}, {os.cpu_count()} CPU(s)",
    ]
    for package in PACKAGES:
        try:
            lines.append(f"- {package} {metadata.version(package)}")
        except metadata.PackageNotFoundError:
            lines.append(f"- {package}: not installed")
    return lines


def yaml_section(title: str, data: Any) -> list[str]:
    """A level-2 section holding ``data`` as a YAML block."""
    return [f"## {title}", "", "```yaml", yaml.safe_dump(data, sort_keys=False).strip(), "```", ""]


def _strict(constant: str) -> float:
    raise ValueError(f"{constant} is not JSON (the file is written with null for it)")


def _finite(text: str) -> float:
    # json reads 1e999 as inf without asking parse_constant: the tool never writes one.
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text} is not a finite number (the file is written with null for it)")
    return value


def load_json(path: Path) -> Any:
    """A results file's JSON, strictly: NaN, Infinity and numbers beyond a float refused."""
    return json.loads(path.read_text(), parse_constant=_strict, parse_float=_finite)


def _check_timeseries(folder: Path, results: dict[str, Any]) -> None:
    """Raise ResultsError unless every controller's time series is there whole: a header
    line and one line per tick the metrics count, the last one ended."""
    if not isinstance(results, dict) or not results:
        raise ResultsError(f"{folder / 'metrics.json'}: no controller results; report not written")
    for name, metrics in results.items():
        path = folder / f"timeseries_{name}.csv"
        # Read in chunks: a long run's series is tens of MB, and the report is written while
        # the run's other results are still held.
        head, last, lines = b"", b"", 0
        try:
            with path.open("rb") as stream:
                while chunk := stream.read(1 << 20):
                    head, last, lines = head or chunk[:2], chunk[-1:], lines + chunk.count(b"\n")
        except OSError:
            raise ResultsError(f"{path}: missing; report not written") from None
        if not head:
            raise ResultsError(f"{path}: empty; report not written")
        if head != b"t,":
            raise ResultsError(f"{path}: not a time series (its header does not start with t,); report not written")
        ticks = metrics.get("ticks") if isinstance(metrics, dict) else None
        if not isinstance(ticks, int) or isinstance(ticks, bool) or ticks < 0:
            raise ResultsError(f"{folder / 'metrics.json'}: {name}: no tick count; report not written")
        if lines != ticks + 1 or last != b"\n":
            raise ResultsError(
                f"{path}: {lines} lines where the metrics count {metrics['ticks']} ticks and a header "
                "(truncated, or from another run); report not written"
            )


def _run_sections(folder: Path, check_series: bool = True) -> list[str]:
    document = load_json(folder / "metrics.json")
    results = document["controllers"]
    if check_series:
        _check_timeseries(folder, results)
    title = document["config"].get("name", folder.name) + (" (partial)" if document.get("partial") else "")
    parts = [f"# {title}", "", *provenance_lines(document.get("provenance")), "", summary_table(results), ""]
    parts += ["## What the figures are", "", *definition_lines(results), ""]
    events = event_lines(results, limit=10)
    if events:
        parts += ["## Where the task was not met", "", "```", *events, "```", ""]
    table = per_period_table(results)
    if table:
        parts += [
            "## Per period",
            "",
            "Largest end-effector error and smallest clearance of each full period of the path "
            "(a PB -> PA -> PB cycle on the line; all periods in `per_period.csv`).",
            "",
            table,
            "",
        ]
        trends = trend_lines(results)
        if trends:
            parts += [
                "Trends per period: Theil-Sen slopes (the median of the slopes between every pair of periods, "
                "so one outlying period cannot swing them) with 95 % confidence intervals. An interval "
                "that contains 0 means no measurable trend.",
                "",
                *trends,
                "",
            ]
    parts += ["## Plots", ""] + [f"![{p}]({p})" for p in PLOTS if (folder / p).exists()] + [""]
    parts += yaml_section("Configuration", document["config"])
    return parts


def _sweep_sections(folder: Path) -> list[str]:
    document = load_json(folder / "sweep.json")
    markdown = (folder / "sweep.md").read_text().strip().split("\n", 1)
    parts = [markdown[0], "", *provenance_lines(document.get("provenance")), "", *markdown[1:], ""]
    plots = sorted(p.name for p in folder.glob("sweep_*.png"))
    parts += ["## Plots", ""] + [f"![{p}]({p})" for p in plots] + [""]
    return (
        parts
        + yaml_section("Sweep definition", document["sweep"])
        + yaml_section("Base configuration", document["base"])
    )


def _benchmark_sections(folder: Path) -> list[str]:
    document = load_json(folder / "benchmark.json")
    parts = [(folder / "summary.md").read_text().strip(), ""]
    parts += [f"Engine `{document['engine']}`, wall time {document['wall_time_s']:.0f} s (this invocation).", ""]
    plots = [p for p in ("success_vs_ceiling.png", "clearance.png") if (folder / p).exists()]
    parts += ["## Plots", ""] + [f"![{p}]({p})" for p in plots] + [""]
    for title, key in (("Suite definition", "suite"), ("Base configuration", "base")):
        parts += yaml_section(title, document[key])
    return parts


def render_report(folder: Path, check_series: bool = True) -> str:
    """The text of ``folder``/report.md for a run folder (metrics.json) or a sweep folder;
    ``check_series=False`` leaves out counting a run's time series (for the run that has
    just written them)."""
    folder = Path(folder)
    problem = path_problem(folder)
    if problem is not None:
        raise ResultsError(f"{shown_path(folder)}: {problem}")
    read: Callable[[Path], list[str]]
    if (folder / "metrics.json").is_file():
        document, read = folder / "metrics.json", functools.partial(_run_sections, check_series=check_series)
    elif (folder / "sweep.json").is_file():
        document, read = folder / "sweep.json", _sweep_sections
    elif (folder / "benchmark.json").is_file():
        document, read = folder / "benchmark.json", _benchmark_sections
    else:
        raise ResultsError(f"{folder}: no metrics.json, sweep.json or benchmark.json: not a results folder")
    try:
        parts = read(folder)
    except ResultsError:
        raise
    except (
        OSError,
        ValueError,
        ArithmeticError,
        KeyError,
        TypeError,
        AttributeError,
        IndexError,
        RecursionError,
    ) as exc:
        # Truncated, empty ({}), or written by a version with other fields.
        raise ResultsError(
            f"{document}: damaged or written by another version ({type(exc).__name__}: {exc}); report not written"
        ) from None
    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    parts += ["## Environment", "", f"Report written {stamp}.", "", *environment_lines(), ""]
    return "\n".join(parts)


def write_report(folder: Path) -> Path:
    """(Re)write report.md in a results folder, atomically; not in one another command (a
    sweep or benchmark) is writing in, whose own report would replace it.

    Raises:
        ResultsError: the folder is in use, or holds no results :func:`render_report` can read.
    """
    if written_elsewhere(Path(folder)):
        raise ResultsError(f"{folder}: {IN_USE}")
    target = Path(folder) / "report.md"
    write_atomic(target, render_report(folder))
    return target
