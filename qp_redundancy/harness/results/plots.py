"""Plots of a run, every controller overlaid so that a reader compares them at a glance.

Each controller keeps one colour, line style and width in every figure; later controllers are
drawn thinner and dashed over earlier ones, so curves that coincide (the hierarchical and the
safety-first QP on the report's scenario) both stay visible. Legends sit outside the axes.
Thresholds that decide the metrics are drawn: 1 mm of tracking error, zero clearance, the
distance tasks' activation and minimum distances, the joint-speed limit. Runs longer than
:data:`~.curves.ENVELOPE_PERIODS` periods are drawn as their minimum-maximum envelope per
period, with the last period in full (:mod:`.curves` reduces each log to what is drawn).
"""

from __future__ import annotations

import gc
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..metrics import ERROR_THRESHOLD_M
from .curves import Curve, RunCurves
from .files import atomic_path
from .locks import held_signals

MIN_FRACTION_SPAN = 0.02  # joints.png: the smallest y-span, as a fraction of a joint's range
# Widths decrease and every curve after the first has gaps: a later curve lies thinner, and
# broken, on an earlier one, so that both show where they coincide.
LINESTYLES = ("-", (0, (5, 2)), "-", (0, (4, 2)), (0, (1, 1.3)), (0, (6, 2, 1, 2)), (0, (2, 2)), (0, (8, 3)))


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def styles(names: list[str]) -> dict[str, dict[str, Any]]:
    """Matplotlib line properties per controller: its own colour, style and width."""
    colours = [f"C{i}" for i in range(10)]
    return {
        name: {"color": colours[i % 10], "ls": LINESTYLES[i % len(LINESTYLES)], "lw": max(0.9, 3.0 - 0.5 * i)}
        for i, name in enumerate(names)
    }


def draw(row: Any, curve: Curve, style: dict[str, Any], label: str | None = None) -> None:
    """One controller's ``curve`` in the panel ``row``: in full in ``row[0]``, or for a long
    run the smallest and largest value of each period as two thin lines in ``row[0]`` and the
    last period in full in ``row[1]``."""
    if curve.envelope is None:
        row[0].plot(curve.time_s, curve.values, label=label, **style)
        return
    middles_s, low, high = curve.envelope
    thin = {**style, "lw": max(0.6, style["lw"] * 0.5)}
    row[0].plot(middles_s, low, label=label, **thin)
    row[0].plot(middles_s, high, label=None, **thin)
    row[1].plot(curve.time_s, curve.values, **style)


def _figure_rows(curves: RunCurves, rows: int, cols: int, size: tuple[float, float]) -> tuple[Any, Any]:
    """Axes for ``rows`` x ``cols`` panels; for long runs each panel becomes an envelope axis
    and, beside it, a narrower axis with the last period (axes[r, 2 c] and axes[r, 2 c + 1])."""
    if not curves.long:
        return _figure(rows, cols, size, sharex=True)
    width = size[0] * 1.25
    fig, axes = _figure(rows, 2 * cols, (width, size[1]), gridspec_kw={"width_ratios": [3, 1] * cols})
    for c in range(cols):
        for r in range(rows):
            axes[r, 2 * c].sharex(axes[0, 2 * c])
            axes[r, 2 * c + 1].sharex(axes[0, 2 * c + 1])
            axes[r, 2 * c + 1].sharey(axes[r, 2 * c])
        axes[0, 2 * c + 1].set_title("last period, in full", fontsize=8)
    return fig, axes


def panels(axes: Any, curves: RunCurves) -> list[Any]:
    """The panels of :func:`_figure_rows` in reading order, each a list of its axes."""
    if not curves.long:
        return [[ax] for ax in axes.flat]
    return [[axes[r, 2 * c], axes[r, 2 * c + 1]] for r in range(axes.shape[0]) for c in range(axes.shape[1] // 2)]


def _legend(fig: Any, axes: Any, note: str = "") -> None:
    """One legend for the figure, outside the axes on the right."""
    handles, labels = np.ravel(axes)[0].get_legend_handles_labels()
    seen = dict(zip(labels, handles))
    for ax in np.ravel(axes)[1:]:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(lab, h)
    title = "controller" + (f"\n{note}" if note else "")
    fig.legend(list(seen.values()), list(seen), loc="outside right upper", fontsize=8, title=title, title_fontsize=8)


def _envelope_note(curves: RunCurves) -> str:
    return "left: smallest and largest\nvalue of each period" if curves.long else ""


def distance_thresholds(config: dict[str, Any], obstacle: str) -> dict[str, float]:
    """The distances (m) the controllers of ``config`` act on for ``obstacle``: each distance
    task's activation distance (soft) or minimum distance (inequality), and collision limits."""
    out: dict[str, float] = {}
    for name, controller in (config.get("controllers") or {}).items():
        for task in (controller.get("tasks") or {}).values():
            # A task removed with ``null`` stays in the resolved configuration as None.
            if (
                not isinstance(task, dict)
                or task.get("type") != "obstacle_distance"
                or task.get("obstacle") != obstacle
            ):
                continue
            if task.get("mode") == "inequality":
                out.setdefault(f"min distance {task['min_distance'] * 100:g} cm", task["min_distance"])
            else:
                value = task["activation_distance"]
                out.setdefault(f"activation distance {value * 100:g} cm", value)
        limit = controller.get("collision_limit")
        if isinstance(limit, dict) and "min_distance" in limit:
            out.setdefault(f"collision limit {limit['min_distance'] * 100:g} cm ({name})", limit["min_distance"])
    return out


def _threshold(row: Any, value: float, label: str, colour: str = "0.35", ls: Any = (0, (2, 2))) -> None:
    for ax in row if isinstance(row, list) else [row]:
        ax.axhline(value, color=colour, ls=ls, lw=1.0, zorder=0)
    ax.annotate(
        label,
        (1.0, value),
        xycoords=("axes fraction", "data"),
        xytext=(-3, 2),
        textcoords="offset points",
        ha="right",
        va="bottom",
        fontsize=7,
        color=colour,
    )


def _figure(rows: int, cols: int, size: tuple[float, float], **kwargs: Any) -> tuple[Any, Any]:
    return _pyplot().subplots(rows, cols, figsize=size, layout="constrained", squeeze=False, **kwargs)


def _finish_rows(rows: list[list[Any]], xlabel_rows: list[list[Any]]) -> None:
    for row in rows:
        for ax in row:
            ax.grid(alpha=0.3)
        for ax in row[1:]:
            ax.tick_params(labelleft=False)
    for row in xlabel_rows:
        row[0].set_xlabel("t (s)")
        for ax in row[1:]:
            ax.set_xlabel("t (s)")


def plot_error(curves: RunCurves, out_dir: Path) -> Path:
    """ee_error.png: |p_d - p| on a log scale with the 1 mm threshold, then each component."""
    style = styles(list(curves.panels))
    fig, axes = _figure_rows(curves, 4, 1, (11, 8.5))
    rows = panels(axes, curves)
    for name, figures in curves.panels.items():
        draw(rows[0], figures["ee_error"][0], style[name], name)
        for axis in range(3):
            draw(rows[axis + 1], figures["ee_error"][axis + 1], style[name])
    rows[0][0].set_yscale("log")
    _threshold(rows[0], ERROR_THRESHOLD_M * 1e3, "1 mm: tracking lost above", "C3")
    rows[0][0].set_ylim(top=max(rows[0][0].get_ylim()[1], 3 * ERROR_THRESHOLD_M * 1e3))
    rows[0][0].set_ylabel("|p_d - p| (mm)")
    for axis, label in enumerate("xyz"):
        rows[axis + 1][0].set_ylabel(f"e_{label} (mm)")
    _finish_rows(rows, rows[-1:])
    _legend(fig, axes, _envelope_note(curves))
    fig.suptitle("End-effector error p_d - p: its norm against the 1 mm threshold, then per axis")
    return save_figure(fig, out_dir / "ee_error.png")


def plot_clearance(curves: RunCurves, out_dir: Path, config: dict[str, Any]) -> Path:
    """clearance.png: per obstacle, the arm's smallest distance to it, with the thresholds."""
    style = styles(list(curves.panels))
    obstacles = curves.obstacles
    fig, axes = _figure_rows(curves, len(obstacles), 1, (11, 2.8 * len(obstacles) + 1))
    rows = panels(axes, curves)
    for name, figures in curves.panels.items():
        for j, row in enumerate(rows):
            draw(row, figures["clearance"][j], style[name], name)
    for j, row in enumerate(rows):
        _threshold(row, 0.0, "0: contact", "k", "-")
        for label, value in distance_thresholds(config, obstacles[j]).items():
            _threshold(row, value * 1e2, label)
        row[0].set_ylabel(f"{obstacles[j]} (cm)")
    _finish_rows(rows, rows[-1:])
    _legend(fig, axes, _envelope_note(curves))
    fig.suptitle("Smallest distance between the arm's links and each obstacle (< 0: inside)")
    return save_figure(fig, out_dir / "clearance.png")


def _joint_grid(
    curves: RunCurves,
    out_dir: Path,
    file: str,
    title: str,
    ylabel: str,
    decorate: Callable[[list[Any], int], None],
) -> Path:
    """A panel per joint, in two columns, of the curves of figure ``file`` (named by its stem)."""
    style = styles(list(curves.panels))
    grid_rows = max(1, (curves.nv + 1) // 2)
    fig, axes = _figure_rows(curves, grid_rows, 2, (12, 2.25 * grid_rows))
    rows = panels(axes, curves)
    for i, row in enumerate(rows[: curves.nv]):
        for name, figures in curves.panels.items():
            draw(row, figures[Path(file).stem][i], style[name], name)
        decorate(row, i)
        row[0].set_ylabel(ylabel.format(i=i + 1))
    for row in rows[curves.nv :]:
        for ax in row:
            ax.axis("off")
    used = rows[: curves.nv]
    for row in used[-2:]:  # the last panel of each column carries the time axis
        for ax in row:
            ax.xaxis.set_tick_params(labelbottom=True)
    _finish_rows(used, used[-2:])
    _legend(fig, axes, _envelope_note(curves))
    fig.suptitle(title)
    return save_figure(fig, out_dir / file)


def plot_joints(curves: RunCurves, out_dir: Path) -> Path:
    """joints.png: each joint as a fraction of its range (0 = lower limit, 1 = upper), the
    axis fitted to the motion so that small motions show; a limit is drawn when near."""
    lower, upper = curves.joint_lower, curves.joint_upper

    def decorate(row: list[Any], i: int) -> None:
        ax = row[0]
        low, high = ax.get_ylim()
        if high - low < MIN_FRACTION_SPAN:  # a joint that barely moves is drawn flat, not as noise
            middle = (low + high) / 2
            low, high = middle - MIN_FRACTION_SPAN / 2, middle + MIN_FRACTION_SPAN / 2
            ax.set_ylim(low, high)
        ax.ticklabel_format(axis="y", useOffset=False)
        if not np.isfinite(upper[i] - lower[i]):
            ax.set_title("no range: angle in rad", fontsize=8)
            ax.set_ylabel(f"q{i + 1} (rad)")
            return
        for value, label in ((0.0, "lower limit"), (1.0, "upper limit")):
            if min(abs(value - low), abs(value - high)) < 0.1 or low <= value <= high:
                _threshold(row, value, label, "k")
        ax.set_title(f"range {np.degrees(lower[i]):.0f} to {np.degrees(upper[i]):.0f} deg", fontsize=8)

    return _joint_grid(
        curves,
        out_dir,
        "joints.png",
        "Joint positions as a fraction of each joint's range (0: lower limit, 1: upper)",
        "q{i} (fraction)",
        decorate,
    )


def plot_joint_speeds(curves: RunCurves, out_dir: Path) -> Path:
    """joint_speed.png: each joint's commanded velocity against the speed limit +-v_max."""

    def decorate(row: list[Any], i: int) -> None:
        limit = float(np.broadcast_to(curves.velocity_limit, (curves.nv,))[i])  # one for all, or per joint
        _threshold(row, limit, f"limit {limit:.2f} rad/s", "C3")
        _threshold(row, -limit, f"-{limit:.2f} rad/s", "C3")

    return _joint_grid(
        curves,
        out_dir,
        "joint_speed.png",
        "Commanded joint velocities against the joint-speed limit",
        "qdot{i} (rad/s)",
        decorate,
    )


def plot_runs(curves: RunCurves, out_dir: Path, config: dict[str, Any] | None = None) -> list[Path]:
    """ee_error.png, clearance.png (with obstacles), joints.png, joint_speed.png: every controller overlaid.

    Args:
        curves: what is drawn of each controller's run (:meth:`RunCurves.of` its logs).
        out_dir: the folder the figures are written to.
        config: the resolved experiment, for the distance thresholds.

    Returns:
        The figures' paths.
    """
    clearance = [plot_clearance(curves, out_dir, config or {})] if curves.obstacles else []
    return [plot_error(curves, out_dir), *clearance, plot_joints(curves, out_dir), plot_joint_speeds(curves, out_dir)]


def plot_periods(results: dict[str, dict[str, Any]], out_dir: Path) -> Path | None:
    """periods.png: per full cycle, the largest error and the smallest clearance."""
    if not any(m.get("per_period") for m in results.values()):
        return None
    style = styles(list(results))
    fig, axes = _figure(2, 1, (11, 6.5), sharex=True)
    top, bottom = axes[0, 0], axes[1, 0]
    for name, metrics in results.items():
        rows = metrics.get("per_period", [])
        periods = np.array([r["period"] for r in rows], dtype=float)
        marker = "o" if len(rows) <= 30 else None
        top.plot(periods, [r["ee_error_max_m"] * 1e3 for r in rows], marker=marker, ms=3, label=name, **style[name])
        if all("min_clearance_m" in r for r in rows):  # absent without obstacles
            bottom.plot(periods, [r["min_clearance_m"] * 1e2 for r in rows], marker=marker, ms=3, **style[name])
    _threshold(top, ERROR_THRESHOLD_M * 1e3, "1 mm", "C3")
    top.set_ylabel("largest |p_d - p| (mm)")
    top.set_yscale("log")
    _threshold(bottom, 0.0, "0: contact", "k", "-")
    bottom.set_ylabel("smallest clearance (cm)")
    bottom.set_xlabel("period (one PB -> PA -> PB cycle)")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    _legend(fig, axes)
    fig.suptitle("Per period: largest tracking error and smallest clearance")
    return save_figure(fig, out_dir / "periods.png")


def save_figure(fig: Any, path: Path) -> Path:
    """Lay out, write (to a temporary file, then renamed) and close a figure."""
    plt = _pyplot()
    path = Path(path)
    if fig.get_layout_engine() is None:
        fig.tight_layout()
    with atomic_path(path) as temporary, warnings.catch_warnings():
        # Extreme axis ranges (a speed limit of 1e300 rad/s drawn as a line) leave no room for
        # the layout; matplotlib then draws it as it can and says so on stderr.
        warnings.filterwarnings("ignore", message=".*constrained_layout not applied", category=UserWarning)
        fig.savefig(temporary, dpi=110)
    plt.close(fig)
    # A figure's artists form reference cycles: collect them now, so that the next figure
    # reuses their memory instead of stacking on it (about 10 MB per run figure). Ctrl-C and
    # SIGTERM wait until the collection is done: raised inside one of matplotlib's weakref
    # callbacks, the interrupt would be printed as an ignored exception and lost.
    with held_signals():
        gc.collect()
    return path
