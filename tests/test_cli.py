"""`qp-redundancy run` end to end: printed summary and every results file."""

from __future__ import annotations

import csv
import json

from qp_redundancy.cli import main
from tests.helpers import ROOT


def test_run_seed_experiment_writes_every_result(tmp_path, capsys) -> None:
    out = tmp_path / "seed"
    code = main(["run", str(ROOT / "experiments" / "seed_pinv.yaml"), "--set", "periods=1", "--out", str(out), "-v"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "| metric | pinv_midpoint | pinv_obstacle |" in printed
    assert "pinv_midpoint: reached PB at t = 1.00 s: x = 0.617" in printed
    document = json.loads((out / "metrics.json").read_text())
    assert set(document) == {"controllers", "config", "provenance"}
    assert document["config"]["controllers"]["pinv_obstacle"] == {
        "type": "pseudoinverse",
        "k1": 150.0,
        "k2": 10.0,
        "k3": 15.0,
        "kc": 10.0,
        "criterion": "obstacle",
        "frames": ["link4", "link3"],
        "obstacles": ["obstacle_red", "obstacle_green"],
        "axis": "y",
    }
    metrics = document["controllers"]["pinv_midpoint"]
    for key in (
        "ee_error_max_m",
        "ee_error_rms_m",
        "endpoint_errors_m",
        "min_clearance_m",
        "min_clearance_by_obstacle_m",
        "joint_limit_violations",
        "joint_velocity_violations",
        "min_joint_limit_margin_rad",
        "tick_time_median_us",
        "tick_time_p99_us",
        "solver_failures",
        "periods_completed",
        "ticks",
    ):
        assert key in metrics
    assert metrics["ticks"] == 301 and len(metrics["endpoint_errors_m"]) == 3
    assert set(metrics["min_clearance_by_obstacle_m"]) == {"obstacle_red", "obstacle_green"}
    for name in ("pinv_midpoint", "pinv_obstacle"):
        rows = list(csv.reader((out / f"timeseries_{name}.csv").open()))
        assert len(rows) == 302 and rows[0][:2] == ["t", "q1"] and "dist_arm_forearm_obstacle_red" in rows[0]
    for png in ("ee_error.png", "clearance.png", "joints.png", "joint_speed.png", "periods.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "summary.md").read_text().strip() in printed
    # A second run replaces the folder whole; no staging folders are left behind.
    assert (
        main(["run", str(ROOT / "experiments" / "seed_pinv.yaml"), "--set", "periods=1", "--out", str(out), "--quiet"])
        == 0
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["seed"]
