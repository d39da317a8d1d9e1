"""A run's results folder: metrics.json, per-controller CSV, plots, summary.md, report.md and
scene.mjb, the compiled scene the run used (so that a replay never depends on the MJCF as it
is now)."""

from __future__ import annotations

import json
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import mujoco

from ...control.simulate import RunLog
from .files import json_text, write_folder, write_timeseries
from .plots import plot_periods, plot_runs
from .provenance import provenance
from .report import render_report
from .tables import per_period_csv, summary_markdown

SCENE_FILE = "scene.mjb"


def write_results(
    out_dir: Path,
    title: str,
    config: dict[str, Any],
    results: dict[str, dict[str, Any]],
    logs: dict[str, RunLog],
    partial: bool = False,
    command: list[str] | None = None,
) -> str:
    """Write everything into a temporary folder beside ``out_dir``, then swap it in, so that a
    reader never sees half-written results; ``command`` is the command line recorded with
    them (default: this process's). Returns the summary text."""
    summary = summary_markdown(title + (" (partial)" if partial else ""), results, logs)

    def fill(staging: Path) -> None:
        document: dict[str, Any] = {"controllers": results, "config": config, "provenance": provenance(command)}
        if partial:
            document["partial"] = True
        (staging / "metrics.json").write_text(json_text(document))
        if logs:
            mujoco.mj_saveModel(next(iter(logs.values())).scene.model, str(staging / SCENE_FILE), None)
        for name, log in logs.items():
            write_timeseries(staging / f"timeseries_{name}.csv", log)
        plot_runs(logs, staging, config)
        plot_periods(results, staging)
        (staging / "per_period.csv").write_text(per_period_csv(results))
        (staging / "summary.md").write_text(summary)
        (staging / "report.md").write_text(render_report(staging))

    write_folder(out_dir, fill)
    return summary


def describe_results(folder: Path) -> str | None:
    """In words, the results a new run into ``folder`` replaces: which run or sweep, when it
    was written and its size (None if ``folder`` holds no results)."""
    folder = Path(folder)
    for name, kind in (("metrics.json", "run"), ("sweep.json", "sweep")):
        path = folder / name
        if path.is_file():
            stamp = datetime.fromtimestamp(path.stat().st_mtime, timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")
            try:
                document = json.loads(path.read_text())
                what = document["config"]["name"] if kind == "run" else document["sweep"].get("name", folder.name)
                count = f", {len(document['controllers'])} controller(s)" if kind == "run" else ""
            except (ValueError, KeyError, TypeError, AttributeError):
                what, count = "?", ""
            return f"{kind} '{what}' written {stamp}{count}"
    return None
