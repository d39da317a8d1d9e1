"""Tables and text of a run: the summary table, where the task was not met, arrivals,
per-period rows."""

from __future__ import annotations

import csv
import io
import math
from typing import Any

from ...control.simulate import RunLog
from ..metrics import TASK_FAILURE_KINDS, arrival_ticks

SUMMARY_ROWS: list[tuple[str, str, float, str]] = [
    # (metric, label, scale, format)
    ("ee_error_max_m", "EE error max (mm)", 1e3, "{:.3f}"),
    ("ee_error_rms_m", "EE error RMS (mm)", 1e3, "{:.3f}"),
    ("ee_orientation_error_max_rad", "EE orientation error max (deg)", 180 / math.pi, "{:.3f}"),
    ("endpoint_error_max_m", "EE error at PA/PB, max (mm)", 1e3, "{:.4f}"),
    ("min_clearance_m", "min clearance (cm)", 1e2, "{:.2f}"),
    ("min_clearance_by_obstacle_m", "min clearance {label} (cm)", 1e2, "{:.2f}"),  # a row per obstacle
    ("joint_limit_violations", "joint-limit violations (ticks)", 1, "{:d}"),
    ("joint_velocity_violations", "joint-speed violations (ticks)", 1, "{:d}"),
    ("min_joint_limit_margin_rad", "min joint-limit margin (rad)", 1, "{:.3f}"),
    ("max_joint_speed_rad_s", "max joint speed (rad/s)", 1, "{:.3f}"),
    ("tick_time_median_us", "tick time median (us)", 1, "{:.0f}"),
    ("tick_time_p99_us", "tick time p99 (us)", 1, "{:.0f}"),
    ("solver_failures", "solver failures", 1, "{:d}"),
    ("contacts", "arm-obstacle contacts (dynamic)", 1, "{:d}"),
    ("periods_completed", "periods completed", 1, "{:d}"),
    ("ee_error_growth_m_per_period", "EE error growth per period (um)", 1e6, "{:+.4f}"),
    ("clearance_change_m_per_period", "clearance change per period (mm)", 1e3, "{:+.4f}"),
    ("ticks", "ticks", 1, "{:d}"),
]

DEFINITIONS: dict[str, str] = {
    "ee_error_max_m": "largest end-effector position error |p_d - p| over every tick",
    "ee_error_rms_m": "root mean square of |p_d - p| over every tick",
    "ee_orientation_error_max_rad": "largest angle of R_d^T R, desired against actual end-effector orientation "
    "(paths that give one)",
    "endpoint_error_max_m": "largest |p_d - p| at the ticks where the reference arrives at a waypoint (PA, PB)",
    "min_clearance_m": "smallest signed distance between any arm link capsule and any obstacle (< 0: inside)",
    "min_clearance_by_obstacle_m": "smallest signed distance between any arm link capsule and this obstacle",
    "joint_limit_violations": "ticks at which a joint is beyond its range by more than 1e-6 rad",
    "joint_velocity_violations": "ticks at which a joint speed exceeds the experiment's velocity_limit by > 1e-6 rad/s",
    "min_joint_limit_margin_rad": "smallest distance of any joint to the nearer end of its range, "
    "min(q - q_min, q_max - q)",
    "max_joint_speed_rad_s": "largest |qdot_i| commanded over every joint and tick",
    "tick_time_median_us": "median wall time of one controller call (machine-dependent)",
    "tick_time_p99_us": "99th percentile of that time (machine-dependent, sensitive to load)",
    "solver_failures": "ticks at which the QP solver did not return a solution and the fallback was used",
    "contacts": "arm-obstacle contacts reported by the physics (dynamic plant only)",
    "periods_completed": "full periods of the path (PB -> PA -> PB on the line) ending before the first tick "
    "at which the task fails (error > 1 mm, clearance < 0, a joint out of range or over the speed limit)",
    "ee_error_growth_m_per_period": "Theil-Sen slope of each period's largest |p_d - p| against the period number",
    "clearance_change_m_per_period": "Theil-Sen slope of each period's smallest clearance against the period number",
    "ticks": "control ticks simulated (dt apart)",
}
"""One line per row of :data:`SUMMARY_ROWS`: what the figure measures (report.md prints them)."""


def definition_lines(results: dict[str, dict[str, Any]]) -> list[str]:
    """Markdown: the label and the definition of each row of the summary table of ``results``."""
    return [f"- **{label}**: {DEFINITIONS[key]}." for key, label, _, _, _ in _rows(results)]


def trend_lines(results: dict[str, dict[str, Any]]) -> list[str]:
    """Markdown: each controller's per-period trends with their 95 % confidence intervals."""

    def describe(metrics: dict[str, Any], key: str, scale: float, unit: str) -> str:
        interval = metrics.get(key.replace("_m_per_period", "_ci_m_per_period"))
        text = f"{metrics[key] * scale:+.3g} {unit}/period"
        if interval:
            text += f" (95 % CI {interval[0] * scale:+.3g} to {interval[1] * scale:+.3g})"
        return text

    out = []
    for name, metrics in results.items():
        count = len(metrics.get("per_period", []))
        if count < 2:
            continue
        text = (
            f"- {name} ({count} periods): error growth {describe(metrics, 'ee_error_growth_m_per_period', 1e6, 'um')}"
        )
        if "clearance_change_m_per_period" in metrics:  # absent without obstacles
            text += f"; clearance change {describe(metrics, 'clearance_change_m_per_period', 1e3, 'mm')}"
        out.append(text)
    return out


def _value(metrics: dict[str, Any], key: str, obstacle: str | None) -> Any:
    if key == "endpoint_error_max_m":
        return max(metrics["endpoint_errors_m"], default=None)
    if obstacle is not None:
        return metrics.get(key, {}).get(obstacle)
    return metrics.get(key)


def _cell(metrics: dict[str, Any], key: str, scale: float, fmt: str, obstacle: str | None = None) -> str:
    value = _value(metrics, key, obstacle)
    if value is None:
        return "-"
    return fmt.format(value * scale if scale != 1 else value)


def _rows(results: dict[str, dict[str, Any]]) -> list[tuple[str, str, float, str, str | None]]:
    """The rows of the summary table: those some controller has a figure for (no clearance
    rows without obstacles), one clearance row per obstacle, by its label."""
    first = next(iter(results.values()), {})
    rows: list[tuple[str, str, float, str, str | None]] = []
    for key, label, scale, fmt in SUMMARY_ROWS:
        if key == "min_clearance_by_obstacle_m":
            labels = first.get("obstacle_labels", {})
            for obstacle in first.get(key, {}):
                rows.append((key, label.format(label=labels.get(obstacle, obstacle)), scale, fmt, obstacle))
        elif key == "endpoint_error_max_m":
            rows.append((key, f"EE error at {first.get('arrivals_at', 'PA/PB')}, max (mm)", scale, fmt, None))
        elif any(key in m for m in results.values()):
            rows.append((key, label, scale, fmt, None))
    return rows


def summary_table(results: dict[str, dict[str, Any]]) -> str:
    """One markdown table, a column per controller."""
    names = list(results)
    lines = ["| metric | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for key, label, scale, fmt, obstacle in _rows(results):
        cells = " | ".join(_cell(results[n], key, scale, fmt, obstacle) for n in names)
        lines.append(f"| {label} | {cells} |")
    return "\n".join(lines)


def arrival_lines(name: str, log: RunLog) -> list[str]:
    """The report-style line for every arrival at a waypoint (PA or PB on the line)."""
    out = []
    for tick, label in arrival_ticks(log):
        x, y, z = log.actual[tick]
        out.append(f"{name}: reached {label} at t = {log.time[tick]:.2f} s: x = {x:.6f}, y = {y:.6f}, z = {z:.6f}")
    return out


def event_lines(results: dict[str, dict[str, Any]], limit: int = 5) -> list[str]:
    """Plain statements of where each controller did not meet the task, then its other events."""
    out = []
    for name, metrics in results.items():
        failures = [e for e in metrics["events"] if e["kind"] in TASK_FAILURE_KINDS]
        others = [e for e in metrics["events"] if e["kind"] not in TASK_FAILURE_KINDS]
        if failures:
            out.append(f"{name}: the task could not be met:")
            out += [f"  from t = {e['time']:.2f} s (tick {e['tick']}), {e['kind']}: {e['message']}" for e in failures]
        if others:
            out.append(f"{name}: {len(others)} solver or numerical event(s), handled (first ones below):")
            out += [f"  tick {e['tick']} (t = {e['time']:.2f} s) {e['kind']}: {e['message']}" for e in others[:limit]]
    return out


ARRIVALS_SHOWN = 12  # per controller, first and last half each, for long runs


def summary_markdown(title: str, results: dict[str, dict[str, Any]], arrivals: dict[str, list[str]]) -> str:
    """summary.md: the table, where the task was not met and, per controller, its
    :func:`arrival_lines` (``arrivals``; a long run's first and last ones)."""
    parts = [f"# {title}", "", summary_table(results), ""]
    events = event_lines(results)
    if events:
        parts += ["## Where the task was not met", "", "```", *events, "```", ""]
    at = next(iter(results.values()), {}).get("arrivals_at", "PA/PB")
    parts += [f"## Arrivals at {'PA / PB' if at == 'PA/PB' else at}", "", "```"]
    for name, lines in arrivals.items():
        if len(lines) > 2 * ARRIVALS_SHOWN:
            half = ARRIVALS_SHOWN
            lines = (
                lines[:half]
                + [f"{name}: ... {len(lines) - 2 * half} more arrivals (timeseries_{name}.csv) ..."]
                + lines[-half:]
            )
        parts += lines
    parts += ["```", ""]
    return "\n".join(parts)


def per_period_table(results: dict[str, dict[str, Any]], every: int | None = None) -> str:
    """Markdown: a row per period (every ``every``-th, first and last kept, for long runs)."""
    names = [n for n in results if results[n].get("per_period")]
    if not names:
        return ""
    count = max(len(results[n]["per_period"]) for n in names)
    every = every or (1 if count <= 20 else 10)
    keep = sorted({0, count - 1, *range(every - 1, count, every)})
    header = "| period | " + " | ".join(f"{n} err (mm) | {n} clr (cm)" for n in names) + " |"
    lines = [header, "|---|" + "---|---|" * len(names)]
    for index in keep:
        cells = []
        for n in names:
            rows = results[n]["per_period"]
            if index < len(rows):
                clearance = rows[index].get("min_clearance_m")
                cells += [
                    f"{rows[index]['ee_error_max_m'] * 1e3:.4f}",
                    "-" if clearance is None else f"{clearance * 1e2:.2f}",
                ]
            else:
                cells += ["", ""]
        lines.append(f"| {index + 1} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def per_period_csv(results: dict[str, dict[str, Any]]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(["controller", "period", "ee_error_max_m", "min_clearance_m"])
    for name, metrics in results.items():
        for row in metrics.get("per_period", []):
            clearance = row.get("min_clearance_m")
            cells = [f"{row['ee_error_max_m']:.9g}", "" if clearance is None else f"{clearance:.9g}"]
            writer.writerow([name, row["period"], *cells])
    return buffer.getvalue()


def aligned_table(results: dict[str, dict[str, Any]]) -> str:
    """The summary table as markdown with padded columns (numbers right-aligned), for a
    terminal: the same rows and figures as :func:`summary_table`, each label with its unit."""
    names = list(results)
    rows = [["metric (unit)", *names]]
    rows += [
        [label, *(_cell(results[n], key, scale, fmt, obstacle) for n in names)]
        for key, label, scale, fmt, obstacle in _rows(results)
    ]
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]

    def line(cells: list[str]) -> str:
        padded = [cells[0].ljust(widths[0])] + [c.rjust(w) for c, w in zip(cells[1:], widths[1:])]
        return "| " + " | ".join(padded) + " |"

    rule = "|" + "|".join(["-" * (widths[0] + 2)] + ["-" * (w + 1) + ":" for w in widths[1:]]) + "|"
    return "\n".join([line(rows[0]), rule, *(line(r) for r in rows[1:])])


def outcome_lines(results: dict[str, dict[str, Any]]) -> list[str]:
    """One line per controller: whether it met the task and, if not, each way it failed
    first (kind and time); the number of handled solver or numerical events."""
    width = max((len(n) for n in results), default=0)
    out = []
    for name, metrics in results.items():
        failures = [e for e in metrics["events"] if e["kind"] in TASK_FAILURE_KINDS]
        handled = len(metrics["events"]) - len(failures)
        if failures:
            text = "did not meet the task: " + ", ".join(f"{e['kind']} from t = {e['time']:.2f} s" for e in failures)
        else:
            text = "met the task"
        if handled:
            text += f"; {handled} solver or numerical event(s) handled"
        out.append(f"{name.ljust(width)}  {text}")
    return out
