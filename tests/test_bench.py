"""The persistent OSQP backend against the naive mink path, and the bench command."""

from __future__ import annotations

import json

from qp_redundancy.cli import main
from qp_redundancy.control.controllers import WeightedQpController
from qp_redundancy.harness.bench import NaiveMinkWeightedQp, interleaved_run
from qp_redundancy.harness.config import load_experiment
from qp_redundancy.harness.runner import build_scene, build_trajectory
from tests.helpers import ROOT

TIGHT = {"eps_abs": 1e-10, "eps_rel": 1e-10}


def test_persistent_backend_equals_naive_mink_path_on_every_tick() -> None:
    """Same tasks, limits and solver settings: the warm-started persistent workspace and a
    fresh mink.solve_ik problem every tick give the same joint velocities to 1e-6 rad/s on
    every tick of the comparison experiment (the loop driven by the persistent one)."""
    experiment = load_experiment(
        ROOT / "experiments" / "compare.yaml", [f"controllers.weighted_qp.solver_settings={json.dumps(TIGHT)}"]
    )
    params = experiment.controllers["weighted_qp"].params
    assert params.solver_settings == TIGHT
    controllers = {
        "weighted_qp": (WeightedQpController(experiment.dt, params), build_scene(experiment)),
        "naive_mink_osqp": (NaiveMinkWeightedQp(experiment.dt, params), build_scene(experiment)),
    }
    ticks = int(round(build_trajectory(experiment).duration / experiment.dt)) + 1
    timings, deviation = interleaved_run(controllers, "weighted_qp", experiment, ticks)
    assert len(timings["naive_mink_osqp"].samples_us) == ticks == 2101
    assert deviation <= 1e-6
    assert not controllers["weighted_qp"][0].events and not controllers["naive_mink_osqp"][0].events


def test_bench_command_prints_and_writes_every_figure(tmp_path, capsys) -> None:
    out = tmp_path / "bench.json"
    assert (
        main(
            [
                "bench",
                str(ROOT / "experiments" / "compare.yaml"),
                "--ticks",
                "40",
                "--json",
                str(out),
                "--skip-memory",
                "--components",
            ]
        )
        == 0
    )
    printed = capsys.readouterr().out
    assert "naive_mink_osqp" in printed and "targets" in printed
    figures = json.loads(out.read_text())
    qp = {"weighted_qp", "hierarchical_qp", "safety_first_qp"}
    assert set(figures["controllers"]) == (
        {"pinv_midpoint", "pinv_obstacle", "mink_ik", "safe_qp", "preview_qp"} | qp | {f"{n}_daqp_exact" for n in qp}
    )
    for name, row in figures["controllers"].items():
        assert row["median_us"] > 0 and row["p99_us"] >= row["median_us"] and row["mean_us"] > 0
        if name in qp or name.startswith("pinv") or name.endswith("_exact"):
            expected = "none" if name.startswith("pinv") else "daqp_exact" if "exact" in name else "osqp"
            assert row["solver"] == expected
    assert set(figures["scaling_us"]) == {"2", "8", "32", "128"}
    assert set(figures["all_near_us"]) == {"2", "32", "128"}
    # The stages of a tick: inclusive timers nest, only the hierarchy computes null spaces.
    stages = figures["components_us"]
    assert set(stages) == {"weighted_qp", "hierarchical_qp"}
    for name, row in stages.items():
        assert row["tick"] > row["backend solve"] > row["  OSQP solve (C)"] > 0
        assert row["distances and gradients"] > 0 and row["forward kinematics + targets"] > 0
        assert (row["null spaces"] > 0) == (name == "hierarchical_qp")
    assert "where one tick goes" in printed
    assert figures["mink_daqp"]["median_us"] > 0
    assert set(figures["exactness_rad_s"]) == {"osqp", "exact"}
    for backend in figures["exactness_rad_s"].values():
        assert set(backend) == {"nominal", "binding"} and all(v >= 0 for v in backend.values())
    assert figures["long_horizon_peak_rss_mb"] is None
    assert figures["naive_mink_osqp"]["median_us"] > 0 and figures["pseudoinverse"]["median_us"] > 0
    assert figures["compare_wall_s"] > 0
    assert set(figures["targets"]) == {
        "weighted_vs_pseudoinverse",
        "weighted_exact_vs_pseudoinverse",
        "hierarchical_vs_pseudoinverse",
        "naive_vs_weighted",
        "mink_daqp_vs_weighted",
        "scaling_128_vs_2",
        "exactness_osqp_rad_s",
        "exactness_exact_rad_s",
        "safe_vs_pseudoinverse",
        "preview_mean_vs_pseudoinverse",
    }
    ratios = figures["ratios"]
    rows = figures["controllers"]
    assert ratios["safe_vs_pseudoinverse"] == rows["safe_qp"]["median_us"] / rows["pinv_midpoint"]["median_us"]
    assert ratios["preview_mean_vs_pseudoinverse"] == rows["preview_qp"]["mean_us"] / rows["pinv_midpoint"]["mean_us"]


def test_bench_runs_on_a_robot_block_with_obstacles_declared_in_the_yaml(tmp_path, capsys) -> None:
    """The scaling study adds its cylinders to the experiment's own scene (robot block and
    YAML obstacles), here three obstacles: counts start at the experiment's own."""
    text = (ROOT / "experiments" / "panda_compare.yaml").read_text()
    text = text.replace("scenes/panda_scene.xml", str(ROOT / "scenes" / "panda_scene.xml"))
    text = text.replace(
        "obstacles:\n", "obstacles:\n  ball: {shape: sphere, pos: [0.55, 0.0, 0.75], radius: 0.04}\n", 1
    )
    config = tmp_path / "panda3.yaml"
    config.write_text(text)
    out = tmp_path / "bench.json"
    assert main(["bench", str(config), "--ticks", "20", "--json", str(out), "--skip-memory"]) == 0
    figures = json.loads(out.read_text())
    assert set(figures["scaling_us"]) == {"3", "8", "32", "128"}
    assert set(figures["all_near_us"]) == {"3", "32", "128"}
    assert figures["ratios"]["scaling_128_vs_2"] == figures["scaling_us"]["128"] / figures["scaling_us"]["3"]
    assert figures["exactness_reference_failures"] == 0
