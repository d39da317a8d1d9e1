"""A benchmark's rows (one per scene and controller) and their statistics.

A controller succeeds on a scene when the task is met throughout (no collision, the end
effector within 1 mm, no joint-limit or joint-speed violation: the failure kinds of
:mod:`qp_redundancy.harness.metrics`) and no QP solve failed.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from ..metrics import TASK_FAILURE_KINDS
from ..sweep.output import flat_metrics
from .execute import BenchmarkOutcome

FAILURE_KINDS = (*TASK_FAILURE_KINDS, "solver_failure")
TIMING_COLUMNS = ("tick_time_median_us", "tick_time_p99_us")
"""Wall-clock figures: the only columns that differ between two runs of the same rows."""

CEILING_BINS_M = (-math.inf, 0.0, 0.02, 0.04, 0.06, math.inf)
START_BINS_M = (-math.inf, 0.02, 0.05, 0.10, math.inf)
FEASIBLE_CEILING_M = 0.02
"""Scenes whose ceiling is at least this (m) count as solvable with margin: the split of
:func:`feasible_split`."""


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95 % for the default z):
    (p + z^2/2n -+ z sqrt(p (1 - p)/n + z^2/4n^2)) / (1 + z^2/n), p = successes / n."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    denominator = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    return (max(0.0, centre - half), min(1.0, centre + half))


def scene_rows(outcome: BenchmarkOutcome) -> list[dict[str, Any]]:
    """A row per scene and controller (one row with the error for a scene that failed)."""
    suite = outcome.suite
    rows: list[dict[str, Any]] = []
    for scene in suite.scenes:
        result = outcome.results.get(scene.key)
        ceiling = (result or {}).get("ceiling") or {}
        base: dict[str, Any] = {"scene": scene.index, "hash": scene.key}
        base.update({k: json.dumps(v) if isinstance(v, list) else v for k, v in scene.values.items()})
        base["overrides"] = json.dumps(scene.overrides)
        # None (an empty cell, left out of the splits) in a scene without obstacles.
        base["start_clearance_m"] = scene.start_clearance_m if math.isfinite(scene.start_clearance_m) else None
        for column in ("ceiling_m", "ceiling_line_m"):
            value = ceiling.get(column, math.nan) if ceiling else math.nan
            base[column] = -math.inf if value is None else value  # None: a point no configuration reaches
        if result is None:
            status = "failed" if scene.key in outcome.errors else "not run"
            rows.append({**base, "controller": "", "status": status, "error": outcome.errors.get(scene.key, "")})
            continue
        for name, metrics in result["metrics"].items():
            kinds = {e["kind"] for e in metrics["events"]}
            failures = {kind: kind in kinds for kind in FAILURE_KINDS}
            row = {**base, "controller": name, "type": scene.experiment.controllers[name].type, "status": "ok"}
            row["error"] = ""
            row["success"] = not any(failures.values())
            row.update(failures)
            row.update(flat_metrics(metrics))
            rows.append(row)
    return rows


def _rate(rows: list[dict[str, Any]], column: str) -> float:
    return float(np.mean([bool(r[column]) for r in rows])) if rows else math.nan


def summarise(outcome: BenchmarkOutcome, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """summary.json: per controller n, success rate with its 95 % Wilson interval, the rate
    of each failure kind, clearance median and 5th percentile (over the scenes with
    obstacles; absent without any), error median and 95th percentile, median of the
    per-scene median tick times."""
    suite = outcome.suite
    controllers: dict[str, Any] = {}
    for name in dict.fromkeys(r["controller"] for r in rows if r["status"] == "ok"):
        mine = [r for r in rows if r["controller"] == name and r["status"] == "ok"]
        successes = sum(bool(r["success"]) for r in mine)
        clearance = np.array([r["min_clearance_m"] for r in mine if "min_clearance_m" in r])
        error = np.array([r["ee_error_max_m"] for r in mine])
        low, high = wilson_interval(successes, len(mine))
        figures: dict[str, Any] = {
            "n": len(mine),
            "success_rate": successes / len(mine),
            "success_ci95": [low, high],
            "collision_rate": _rate(mine, "collision"),
            "tracking_failure_rate": _rate(mine, "tracking_lost"),
            "limit_violation_rate": float(np.mean([bool(r["joint_limit"] or r["joint_speed"]) for r in mine])),
            "solver_failure_rate": _rate(mine, "solver_failure"),
        }
        if clearance.size:
            figures["clearance_median_m"] = float(np.median(clearance))
            figures["clearance_p5_m"] = float(np.percentile(clearance, 5))
        figures["error_median_m"] = float(np.median(error))
        figures["error_p95_m"] = float(np.percentile(error, 95))
        figures["tick_median_us"] = float(np.median([r["tick_time_median_us"] for r in mine]))
        controllers[name] = figures
    return {
        "name": suite.name,
        "seed": suite.seed,
        "scenes": len(suite.scenes),
        "rejected": suite.rejected,
        "failed": sum(scene.key in outcome.errors for scene in suite.scenes),
        # By scene, not by result: scenes drawn alike share one result (one key).
        "partial": outcome.interrupted
        or any(scene.key not in outcome.results and scene.key not in outcome.errors for scene in suite.scenes),
        "controllers": controllers,
        "feasible": None
        if suite.feasibility is None
        else {"ceiling_min_m": FEASIBLE_CEILING_M, "controllers": feasible_split(rows)},
    }


def bin_label(low: float, high: float) -> str:
    if math.isinf(low):
        return f"< {high * 1e2:g} cm"
    if math.isinf(high):
        return f">= {low * 1e2:g} cm"
    return f"{low * 1e2:g}-{high * 1e2:g} cm"


def split_by(rows: list[dict[str, Any]], column: str, bins: tuple[float, ...]) -> dict[str, dict[str, Any]]:
    """Per controller and bin of ``column`` (m): scenes and successes (rows without a value
    in ``column`` are left out)."""
    out: dict[str, dict[str, Any]] = {}
    for row in rows:
        if row["status"] != "ok" or not isinstance(row[column], float) or math.isnan(row[column]):
            continue
        for low, high in zip(bins, bins[1:]):
            if low <= row[column] < high or (math.isinf(row[column]) and row[column] < 0 and math.isinf(low)):
                cell = out.setdefault(row["controller"], {}).setdefault(bin_label(low, high), [0, 0])
                cell[0] += 1
                cell[1] += bool(row["success"])
                break
    return out


def feasible_split(rows: list[dict[str, Any]], ceiling_min_m: float = FEASIBLE_CEILING_M) -> dict[str, dict[str, Any]]:
    """Per controller, on the scenes whose feasibility ceiling c is at least ``ceiling_min_m``:
    n, successes, the success rate and the medians of the clearance ratios

        r = min clearance / c   (1: the controller kept all the clearance the geometry allows),
        r_s = min clearance / min(c, c_0)

    with c_0 the clearance of the start pose: c maximises over configurations at every point,
    the first one included, while every run starts from the fixed start pose, so no controller
    keeps more than c_0; r_s measures against that bound (the same scenes, less any whose start
    pose touches an obstacle, c_0 <= 0).

    Rows without a ceiling (not computed, or a scene that failed to run) are left out.
    """
    out: dict[str, dict[str, Any]] = {}
    for name in dict.fromkeys(r["controller"] for r in rows if r["status"] == "ok"):
        mine = [
            r
            for r in rows
            if r["controller"] == name
            and r["status"] == "ok"
            and isinstance(r["ceiling_m"], float)
            and not math.isnan(r["ceiling_m"])
            and r["ceiling_m"] >= ceiling_min_m
        ]
        successes = sum(bool(r["success"]) for r in mine)
        ratios = [r["min_clearance_m"] / r["ceiling_m"] for r in mine]
        bounds = [(r["min_clearance_m"], min(r["ceiling_m"], r["start_clearance_m"])) for r in mine]
        start_aware = [kept / bound for kept, bound in bounds if bound > 0.0]
        out[name] = {
            "n": len(mine),
            "successes": successes,
            "success_rate": successes / len(mine) if mine else math.nan,
            "clearance_ratio_median": float(np.median(ratios)) if ratios else math.nan,
            "start_aware_ratio_median": float(np.median(start_aware)) if start_aware else math.nan,
        }
    return out
