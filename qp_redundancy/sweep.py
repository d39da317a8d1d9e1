"""Parameter sweeps: a base experiment, points over dotted config keys, run in parallel,
cached by a hash of each point's resolved configuration."""

from __future__ import annotations

import copy
import csv
import hashlib
import io
import itertools
import json
import os
import sys
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from . import __version__
from .config import ConfigError, Experiment, apply_overrides, experiment_from_dict, read_yaml, set_path

SWEEP_KEYS = {"name", "base", "set", "studies", "grid", "zip", "points"}
STUDY_KEYS = {"grid", "zip", "points"}
TABLE_METRICS = [
    ("ee_error_max_m", "EE err max (mm)", 1e3, "{:.3f}"),
    ("ee_error_rms_m", "EE err RMS (mm)", 1e3, "{:.3f}"),
    ("min_clearance_m", "min clr (cm)", 1e2, "{:.2f}"),
    ("joint_limit_violations", "limit viol.", 1, "{:d}"),
    ("joint_velocity_violations", "speed viol.", 1, "{:d}"),
    ("solver_failures", "solver fail.", 1, "{:d}"),
    ("periods_completed", "periods", 1, "{:d}"),
]


@dataclass
class Point:
    """One configuration of a sweep: the study it belongs to and its overrides."""

    study: str
    index: int
    overrides: dict[str, Any]
    experiment: Experiment
    key: str  # hash of the resolved configuration


@dataclass
class Study:
    name: str
    axes: list[list[str]]  # each axis: one key, or the keys of a zipped group
    points: list[dict[str, Any]]


@dataclass
class Sweep:
    name: str
    source: str
    definition: dict[str, Any]
    base_raw: dict[str, Any]
    base_dir: Path
    studies: list[Study]
    points: list[Point] = field(default_factory=list)

    @property
    def swept_keys(self) -> list[str]:
        keys: list[str] = []
        for study in self.studies:
            for point in study.points:
                keys += [k for k in point if k not in keys]
        return keys


def config_hash(experiment: Experiment) -> str:
    """Identity of a point: the resolved configuration and this package's version."""
    text = json.dumps({"config": experiment.resolved(), "version": __version__}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _expand_study(name: str, body: Any, source: str) -> Study:
    where = f"studies.{name}" if name else ""
    if not isinstance(body, dict) or not body:
        raise ConfigError(source, where or "grid", "expected a mapping with grid, zip or points")
    for key in body:
        if key not in STUDY_KEYS:
            raise ConfigError(source, f"{where}.{key}".strip("."), f"unknown key; expected one of {', '.join(sorted(STUDY_KEYS))}")
    axes: list[list[str]] = []
    factors: list[list[dict[str, Any]]] = []
    grid = body.get("grid") or {}
    if not isinstance(grid, dict):
        raise ConfigError(source, f"{where}.grid".strip("."), "expected a mapping of dotted keys to lists of values")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(source, f"{where}.grid.{key}".strip("."), "expected a non-empty list of values")
        axes.append([key])
        factors.append([{key: v} for v in values])
    zipped = body.get("zip") or {}
    if not isinstance(zipped, dict):
        raise ConfigError(source, f"{where}.zip".strip("."), "expected a mapping of dotted keys to equal-length lists")
    if zipped:
        lengths = {key: len(v) if isinstance(v, list) else -1 for key, v in zipped.items()}
        if min(lengths.values()) < 1 or len(set(lengths.values())) != 1:
            raise ConfigError(source, f"{where}.zip".strip("."), f"expected non-empty lists of one length, got {lengths}")
        axes.append(list(zipped))
        count = next(iter(lengths.values()))
        factors.append([{key: zipped[key][i] for key in zipped} for i in range(count)])
    points = [dict(itertools.chain.from_iterable(d.items() for d in combo)) for combo in itertools.product(*factors)] if factors else []
    explicit = body.get("points") or []
    if not isinstance(explicit, list) or not all(isinstance(p, dict) and p for p in explicit):
        raise ConfigError(source, f"{where}.points".strip("."), "expected a list of non-empty mappings of dotted keys to values")
    points += [dict(p) for p in explicit]
    if not points:
        raise ConfigError(source, where or "grid", "the study has no points")
    return Study(name or "sweep", axes, points)


def load_sweep(path: str | Path, overrides: list[str] | None = None) -> Sweep:
    """Read and validate a sweep file: every point is expanded and validated up front."""
    path = Path(path)
    source = str(path)
    raw = read_yaml(path)
    if not isinstance(raw, dict):
        raise ConfigError(source, "", "expected a mapping with base and studies (or grid / zip / points)")
    for key in raw:
        if key not in SWEEP_KEYS:
            raise ConfigError(source, str(key), f"unknown key; expected one of {', '.join(sorted(SWEEP_KEYS))}")
    if "base" not in raw or not isinstance(raw["base"], str):
        raise ConfigError(source, "base", "expected the path of a base experiment file")
    base_path = (path.parent / raw["base"]) if not Path(raw["base"]).is_absolute() else Path(raw["base"])
    base_raw = read_yaml(base_path)
    if not isinstance(base_raw, dict):
        raise ConfigError(str(base_path), "", "expected a mapping of experiment keys")
    for key, value in (raw.get("set") or {}).items():
        set_path(base_raw, str(key), value, source)
    apply_overrides(base_raw, overrides or [], source)
    if "studies" in raw:
        if not isinstance(raw["studies"], dict) or not raw["studies"]:
            raise ConfigError(source, "studies", "expected a non-empty mapping of study names to grid / zip / points")
        studies = [_expand_study(str(n), body, source) for n, body in raw["studies"].items()]
    else:
        studies = [_expand_study("", {k: raw[k] for k in STUDY_KEYS if k in raw}, source)]
    name = str(raw.get("name") or path.stem)
    sweep = Sweep(name, source, raw, base_raw, base_path.parent, studies)
    for study in studies:
        for index, overrides_ in enumerate(study.points):
            point_raw = copy.deepcopy(base_raw)
            for key, value in overrides_.items():
                set_path(point_raw, key, value, source)
            label = f"{source} [{study.name} point {index + 1}: {_describe(overrides_)}]"
            experiment = experiment_from_dict(point_raw, label, base_path.parent)
            sweep.points.append(Point(study.name, index, overrides_, experiment, config_hash(experiment)))
    return sweep


def _describe(overrides: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in overrides.items())


def _run_point(experiment: Experiment) -> dict[str, Any]:
    """Worker: every controller of one point; metrics per controller (the per-tick logs stay
    in the worker)."""
    from .runner import run_experiment

    result = run_experiment(experiment)
    if result.interrupted:
        raise KeyboardInterrupt
    return result.metrics


@dataclass
class SweepOutcome:
    sweep: Sweep
    metrics: dict[str, dict[str, Any]] = field(default_factory=dict)  # point key -> controller -> metrics
    errors: dict[str, str] = field(default_factory=dict)
    cached: int = 0
    interrupted: bool = False


def _cache_path(out_dir: Path, key: str) -> Path:
    return out_dir / "points" / f"{key}.json"


def run_sweep(
    sweep: Sweep, out_dir: Path, workers: int | None = None, force: bool = False,
    progress: Callable[[int, int, SweepOutcome], None] | None = None,
) -> SweepOutcome:
    """Run every point not already cached in ``out_dir``/points (unless ``force``), in a
    process pool; each finished point is cached at once, so an interrupted sweep resumes."""
    from .report import write_atomic

    outcome = SweepOutcome(sweep)
    pending: dict[str, Experiment] = {}
    for point in sweep.points:
        cache = _cache_path(out_dir, point.key)
        if not force and cache.is_file():
            outcome.metrics[point.key] = json.loads(cache.read_text())["metrics"]
            outcome.cached += 1
        else:
            pending.setdefault(point.key, point.experiment)
    total = len({p.key for p in sweep.points})
    if progress:
        progress(len(outcome.metrics), total, outcome)
    if not pending:
        return outcome
    workers = workers or os.cpu_count() or 1
    executor = ProcessPoolExecutor(max_workers=min(workers, len(pending)))
    try:
        futures = {executor.submit(_run_point, exp): key for key, exp in pending.items()}
        remaining = set(futures)
        while remaining:
            done, remaining = wait(remaining, return_when=FIRST_COMPLETED)
            for future in done:
                key = futures[future]
                try:
                    metrics = future.result()
                except KeyboardInterrupt:
                    raise
                except Exception as exc:  # a failing point is recorded; the sweep goes on
                    outcome.errors[key] = f"{type(exc).__name__}: {exc}"
                else:
                    outcome.metrics[key] = metrics
                    write_atomic(_cache_path(out_dir, key), json.dumps({"config": pending[key].resolved(), "metrics": metrics}))
                if progress:
                    progress(len(outcome.metrics) + len(outcome.errors), total, outcome)
    except KeyboardInterrupt:
        outcome.interrupted = True
        executor.shutdown(wait=False, cancel_futures=True)
        return outcome
    executor.shutdown()
    return outcome


def _flat_metrics(metrics: dict[str, Any]) -> dict[str, Any]:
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
            rows.append({**base, "controller": "", "type": "", "status": status, "error": outcome.errors.get(point.key, "")})
            continue
        for name, metrics in outcome.metrics[point.key].items():
            kind = point.experiment.controllers[name].type
            rows.append({**base, "controller": name, "type": kind, "status": "ok", "error": "", **_flat_metrics(metrics)})
    return rows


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
    parts = [title, "", f"{len(sweep.points)} points, {outcome.cached} reused from the cache, "
             f"{len(outcome.errors)} failed.", ""]
    for study in sweep.studies:
        keys = [k for axis in study.axes for k in axis] or sorted({k for p in study.points for k in p})
        header = ["point", *keys, "controller", *[label for _, label, _, _ in TABLE_METRICS]]
        lines = [f"## {study.name}", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for row in (r for r in rows if r["study"] == study.name):
            cells = [str(row["point"]), *[row.get(k, "") for k in keys], row["controller"] or row["status"]]
            if row["status"] != "ok":
                cells += [row["error"][:80] or row["status"]] + [""] * (len(TABLE_METRICS) - 1)
            else:
                cells += [fmt.format(row[m] * scale if scale != 1 else row[m]) for m, _, scale, fmt in TABLE_METRICS]
            lines.append("| " + " | ".join(cells) + " |")
        parts += lines + [""]
    return "\n".join(parts)


def plot_studies(outcome: SweepOutcome, rows: list[dict[str, Any]], out_dir: Path) -> list[Path]:
    """sweep_<study>.png: metric against value per controller (one axis), or heat maps (two)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from .report import save_figure

    paths = []
    shown = [("ee_error_max_m", "EE error max (mm)", 1e3), ("min_clearance_m", "min clearance (cm)", 1e2),
             ("periods_completed", "periods completed", 1)]
    for study in outcome.sweep.studies:
        ok = [r for r in rows if r["study"] == study.name and r["status"] == "ok"]
        if not ok or len(study.axes) not in (1, 2):
            continue
        controllers = list(dict.fromkeys(r["controller"] for r in ok))
        if len(study.axes) == 1:
            axis = study.axes[0]
            fig, axes = plt.subplots(len(shown), 1, figsize=(8, 2.6 * len(shown)), sharex=True)
            labels = list(dict.fromkeys(",".join(r[k] for k in axis) for r in ok))
            for name in controllers:
                mine = {",".join(r[k] for k in axis): r for r in ok if r["controller"] == name}
                for ax, (metric, label, scale) in zip(axes, shown):
                    ax.plot(range(len(labels)), [mine[l][metric] * scale if l in mine else np.nan for l in labels],
                            "o-", label=name)
                    ax.set_ylabel(label)
                    ax.grid(alpha=0.3)
            axes[-1].set_xticks(range(len(labels)), labels)
            axes[-1].set_xlabel(" , ".join(axis))
            axes[0].legend(fontsize=8)
        else:
            (kx,), (ky,) = study.axes if all(len(a) == 1 for a in study.axes) else ([",".join(study.axes[0])], [",".join(study.axes[1])])
            xs = list(dict.fromkeys(r.get(kx, "") for r in ok))
            ys = list(dict.fromkeys(r.get(ky, "") for r in ok))
            fig, axes = plt.subplots(len(controllers), 2, figsize=(11, 3.6 * len(controllers)), squeeze=False)
            for i, name in enumerate(controllers):
                for j, (metric, label, scale) in enumerate(shown[:2]):
                    grid = np.full((len(ys), len(xs)), np.nan)
                    for r in ok:
                        if r["controller"] == name:
                            grid[ys.index(r.get(ky, "")), xs.index(r.get(kx, ""))] = r[metric] * scale
                    image = axes[i, j].imshow(grid, origin="lower", aspect="auto", cmap="viridis")
                    for (y, x), v in np.ndenumerate(grid):
                        axes[i, j].text(x, y, f"{v:.2f}", ha="center", va="center", color="w", fontsize=7)
                    axes[i, j].set_xticks(range(len(xs)), xs)
                    axes[i, j].set_yticks(range(len(ys)), ys)
                    axes[i, j].set_xlabel(kx, fontsize=8)
                    axes[i, j].set_ylabel(ky, fontsize=8)
                    axes[i, j].set_title(f"{name}: {label}", fontsize=9)
                    fig.colorbar(image, ax=axes[i, j])
        fig.suptitle(f"{outcome.sweep.name}: {study.name}")
        paths.append(save_figure(fig, out_dir / f"sweep_{study.name}.png"))
    return paths


def write_sweep_results(outcome: SweepOutcome, out_dir: Path) -> str:
    """sweep.csv, sweep.md, sweep.json, plots and report.md (each file written atomically)."""
    from .report import write_atomic
    from .results_report import write_report

    rows = sweep_rows(outcome)
    markdown = rows_markdown(outcome, rows)
    write_atomic(out_dir / "sweep.csv", rows_csv(rows))
    write_atomic(out_dir / "sweep.md", markdown)
    document = {"sweep": outcome.sweep.definition, "base": outcome.sweep.base_raw, "partial": outcome.interrupted,
                "rows": rows}
    write_atomic(out_dir / "sweep.json", json.dumps(document, indent=2, default=str))
    plot_studies(outcome, rows, out_dir)
    write_report(out_dir)
    return markdown


def print_progress(done: int, total: int, outcome: SweepOutcome) -> None:
    width = 30
    filled = int(width * done / max(total, 1))
    bar = "#" * filled + "-" * (width - filled)
    line = f"{outcome.sweep.name}: [{bar}] {done}/{total} points ({outcome.cached} cached, {len(outcome.errors)} failed)"
    end = "\r" if sys.stderr.isatty() and done < total else "\n"
    print(line, end=end, file=sys.stderr, flush=True)
