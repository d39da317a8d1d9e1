"""Results on disk: metrics.json, per-controller CSV, plots and summary.md."""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from .simulate import RunLog

SUMMARY_ROWS: list[tuple[str, str, float, str]] = [
    # (metric, label, scale, format)
    ("ee_error_max_m", "EE error max (mm)", 1e3, "{:.3f}"),
    ("ee_error_rms_m", "EE error RMS (mm)", 1e3, "{:.3f}"),
    ("endpoint_error_max_m", "EE error at PA/PB, max (mm)", 1e3, "{:.4f}"),
    ("min_clearance_m", "min clearance (cm)", 1e2, "{:.2f}"),
    ("clearance_red", "min clearance red (cm)", 1e2, "{:.2f}"),
    ("clearance_green", "min clearance green (cm)", 1e2, "{:.2f}"),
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


def _cell(metrics: dict[str, Any], key: str, scale: float, fmt: str) -> str:
    if key == "endpoint_error_max_m":
        value = max(metrics["endpoint_errors_m"], default=float("nan"))
    elif key in ("clearance_red", "clearance_green"):
        value = metrics["min_clearance_by_obstacle_m"].get(f"obstacle_{key[10:]}", float("nan"))
    else:
        value = metrics[key]
    return fmt.format(value * scale if scale != 1 else value)


def summary_table(results: dict[str, dict[str, Any]]) -> str:
    """One markdown table, a column per controller."""
    names = list(results)
    lines = ["| metric | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for key, label, scale, fmt in SUMMARY_ROWS:
        lines.append(f"| {label} | " + " | ".join(_cell(results[n], key, scale, fmt) for n in names) + " |")
    return "\n".join(lines)


def arrival_lines(name: str, log: RunLog) -> list[str]:
    """The report-style line for every arrival at PA or PB."""
    from .metrics import arrival_ticks

    out = []
    for tick, label in arrival_ticks(log):
        x, y, z = log.actual[tick]
        out.append(f"{name}: reached {label} at t = {log.time[tick]:.2f} s: x = {x:.6f}, y = {y:.6f}, z = {z:.6f}")
    return out


TASK_FAILURE_KINDS = ("tracking_lost", "collision", "joint_limit", "joint_speed")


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


def summary_markdown(title: str, results: dict[str, dict[str, Any]], logs: dict[str, RunLog]) -> str:
    parts = [f"# {title}", "", summary_table(results), ""]
    events = event_lines(results)
    if events:
        parts += ["## Where the task was not met", "", "```", *events, "```", ""]
    parts += ["## Arrivals at PA / PB", "", "```"]
    for name, log in logs.items():
        lines = arrival_lines(name, log)
        if len(lines) > 2 * ARRIVALS_SHOWN:
            half = ARRIVALS_SHOWN
            lines = lines[:half] + [f"{name}: ... {len(lines) - 2 * half} more arrivals (timeseries_{name}.csv) ..."] + lines[-half:]
        parts += lines
    parts += ["```", ""]
    return "\n".join(parts)


def timeseries_csv(log: RunLog) -> str:
    scene = log.scene
    arm = [scene.geom_name(g) for g in scene.arm_geom_ids]
    header = ["t"] + [f"q{i+1}" for i in range(scene.nv)] + [f"qdot{i+1}" for i in range(scene.nv)]
    header += [f"pd_{a}" for a in "xyz"] + [f"p_{a}" for a in "xyz"]
    header += [f"dist_{g}_{o}" for o in scene.obstacle_ids for g in arm]
    header += [f"margin{i+1}" for i in range(scene.nv)] + ["compute_us"]
    header += [f"pos_{o}_{a}" for o in scene.obstacle_ids for a in "xyz"]
    distances = log.distances.transpose(0, 2, 1).reshape(log.ticks, -1)  # obstacle-major
    table = np.column_stack([log.time, log.q, log.qdot, log.desired, log.actual, distances, log.limit_margin,
                             log.compute_us, log.obstacle_positions.reshape(log.ticks, -1)])
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(header)
    writer.writerows([[f"{v:.9g}" for v in row] for row in table])
    return buffer.getvalue()


def plot_runs(logs: dict[str, RunLog], out_dir: Path) -> list[Path]:
    """ee_error.png, clearance.png, joints.png: every controller overlaid."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    for name, log in logs.items():
        for axis, ax in enumerate(axes):
            ax.plot(log.time, log.error[:, axis] * 1e3, label=name, lw=0.9)
    for ax, label in zip(axes, "xyz"):
        ax.set_ylabel(f"e_{label} (mm)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, ncol=2)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle("End-effector error p_d - p")
    paths.append(save_figure(fig, out_dir / "ee_error.png"))

    first = next(iter(logs.values()))
    obstacles = list(first.scene.obstacle_ids)
    fig, axes = plt.subplots(len(obstacles), 1, figsize=(10, 2.5 * len(obstacles) + 1), sharex=True, squeeze=False)
    for name, log in logs.items():
        for j, ax in enumerate(axes[:, 0]):
            ax.plot(log.time, log.distances[:, :, j].min(axis=1) * 1e2, label=name, lw=0.9)
    for j, ax in enumerate(axes[:, 0]):
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_ylabel(f"{obstacles[j]} (cm)")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8, ncol=2)
    axes[-1, 0].set_xlabel("t (s)")
    fig.suptitle("Minimum arm clearance per obstacle")
    paths.append(save_figure(fig, out_dir / "clearance.png"))

    fig, axes = plt.subplots(4, 2, figsize=(11, 9), sharex=True)
    lower, upper = first.scene.joint_lower, first.scene.joint_upper
    for i, ax in enumerate(axes.flat[:7]):
        for name, log in logs.items():
            ax.plot(log.time, log.q[:, i], label=name, lw=0.9)
        ax.axhline(lower[i], color="k", ls="--", lw=0.8)
        ax.axhline(upper[i], color="k", ls="--", lw=0.8)
        ax.set_ylabel(f"q{i + 1} (rad)")
        ax.grid(alpha=0.3)
    axes.flat[7].axis("off")
    axes.flat[0].legend(fontsize=7)
    fig.suptitle("Joint positions and their limits (dashed)")
    paths.append(save_figure(fig, out_dir / "joints.png"))
    return paths


def plot_periods(results: dict[str, dict[str, Any]], out_dir: Path) -> Path | None:
    """periods.png: per full cycle, the largest error and the smallest clearance."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not any(m.get("per_period") for m in results.values()):
        return None
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for name, metrics in results.items():
        rows = metrics.get("per_period", [])
        periods = [r["period"] for r in rows]
        top.plot(periods, [r["ee_error_max_m"] * 1e3 for r in rows], ".-", label=name, lw=0.9)
        bottom.plot(periods, [r["min_clearance_m"] * 1e2 for r in rows], ".-", label=name, lw=0.9)
    top.set_ylabel("max EE error (mm)")
    top.set_yscale("log")
    bottom.set_ylabel("min clearance (cm)")
    bottom.axhline(0.0, color="k", lw=0.8)
    bottom.set_xlabel("period")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    top.legend(fontsize=8, ncol=2)
    fig.suptitle("Per period: largest tracking error and smallest clearance")
    return save_figure(fig, out_dir / "periods.png")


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
                cells += [f"{rows[index]['ee_error_max_m'] * 1e3:.4f}", f"{rows[index]['min_clearance_m'] * 1e2:.2f}"]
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
            writer.writerow([name, row["period"], f"{row['ee_error_max_m']:.9g}", f"{row['min_clearance_m']:.9g}"])
    return buffer.getvalue()


def save_figure(fig: Any, path: Path) -> Path:
    """Lay out, write (to a temporary file, then renamed) and close a figure."""
    import matplotlib.pyplot as plt

    path = Path(path)
    fig.tight_layout()
    temporary = path.with_name(f".{path.stem}.partial{path.suffix}")
    fig.savefig(temporary, dpi=110)
    plt.close(fig)
    os.replace(temporary, path)
    return path


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(handle, "w") as stream:
            stream.write(text)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def write_results(
    out_dir: Path, title: str, config: dict[str, Any], results: dict[str, dict[str, Any]],
    logs: dict[str, RunLog], partial: bool = False,
) -> str:
    """Write everything into a temporary folder beside ``out_dir``, then swap it in, so that a
    reader never sees half-written results. Returns the summary text."""
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        document = {"controllers": results, "config": config}
        if partial:
            document["partial"] = True
        (staging / "metrics.json").write_text(json.dumps(document, indent=2))
        for name, log in logs.items():
            (staging / f"timeseries_{name}.csv").write_text(timeseries_csv(log))
        plot_runs(logs, staging)
        plot_periods(results, staging)
        (staging / "per_period.csv").write_text(per_period_csv(results))
        summary = summary_markdown(title + (" (partial)" if partial else ""), results, logs)
        (staging / "summary.md").write_text(summary)
        from .results_report import render_report

        (staging / "report.md").write_text(render_report(staging))
        if out_dir.exists():
            retired = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.old.", dir=out_dir.parent))
            os.replace(out_dir, retired / "previous")
            os.replace(staging, out_dir)
            shutil.rmtree(retired, ignore_errors=True)
        else:
            os.replace(staging, out_dir)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return summary
