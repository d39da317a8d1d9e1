"""The text ``qp-redundancy bench`` prints from :func:`~.bench.run_benchmark`'s figures."""

from __future__ import annotations

from typing import Any

from .bench import ALL_NEAR_REACH_M
from .tick_components import format_components


def reference_note(failures: int | None) -> str:
    """What the exactness figure leaves out: ticks on which the exact reference failed."""
    if not failures:
        return ""
    return f" ({failures} ticks on which the quadprog reference itself failed left out)"


def format_benchmark(result: dict[str, Any]) -> str:
    lines = [
        f"tick times over {result['ticks']} ticks of experiment {result.get('experiment', 'compare')!r}, "
        f"loop driven by {result['driver']}, every controller timed on the same ticks:",
        "",
        f"{'controller':<30} {'type':<16} {'solver':<11} {'median_us':>10} {'p99_us':>10} {'mean_us':>10}",
    ]
    for name, row in result["controllers"].items():
        lines.append(
            f"{name:<30} {row['type']:<16} {row['solver']:<11} {row['median_us']:>10.1f} {row['p99_us']:>10.1f}"
            f" {row['mean_us']:>10.1f}"
        )
    for name, solver in (("naive_mink_osqp", "osqp"), ("mink_daqp", "daqp")):
        row = result[name]
        lines.append(f"{name:<30} {'mink.solve_ik':<16} {solver:<11} {row['median_us']:>10.1f} {row['p99_us']:>10.1f}")
    exact = result["exactness_rad_s"]
    memory = result["long_horizon_peak_rss_mb"]
    lines += [
        "",
        f"persistent vs naive joint velocities: max |difference| {result['naive_max_deviation_rad_s']:.2e} rad/s",
        "scaling (weighted QP, one distance task covering every obstacle), median tick: "
        + ", ".join(f"{k} obstacles {v:.1f} us" for k, v in result["scaling_us"].items()),
        f"worst case (every arm-obstacle pair near: the distance task's reach {ALL_NEAR_REACH_M:g} m), median tick: "
        + ", ".join(f"{k} obstacles {v:.1f} us" for k, v in result["all_near_us"].items()),
        f"comparison experiment wall time ({result['compare_ticks']} ticks per controller, metrics included): "
        f"{result['compare_wall_s']:.2f} s",
        "max |qdot - qdot_exact| over every tick (weighted and hierarchical QP; binding: velocity_limit 0.3 rad/s): "
        + (
            ", ".join(f"{k} nominal {v['nominal']:.1e}, binding {v['binding']:.1e} rad/s" for k, v in exact.items())
            + reference_note(result.get("exactness_reference_failures"))
            if exact is not None
            else "not measured (the exact reference needs quadprog: pip install qp-redundancy[test])"
        ),
        "long_horizon.yaml peak resident memory: " + ("not measured" if memory is None else f"{memory:.0f} MB"),
        "",
    ]
    if result.get("components_us"):
        lines += [
            "where one tick goes (each controller on its own loop):",
            format_components(result["components_us"]),
            "",
        ]
    lines += [
        "targets (ratios from this run: of medians, and of means for the preview controller):",
    ]
    for target in result["targets"].values():
        verdict = "met" if target["met"] else "NOT MET"
        lines.append(f"  {target['text']}: {target['ratio']:.3g} (limit {target['limit']:g}) {verdict}")
    return "\n".join(lines)
