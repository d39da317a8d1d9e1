"""A run's results folder: metrics.json, per-controller CSV, plots, summary.md, report.md and
scene.mjb, the compiled scene the run used (so that a replay never depends on the MJCF as it
is now)."""

from __future__ import annotations

import errno
import json
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import mujoco

from ...control.simulate import RunLog, mujoco_warnings
from .curves import RunCurves
from .files import json_text, write_folder, write_timeseries
from .plots import plot_periods, plot_runs
from .provenance import provenance
from .report import render_report
from .tables import arrival_lines, per_period_csv, summary_markdown

SCENE_FILE = "scene.mjb"


class StagedRun:
    """A run's results folder filled as the run goes: :meth:`add` writes a controller's time
    series as soon as its run ends and keeps only what the report and the plots take of its
    log (its arrivals and :class:`~.curves.RunCurves`), so that the full logs of a long run
    are never all held at once; :meth:`finish` writes the rest."""

    def __init__(self, staging: Path) -> None:
        self.staging = staging
        self.curves: RunCurves | None = None
        self.arrivals: dict[str, list[str]] = {}

    def add(self, name: str, log: RunLog) -> None:
        """Write ``timeseries_<name>.csv`` (and, for the first run, the scene) and keep the
        curves and arrivals of ``log``, which the caller may then drop."""
        if self.curves is None:
            with mujoco_warnings() as warnings:  # MuJoCo's own, not a MUJOCO_LOG.TXT where the user is
                mujoco.mj_saveModel(log.scene.model, str(self.staging / SCENE_FILE), None)
            if warnings:  # a full disk: MuJoCo says so and writes nothing
                raise OSError(errno.EIO, f"MuJoCo could not write it ({warnings[0]})", str(self.staging / SCENE_FILE))
            self.curves = RunCurves.starting_with(log)
        write_timeseries(self.staging / f"timeseries_{name}.csv", log)
        self.curves.add(name, log)
        self.arrivals[name] = arrival_lines(name, log)

    def finish(
        self,
        title: str,
        config: dict[str, Any],
        results: dict[str, dict[str, Any]],
        partial: bool = False,
        command: list[str] | None = None,
    ) -> str:
        """Write metrics.json, the plots, per_period.csv, summary.md and report.md; returns
        the summary text."""
        summary = summary_markdown(title + (" (partial)" if partial else ""), results, self.arrivals)
        document: dict[str, Any] = {"controllers": results, "config": config, "provenance": provenance(command)}
        if partial:
            document["partial"] = True
        (self.staging / "metrics.json").write_text(json_text(document))
        if self.curves is not None:
            plot_runs(self.curves, self.staging, config)
        plot_periods(results, self.staging)
        (self.staging / "per_period.csv").write_text(per_period_csv(results))
        (self.staging / "summary.md").write_text(summary)
        # The time series were written by this run a moment ago: not read back to be counted.
        (self.staging / "report.md").write_text(render_report(self.staging, check_series=False))
        return summary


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
    summary: list[str] = []

    def fill(staging: Path) -> None:
        staged = StagedRun(staging)
        for name, log in logs.items():
            staged.add(name, log)
        summary.append(staged.finish(title, config, results, partial, command))

    write_folder(out_dir, fill)
    return summary[0]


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
            except (ValueError, KeyError, TypeError, AttributeError, RecursionError):
                what, count = "?", ""
            return f"{kind} '{what}' written {stamp}{count}"
    return None
