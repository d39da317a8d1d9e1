"""A benchmark's files: benchmark.csv, summary.json, summary.md, benchmark.json, plots and
report.md, each written atomically."""

from __future__ import annotations

import json
import math
import shlex
from pathlib import Path
from typing import Any

from ..results.files import json_text, write_atomic
from ..results.folders import writing_in
from ..results.plots import save_figure
from ..results.report import write_report
from ..sweep.output import rows_csv
from .execute import BenchmarkOutcome
from .summary import CEILING_BINS_M, START_BINS_M, bin_label, scene_rows, split_by, summarise

WORST_SHOWN = 10


def command_line(outcome: BenchmarkOutcome, row: dict[str, Any]) -> str:
    """The ``qp-redundancy run`` command that reproduces a row's scene."""
    sets = " ".join(f"--set {shlex.quote(s)}" for s in json.loads(row["overrides"]))
    return f"qp-redundancy run {shlex.quote(str(outcome.suite.base_path))} {sets}"


def _pct(rate: float) -> str:
    return "" if math.isnan(rate) else f"{rate * 100:.0f} %"


def summary_table(summary: dict[str, Any]) -> str:
    """The main table: a row per controller (the clearance column only with obstacles)."""
    clearance = any("clearance_median_m" in c for c in summary["controllers"].values())
    header = [
        "controller",
        "n",
        "success",
        "95 % CI",
        "collision",
        "tracking lost",
        "limit/speed",
        "solver fail.",
        *(["clearance median / p5 (cm)"] if clearance else []),
        "error median / p95 (mm)",
        "tick median (us)",
    ]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name, c in summary["controllers"].items():
        low, high = c["success_ci95"]
        cells = [
            name,
            str(c["n"]),
            _pct(c["success_rate"]),
            f"{low * 100:.0f}-{high * 100:.0f} %",
            _pct(c["collision_rate"]),
            _pct(c["tracking_failure_rate"]),
            _pct(c["limit_violation_rate"]),
            _pct(c["solver_failure_rate"]),
            *(
                [
                    f"{c['clearance_median_m'] * 1e2:.2f} / {c['clearance_p5_m'] * 1e2:.2f}"
                    if "clearance_median_m" in c
                    else "-"
                ]
                if clearance
                else []
            ),
            f"{c['error_median_m'] * 1e3:.3f} / {c['error_p95_m'] * 1e3:.2f}",
            f"{c['tick_median_us']:.0f}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def split_table(split: dict[str, dict[str, Any]], bins: tuple[float, ...]) -> str:
    """Success (and scenes) per controller and bin."""
    labels = [bin_label(a, b) for a, b in zip(bins, bins[1:])]
    lines = ["| controller | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    for name, cells in split.items():
        shown = [f"{cells[l][1] / cells[l][0] * 100:.0f} % ({cells[l][0]})" if l in cells else "-" for l in labels]
        lines.append(f"| {name} | " + " | ".join(shown) + " |")
    return "\n".join(lines)


def feasible_table(feasible: dict[str, Any]) -> str:
    """Success and the median clearance ratio on the scenes whose ceiling is at least the
    split's threshold (``summary["feasible"]``)."""
    threshold_cm = feasible["ceiling_min_m"] * 1e2
    lines = [
        f"| controller | ceiling >= {threshold_cm:g} cm: success | clearance / ceiling, median "
        "| clearance / min(ceiling, start pose's clearance), median |",
        "|---|---|---|---|",
    ]
    for name, c in feasible["controllers"].items():
        success = f"{c['successes']}/{c['n']} = {c['success_rate'] * 100:.1f} %" if c["n"] else "-"
        ratio, start_aware = (
            "-" if math.isnan(c[key]) else f"{c[key]:.3f}"
            for key in ("clearance_ratio_median", "start_aware_ratio_median")
        )
        lines.append(f"| {name} | {success} | {ratio} | {start_aware} |")
    return "\n".join(lines)


def worst_lines(outcome: BenchmarkOutcome, rows: list[dict[str, Any]]) -> list[str]:
    """Per controller, its ten worst scenes: failures first, then by smallest clearance (by
    largest error in scenes without obstacles)."""
    parts: list[str] = []
    for name in dict.fromkeys(r["controller"] for r in rows if r["status"] == "ok"):
        mine = sorted(
            (r for r in rows if r["controller"] == name and r["status"] == "ok"),
            key=lambda r: (
                bool(r["success"]),
                "min_clearance_m" not in r,
                r.get("min_clearance_m", -r["ee_error_max_m"]),
            ),
        )[:WORST_SHOWN]
        parts += [f"### {name}", ""]
        for r in mine:
            kinds = [k for k in ("collision", "tracking_lost", "joint_limit", "joint_speed", "solver_failure") if r[k]]
            ceiling = r.get("ceiling_m")
            bound = (
                f" (ceiling {ceiling * 1e2:.2f} cm)" if isinstance(ceiling, float) and math.isfinite(ceiling) else ""
            )
            clearance = f"clearance {r['min_clearance_m'] * 1e2:.2f} cm{bound}, " if "min_clearance_m" in r else ""
            parts.append(
                f"- scene {r['scene']}: {', '.join(kinds) or 'success'}; {clearance}"
                f"error {r['ee_error_max_m'] * 1e3:.2f} mm"
            )
            parts += ["", f"  `{command_line(outcome, r)}`", ""]
    return parts


def summary_markdown(outcome: BenchmarkOutcome, rows: list[dict[str, Any]], summary: dict[str, Any]) -> str:
    suite = outcome.suite
    title = f"# Benchmark {suite.name}" + (" (partial)" if summary["partial"] else "")
    parts = [
        title,
        "",
        f"{summary['scenes']} scenes (seed {suite.seed}, {summary['rejected']} drawn and rejected: "
        f"{', '.join(suite.reject) or 'none'}), {outcome.cached} reused from the cache, "
        f"{summary['failed']} failed to run. Success: no collision, end-effector error within 1 mm, "
        "no joint-limit or joint-speed violation, no solver failure, on every tick.",
        "",
        summary_table(summary),
        "",
    ]
    failed = [r for r in rows if r["status"] == "failed"]
    if failed:
        parts += ["## Scenes that failed to run", ""] + [f"- scene {r['scene']}: {r['error']}" for r in failed] + [""]
    if suite.feasibility is not None:
        parts += [
            "## Success by feasibility ceiling",
            "",
            "The ceiling is the largest arm-obstacle clearance any joint configuration inside the joint ranges "
            "reaches with the end effector on the path, minimised over points of the path (the first leg, then "
            f"{suite.feasibility.points} points of PB-PA), found by a local optimiser (SLSQP) with "
            f"{suite.feasibility.starts} starts per point, continued from the start pose, and extra random starts "
            "for the worst point: found, not proven, so a lower bound of the true ceiling. A controller whose "
            "safety margin is above it cannot succeed.",
            "",
            split_table(split_by(rows, "ceiling_m", CEILING_BINS_M), CEILING_BINS_M),
            "",
            "Clearance ratio: a scene's smallest clearance over its ceiling.",
            "",
            feasible_table(summary["feasible"]),
            "",
        ]
    by_start = split_by(rows, "start_clearance_m", START_BINS_M)  # empty without obstacles
    if by_start:
        parts += ["## Success by start clearance", "", split_table(by_start, START_BINS_M), ""]
    parts += ["## Worst scenes", "", *worst_lines(outcome, rows)]
    return "\n".join(parts)


def plot_benchmark(rows: list[dict[str, Any]], out_dir: Path) -> list[Path]:
    """success_vs_ceiling.png (success rate per ceiling bin) and clearance.png (the
    distribution of each controller's smallest clearance), each where there is something to
    draw: a ceiling, obstacles."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r["status"] == "ok"]
    if not ok:
        return []
    names = list(dict.fromkeys(r["controller"] for r in ok))
    paths = []
    split = split_by(rows, "ceiling_m", CEILING_BINS_M)
    labels = [bin_label(a, b) for a, b in zip(CEILING_BINS_M, CEILING_BINS_M[1:])]
    if split:
        fig, ax = plt.subplots(figsize=(8, 4))
        for name in names:
            cells = split.get(name, {})
            ax.plot(
                range(len(labels)),
                [cells[l][1] / cells[l][0] * 100 if l in cells else math.nan for l in labels],
                "o-",
                label=name,
            )
        ax.set_xticks(range(len(labels)), labels)
        ax.set_xlabel("feasibility ceiling")
        ax.set_ylabel("success (%)")
        ax.set_ylim(-5, 105)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        paths.append(save_figure(fig, out_dir / "success_vs_ceiling.png"))
    if not any("min_clearance_m" in r for r in ok):
        return paths
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.boxplot(
        [[r["min_clearance_m"] * 1e2 for r in ok if r["controller"] == n and "min_clearance_m" in r] for n in names]
    )
    ax.set_xticks(range(1, len(names) + 1), names)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_ylabel("smallest clearance (cm)")
    ax.tick_params(axis="x", labelsize=8, rotation=20)
    ax.grid(alpha=0.3)
    paths.append(save_figure(fig, out_dir / "clearance.png"))
    return paths


def write_benchmark_results(outcome: BenchmarkOutcome, out_dir: Path, wall_time_s: float) -> str:
    """benchmark.csv, summary.json, summary.md, benchmark.json, plots and report.md."""
    with writing_in(out_dir):
        rows = scene_rows(outcome)
        summary = summarise(outcome, rows)
        markdown = summary_markdown(outcome, rows, summary)
        write_atomic(out_dir / "benchmark.csv", rows_csv(rows))
        write_atomic(out_dir / "summary.json", json_text(summary))
        write_atomic(out_dir / "summary.md", markdown)
        document = {
            "suite": outcome.suite.definition,
            "base": outcome.suite.base_raw,
            "engine": outcome.engine,
            "wall_time_s": wall_time_s,
            "partial": summary["partial"],
        }
        write_atomic(out_dir / "benchmark.json", json_text(document))
        plot_benchmark(rows, out_dir)
        write_report(out_dir)
        return markdown
