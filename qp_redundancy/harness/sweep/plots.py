"""A sweep's plots: a metric against the swept value per controller (one axis), or heat maps
(two axes) labelled in words and units, the value written in each cell, on a colour scale
that starts at zero and is shared by the controllers, so that small differences look small."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from ..metrics import ERROR_THRESHOLD_M
from ..results.plots import save_figure, styles
from .execute import SweepOutcome

# The last part of a dotted key -> words and unit; other keys are spelled out from their name.
PARAMETER_WORDS: dict[str, str] = {
    "cost": "weight (cost; tracking = 1)",
    "gain": "gain (1/s)",
    "activation_distance": "activation distance (m)",
    "min_distance": "minimum distance (m)",
    "detection_distance": "detection distance (m)",
    "damping": "damping (Levenberg-Marquardt, rad^-2)",
    "k1": "K1, tracking gain (1/s)",
    "k2": "K2, first criterion gain",
    "k3": "K3, second criterion gain",
    "kc": "Kc, criterion gain (1/s)",
    "dt": "control period dt (s)",
    "periods": "periods",
    "velocity_limit": "joint-speed limit (rad/s)",
    "leg_time": "leg time (s)",
    "slack_cost": "slack cost (1/m^2)",
}

SHOWN = [
    ("ee_error_max_m", "largest EE error (mm)", 1e3, "{:.3f}"),
    ("min_clearance_m", "smallest clearance (cm)", 1e2, "{:.2f}"),
    ("periods_completed", "periods completed", 1, "{:.0f}"),
]
Shown = list[tuple[str, str, float, str]]


def without_clearance(rows: list[dict[str, Any]]) -> bool:
    """Whether rows ran and none of them has a clearance: the scene has no obstacles, so
    the clearance figures, columns and plots are left out."""
    ran = [row for row in rows if row.get("status") == "ok"]
    return bool(ran) and not any("min_clearance_m" in row for row in ran)


def shown_metrics(rows: list[dict[str, Any]]) -> Shown:
    """The figures plotted for ``rows``: those of :data:`SHOWN`, the clearance only with
    obstacles."""
    return [m for m in SHOWN if not (m[0] == "min_clearance_m" and without_clearance(rows))]


def words(key: str) -> str:
    """A dotted sweep key in words with its unit: ``controllers.*.tasks.avoid_red.cost`` ->
    "avoid_red weight (cost; tracking = 1)"."""
    parts = key.split(".")
    last = parts[-1]
    text = PARAMETER_WORDS.get(last) or last.replace("_", " ")
    if "tasks" in parts[:-1]:
        task = parts[parts.index("tasks") + 1]
        task = re.sub(r"\{([^}]*)\}", lambda m: m.group(1).replace(",", "/"), task)
        text = f"{task}: {text}"
    return text


def _heat_maps(
    fig: Any, axes: Any, ok: list[dict[str, Any]], kx: str, ky: str, controllers: list[str], shown: Shown
) -> None:
    xs = list(dict.fromkeys(r.get(kx, "") for r in ok))
    ys = list(dict.fromkeys(r.get(ky, "") for r in ok))
    for j, (metric, label, scale, fmt) in enumerate(shown[:2]):
        grids = {}
        for name in controllers:
            grid = np.full((len(ys), len(xs)), np.nan)
            for r in ok:
                if r["controller"] == name:
                    grid[ys.index(r.get(ky, "")), xs.index(r.get(kx, ""))] = r.get(metric, np.nan) * scale
            grids[name] = grid
        values = np.concatenate([g[np.isfinite(g)] for g in grids.values()])
        # Zero to the largest value (or the most negative to it): a 0.1 mm spread on a scale
        # that starts at 0 looks like the small difference it is.
        low = min(0.0, float(values.min())) if values.size else 0.0
        high = float(values.max()) if values.size and values.max() > low else low + 1.0
        for i, name in enumerate(controllers):
            ax = axes[i, j]
            image = ax.imshow(grids[name], origin="lower", aspect="auto", cmap="cividis", vmin=low, vmax=high)
            for (y, x), v in np.ndenumerate(grids[name]):
                if np.isfinite(v):
                    shade = (v - low) / (high - low) if high > low else 0.0
                    ax.text(
                        x,
                        y,
                        fmt.format(v),
                        ha="center",
                        va="center",
                        fontsize=8,
                        color="black" if shade > 0.6 else "white",
                    )
            ax.set_xticks(range(len(xs)), xs)
            ax.set_yticks(range(len(ys)), ys)
            ax.set_xlabel(words(kx), fontsize=8)
            ax.set_ylabel(words(ky), fontsize=8)
            ax.set_title(f"{name}: {label}", fontsize=9)
            fig.colorbar(image, ax=ax, label=label)


def _lines(axes: Any, ok: list[dict[str, Any]], axis: list[str], controllers: list[str], shown: Shown) -> None:
    labels = list(dict.fromkeys(",".join(r[k] for k in axis) for r in ok))
    style = styles(controllers)
    for name in controllers:
        mine = {",".join(r[k] for k in axis): r for r in ok if r["controller"] == name}
        for ax, (metric, label, scale, _) in zip(axes[:, 0], shown):
            ax.plot(
                range(len(labels)),
                [mine[lab].get(metric, np.nan) * scale if lab in mine else np.nan for lab in labels],
                marker="o",
                label=name,
                **style[name],
            )
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
    # The thresholds of the task (periods_completed counts the periods before either is crossed).
    metrics = [metric for metric, _, _, _ in shown]
    error_ax = axes[metrics.index("ee_error_max_m"), 0]
    error_ax.axhline(ERROR_THRESHOLD_M * 1e3, color="C3", ls=(0, (2, 2)), lw=1.0, label="1 mm: tracking lost")
    thresholds = [error_ax]
    if "min_clearance_m" in metrics:
        thresholds.append(axes[metrics.index("min_clearance_m"), 0])
        thresholds[-1].axhline(0.0, color="k", lw=1.0, label="0: contact")
    axes[-1, 0].set_xticks(range(len(labels)), labels)
    axes[-1, 0].set_xlabel(" and ".join(words(k) for k in axis))
    handles, names = [], []
    for ax in thresholds:
        for handle, name in zip(*ax.get_legend_handles_labels()):
            if name not in names:
                handles.append(handle)
                names.append(name)
    axes[0, 0].figure.legend(handles, names, loc="outside right upper", fontsize=8, title="controller")


def plot_studies(outcome: SweepOutcome, rows: list[dict[str, Any]], out_dir: Path) -> list[Path]:
    """sweep_<study>.png: metric against value per controller (one axis), or heat maps (two)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    shown = shown_metrics(rows)
    for study in outcome.sweep.studies:
        ok = [dict(r) for r in rows if r["study"] == study.name and r["status"] == "ok"]
        if not ok or len(study.axes) not in (1, 2):
            continue
        controllers = list(dict.fromkeys(r["controller"] for r in ok))
        if len(study.axes) == 1:
            fig, axes = plt.subplots(
                len(shown), 1, figsize=(9, 2.6 * len(shown)), sharex=True, squeeze=False, layout="constrained"
            )
            _lines(axes, ok, study.axes[0], controllers, shown)
        else:
            if not all(len(a) == 1 for a in study.axes):  # zipped groups: one axis per group
                kx, ky = ",".join(study.axes[0]), ",".join(study.axes[1])
                for r in ok:
                    r[kx], r[ky] = ",".join(r[k] for k in study.axes[0]), ",".join(r[k] for k in study.axes[1])
            else:
                (kx,), (ky,) = study.axes
            fig, axes = plt.subplots(
                len(controllers), 2, figsize=(12, 3.8 * len(controllers)), squeeze=False, layout="constrained"
            )
            _heat_maps(fig, axes, ok, kx, ky, controllers, shown)
        fig.suptitle(f"Sweep {outcome.sweep.name}, study {study.name}")
        paths.append(save_figure(fig, out_dir / f"sweep_{study.name}.png"))
    return paths
