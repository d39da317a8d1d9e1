"""Plots of a run: every controller overlaid."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ...control.simulate import RunLog
from .files import atomic_path

# Long runs are drawn through at most this many bins per line (more than a figure has pixel
# columns): each bin keeps its minimum and maximum, so the drawn envelope is the same while
# matplotlib holds a fraction of the points (the long horizon's 20101 ticks cost it 85 MB).
PLOT_BINS = 2000


def envelope(t: np.ndarray, y: np.ndarray, bins: int = PLOT_BINS) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) reduced to the minimum and the maximum of each of ``bins`` runs of consecutive
    samples, in time order; unchanged when there are no more than 2 ``bins`` samples."""
    count = len(t)
    if count <= 2 * bins:
        return t, y
    per = -(-count // bins)
    padded = np.concatenate([y, np.full(bins * per - count, y[-1])]).reshape(bins, per)
    base = np.arange(bins)[:, None] * per
    picks = np.sort(np.hstack([padded.argmin(axis=1)[:, None], padded.argmax(axis=1)[:, None]]) + base, axis=1)
    index = np.minimum(picks.ravel(), count - 1)
    return t[index], y[index]


def plot_runs(logs: dict[str, RunLog], out_dir: Path) -> list[Path]:
    """ee_error.png, clearance.png (with obstacles), joints.png: every controller overlaid."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    for name, log in logs.items():
        for axis, ax in enumerate(axes):
            ax.plot(*envelope(log.time, log.error[:, axis] * 1e3), label=name, lw=0.9)
    for ax, label in zip(axes, "xyz"):
        ax.set_ylabel(f"e_{label} (mm)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, ncol=2)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle("End-effector error p_d - p")
    paths.append(save_figure(fig, out_dir / "ee_error.png"))

    first = next(iter(logs.values()))
    obstacles = list(first.scene.obstacle_ids)
    if obstacles:
        fig, axes = plt.subplots(len(obstacles), 1, figsize=(10, 2.5 * len(obstacles) + 1), sharex=True, squeeze=False)
        for name, log in logs.items():
            for j, ax in enumerate(axes[:, 0]):
                ax.plot(*envelope(log.time, log.distances[:, :, j].min(axis=1) * 1e2), label=name, lw=0.9)
        for j, ax in enumerate(axes[:, 0]):
            ax.axhline(0.0, color="k", lw=0.8)
            ax.set_ylabel(f"{obstacles[j]} (cm)")
            ax.grid(alpha=0.3)
        axes[0, 0].legend(fontsize=8, ncol=2)
        axes[-1, 0].set_xlabel("t (s)")
        fig.suptitle("Minimum arm clearance per obstacle")
        paths.append(save_figure(fig, out_dir / "clearance.png"))

    nv = first.scene.nv
    rows = max(1, (nv + 1) // 2)
    fig, axes = plt.subplots(rows, 2, figsize=(11, 2.25 * rows), sharex=True, squeeze=False)
    lower, upper = first.scene.joint_lower, first.scene.joint_upper
    for i, ax in enumerate(axes.flat[:nv]):
        for name, log in logs.items():
            ax.plot(*envelope(log.time, log.q[:, i]), label=name, lw=0.9)
        ax.axhline(lower[i], color="k", ls="--", lw=0.8)
        ax.axhline(upper[i], color="k", ls="--", lw=0.8)
        ax.set_ylabel(f"q{i + 1} (rad)")
        ax.grid(alpha=0.3)
    for ax in axes.flat[nv:]:
        ax.axis("off")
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
        if all("min_clearance_m" in r for r in rows):  # absent without obstacles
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


def save_figure(fig: Any, path: Path) -> Path:
    """Lay out, write (to a temporary file, then renamed) and close a figure."""
    import gc

    import matplotlib.pyplot as plt

    path = Path(path)
    fig.set_dpi(110)  # the dpi it is saved at: layout and saving share one Agg renderer
    fig.tight_layout()
    with atomic_path(path) as temporary:
        fig.savefig(temporary, dpi=110)
    plt.close(fig)
    # A closed figure is a web of reference cycles: collect it now, before the next is drawn,
    # so that long runs' figures do not pile up (the long horizon's peak memory).
    gc.collect()
    return path
