"""A run's results folder: metrics.json, per-controller CSV, plots, summary.md, report.md."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ...control.simulate import RunLog
from .files import write_folder, write_timeseries
from .plots import plot_periods, plot_runs
from .report import render_report
from .tables import per_period_csv, summary_markdown


def write_results(
    out_dir: Path,
    title: str,
    config: dict[str, Any],
    results: dict[str, dict[str, Any]],
    logs: dict[str, RunLog],
    partial: bool = False,
) -> str:
    """Write everything into a temporary folder beside ``out_dir``, then swap it in, so that a
    reader never sees half-written results. Returns the summary text."""
    summary = summary_markdown(title + (" (partial)" if partial else ""), results, logs)

    def fill(staging: Path) -> None:
        document: dict[str, Any] = {"controllers": results, "config": config}
        if partial:
            document["partial"] = True
        (staging / "metrics.json").write_text(json.dumps(document, indent=2))
        for name, log in logs.items():
            write_timeseries(staging / f"timeseries_{name}.csv", log)
        plot_runs(logs, staging)
        plot_periods(results, staging)
        (staging / "per_period.csv").write_text(per_period_csv(results))
        (staging / "summary.md").write_text(summary)
        (staging / "report.md").write_text(render_report(staging))

    write_folder(out_dir, fill)
    return summary
