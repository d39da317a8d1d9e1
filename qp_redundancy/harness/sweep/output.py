"""A sweep's results: sweep.csv, sweep.md, sweep.json, plots and report.md."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

from ..results.files import json_text, write_atomic
from ..results.folders import writing_in
from ..results.provenance import provenance
from ..results.report import write_report
from .execute import SweepOutcome
from .plots import plot_studies, without_clearance

TABLE_METRICS = [
    ("ee_error_max_m", "EE err max (mm)", 1e3, "{:.3f}"),
    ("ee_error_rms_m", "EE err RMS (mm)", 1e3, "{:.3f}"),
    ("min_clearance_m", "min clr (cm)", 1e2, "{:.2f}"),
    ("joint_limit_violations", "limit viol.", 1, "{:d}"),
    ("joint_velocity_violations", "speed viol.", 1, "{:d}"),
    ("solver_failures", "solver fail.", 1, "{:d}"),
    ("periods_completed", "periods", 1, "{:d}"),
]


def flat_metrics(metrics: dict[str, Any]) -> dict[str, Any]:
    flat = {k: v for k, v in metrics.items() if isinstance(v, (int, float))}
    flat["endpoint_error_max_m"] = max(metrics.get("endpoint_errors_m") or [float("nan")])
    for name, value in metrics.get("min_clearance_by_obstacle_m", {}).items():
        flat[f"min_clearance_{name}_m"] = value
    flat["events"] = len(metrics.get("events", []))
    return flat


def sweep_rows(outcome: SweepOutcome) -> list[dict[str, Any]]:
    """A row per point and controller: the swept values and every scalar metric."""
    rows = []
    keys = outcome.sweep.swept_keys
    for point in outcome.sweep.points:
        base = {"study": point.study, "point": point.index + 1, "hash": point.key}
        base.update({k: json.dumps(point.overrides[k]) if k in point.overrides else "" for k in keys})
        if point.key in outcome.errors or point.key not in outcome.metrics:
            status = "failed" if point.key in outcome.errors else "not run"
            rows.append(
                {**base, "controller": "", "type": "", "status": status, "error": outcome.errors.get(point.key, "")}
            )
            continue
        for name, metrics in outcome.metrics[point.key].items():
            kind = point.experiment.controllers[name].type
            rows.append(
                {**base, "controller": name, "type": kind, "status": "ok", "error": "", **flat_metrics(metrics)}
            )
    return rows


def table_metrics(rows: list[dict[str, Any]]) -> list[tuple[str, str, float, str]]:
    """The columns of :data:`TABLE_METRICS` for ``rows``: the clearance only with obstacles."""
    absent = {"min_clearance_m"} if without_clearance(rows) else set()
    return [column for column in TABLE_METRICS if column[0] not in absent]


def rows_csv(rows: list[dict[str, Any]]) -> str:
    columns: list[str] = []
    for row in rows:
        columns += [c for c in row if c not in columns]
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns)
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f"{v:.9g}" if isinstance(v, float) else v) for k, v in row.items()})
    return buffer.getvalue()


def rows_markdown(outcome: SweepOutcome, rows: list[dict[str, Any]]) -> str:
    sweep = outcome.sweep
    title = f"# Sweep {sweep.name}" + (" (partial)" if outcome.interrupted else "")
    parts = [
        title,
        "",
        f"{len(sweep.points)} points, {outcome.cached} reused from the cache, {len(outcome.errors)} failed.",
        "",
    ]
    shown = table_metrics(rows)
    for study in sweep.studies:
        keys = [k for axis in study.axes for k in axis] or sorted({k for p in study.points for k in p})
        header = ["point", *keys, "controller", *[label for _, label, _, _ in shown]]
        lines = [f"## {study.name}", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for row in (r for r in rows if r["study"] == study.name):
            cells = [str(row["point"]), *[row.get(k, "") for k in keys], row["controller"] or row["status"]]
            if row["status"] != "ok":
                cells += [row["error"][:80] or row["status"]] + [""] * (len(shown) - 1)
            else:
                cells += [
                    "n/a" if row.get(m) is None else fmt.format(row[m] * scale if scale != 1 else row[m])
                    for m, _, scale, fmt in shown
                ]
            lines.append("| " + " | ".join(cells) + " |")
        parts += lines + [""]
    return "\n".join(parts)


def write_sweep_results(outcome: SweepOutcome, out_dir: Path, command: list[str] | None = None) -> str:
    """sweep.csv, sweep.md, sweep.json, plots and report.md (each file written atomically);
    ``command`` is the command line recorded in sweep.json (default: this process's)."""
    with writing_in(out_dir):
        rows = sweep_rows(outcome)
        markdown = rows_markdown(outcome, rows)
        write_atomic(out_dir / "sweep.csv", rows_csv(rows))
        write_atomic(out_dir / "sweep.md", markdown)
        document = {
            "sweep": outcome.sweep.definition,
            "base": outcome.sweep.base_raw,
            "partial": outcome.interrupted,
            "rows": rows,
            "provenance": provenance(command),
        }
        write_atomic(out_dir / "sweep.json", json_text(document))
        plot_studies(outcome, rows, out_dir)
        write_report(out_dir)
        return markdown
