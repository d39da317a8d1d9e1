"""Benchmark suites: sampling, rejection, caching and resume, a crashing scene, the rows and
their command lines, the files."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import yaml

from qp_redundancy.cli import main
from qp_redundancy.errors import ConfigError
from qp_redundancy.harness import runner
from qp_redundancy.harness.benchmark import (
    feasible_split,
    load_suite,
    run_benchmark,
    scene_rows,
    summarise,
    wilson_interval,
    write_benchmark_results,
)
from qp_redundancy.harness.benchmark.summary import TIMING_COLUMNS
from tests.helpers import ROOT

BASE = {
    "name": "base",
    "scene": str(ROOT / "scenes" / "xarm7_obstacles.xml"),
    "periods": 1,
    "trajectory": {"leg_time": 0.5},
    "controllers": {"pinv": {"type": "pseudoinverse"}, "wqp": {"type": "weighted_qp"}},
}
SAMPLE = {
    "trajectory.leg_time": {"uniform": [0.4, 0.6]},
    "obstacles.obstacle_red.pos": {"uniform": [[0.28, 0.15, 0.4], [0.35, 0.25, 0.4]]},
    "obstacles.obstacle_green.pos": {"tied": "obstacles.obstacle_red.pos", "scale": [1, -1, 1]},
    "obstacles.obstacle_red.radius": {"choice": [0.04, 0.05]},
}


def without_timing(results: dict) -> dict:
    """Scene results with the wall-clock figures left out (all else is deterministic)."""
    return {
        key: {
            "ceiling": result["ceiling"],
            "metrics": {
                name: {k: v for k, v in metrics.items() if k not in TIMING_COLUMNS}
                for name, metrics in result["metrics"].items()
            },
        }
        for key, result in results.items()
    }


def write_suite(tmp_path, **body):
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(BASE))
    suite = {"name": "s", "base": "base.yaml", "seed": 1, "scenes": 3, "sample": SAMPLE, **body}
    path = tmp_path / "suite.yaml"
    path.write_text(yaml.safe_dump(suite, sort_keys=False))
    return path


def test_same_seed_same_scenes_another_seed_other_scenes(tmp_path) -> None:
    path = write_suite(tmp_path)
    first, again = load_suite(path), load_suite(path)
    assert [s.values for s in first.scenes] == [s.values for s in again.scenes]
    assert [s.key for s in first.scenes] == [s.key for s in again.scenes]
    other = load_suite(write_suite(tmp_path, seed=2))
    assert all(a.values != b.values for a, b in zip(first.scenes, other.scenes))
    # Scene i does not depend on how many scenes are drawn.
    more = load_suite(write_suite(tmp_path, scenes=5))
    assert [s.values for s in more.scenes[:3]] == [s.values for s in first.scenes]
    for scene in more.scenes:
        red = np.array(scene.values["obstacles.obstacle_red.pos"])
        assert np.all(red >= [0.28, 0.15, 0.4]) and np.all(red <= [0.35, 0.25, 0.4])
        assert scene.values["obstacles.obstacle_green.pos"] == [red[0], -red[1], red[2]]
        assert scene.values["obstacles.obstacle_red.radius"] in (0.04, 0.05)
        assert 0.4 <= scene.values["trajectory.leg_time"] <= 0.6
        assert scene.experiment.obstacles["obstacle_red"].pos == list(red)


def test_scenes_whose_start_pose_touches_an_obstacle_are_rejected(tmp_path) -> None:
    # Half the draws put the red cylinder on the arm's mid-plane, through its links.
    sample = {"obstacles.obstacle_red.pos": {"choice": [[0.3, 0.2, 0.4], [0.3, 0.0, 0.4]]}}
    kept = load_suite(write_suite(tmp_path, sample=sample, scenes=6))
    assert kept.rejected == 0 and any(s.start_clearance_m < 0 for s in kept.scenes)
    screened = load_suite(write_suite(tmp_path, sample=sample, scenes=6, reject=["start_collision"]))
    assert screened.rejected > 0 and len(screened.scenes) == 6
    assert all(s.start_clearance_m > 0 for s in screened.scenes)
    assert all(s.values["obstacles.obstacle_red.pos"] == [0.3, 0.2, 0.4] for s in screened.scenes)
    colliding = {s.index for s in kept.scenes if s.start_clearance_m < 0}
    assert colliding.isdisjoint(s.index for s in screened.scenes)


@pytest.mark.parametrize(
    "body, key",
    [
        ({"sample": {"trajectory.leg_time": {"uniform": [1.0]}}}, "sample.trajectory.leg_time"),
        ({"sample": {"a": {"tied": "b"}}}, "sample.a.tied"),
        ({"reject": ["everything"]}, "reject"),
        ({"scenes": 0}, "scenes"),
        ({"sceens": 3}, "sceens"),
        ({"feasibility": {"starts": 0}}, "feasibility.starts"),
        ({"feasibility": {"points": 1}}, "feasibility.points"),
        ({"sample": {"obstacles.obstacle_red.radius": {"uniform": [-0.1, -0.05]}}}, "obstacles.obstacle_red.radius"),
    ],
)
def test_bad_suites_are_config_errors_naming_the_key(tmp_path, body, key) -> None:
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_suite(write_suite(tmp_path, **body))


def test_rows_are_cached_resumed_and_forced(tmp_path) -> None:
    suite = load_suite(write_suite(tmp_path, scenes=2, feasibility={"points": 3, "starts": 1}))
    out = tmp_path / "out"
    first = run_benchmark(suite, out, workers=2)
    assert first.cached == 0 and len(first.results) == 2 and not first.errors
    caches = sorted((out / "scenes").glob("*.json"))
    assert len(caches) == 2
    caches[0].unlink()  # as if stopped before this scene finished
    resumed = run_benchmark(suite, out, workers=2)
    assert resumed.cached == 1 and without_timing(resumed.results) == without_timing(first.results)
    cached_label = json.loads(caches[1].read_text())["label"]
    assert cached_label["index"] in {s.index for s in suite.scenes}
    document = json.loads(caches[1].read_text())
    document["result"] = "oops"  # edited by hand, its configuration still the scene's
    caches[1].write_text(json.dumps(document))
    edited = run_benchmark(suite, out, workers=2)  # named in a warning and recomputed, not used
    assert edited.cached == 1 and without_timing(edited.results) == without_timing(first.results)
    forced = run_benchmark(suite, out, workers=2, force=True)
    assert forced.cached == 0 and len(forced.results) == 2
    rows = scene_rows(forced)
    assert len(rows) == 4 and {r["controller"] for r in rows} == {"pinv", "wqp"}
    for row in rows:
        assert row["ceiling_m"] <= 0.5 and np.isfinite(row["ceiling_m"])
        assert row["success"] == (
            not any(row[k] for k in ("collision", "tracking_lost", "joint_limit", "joint_speed", "solver_failure"))
        )


def crash_second_scene(suite, monkeypatch) -> None:
    """Make the run of the suite's second scene raise (forked workers inherit the patch)."""
    doomed = suite.scenes[1].experiment.trajectory.leg_time
    real = runner.run_experiment

    def flaky(experiment, progress=None):
        if experiment.trajectory.leg_time == doomed:
            raise RuntimeError("simulated crash")
        return real(experiment, progress)

    monkeypatch.setattr(runner, "run_experiment", flaky)


def test_a_scene_that_crashes_is_recorded_and_the_suite_carries_on(tmp_path, monkeypatch) -> None:
    suite = load_suite(write_suite(tmp_path))
    crash_second_scene(suite, monkeypatch)
    out = tmp_path / "out"
    outcome = run_benchmark(suite, out, workers=2)
    assert len(outcome.results) == 2 and list(outcome.errors.values()) == ["RuntimeError: simulated crash"]
    assert len(list((out / "scenes").glob("*.json"))) == 2  # a failure is not cached
    write_benchmark_results(outcome, out, 1.0)
    rows = list(csv.DictReader((out / "benchmark.csv").open()))
    failed = [r for r in rows if r["status"] == "failed"]
    assert len(failed) == 1 and failed[0]["scene"] == str(suite.scenes[1].index)
    assert "simulated crash" in failed[0]["error"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["failed"] == 1 and summary["controllers"]["pinv"]["n"] == 2
    assert "## Scenes that failed to run" in (out / "summary.md").read_text()


def test_a_rows_overrides_reproduce_its_metrics_through_run(tmp_path) -> None:
    suite = load_suite(write_suite(tmp_path, scenes=1))
    outcome = run_benchmark(suite, tmp_path / "out", workers=1)
    rows = scene_rows(outcome)
    command = ["run", str(suite.base_path)]
    for item in json.loads(rows[0]["overrides"]):
        command += ["--set", item]
    assert main([*command, "--out", str(tmp_path / "again"), "--quiet"]) == 0
    again = json.loads((tmp_path / "again" / "metrics.json").read_text())["controllers"]
    for row in rows:
        recorded = outcome.results[row["hash"]]["metrics"][row["controller"]]
        rerun = again[row["controller"]]
        for key in set(recorded) - set(TIMING_COLUMNS):
            assert rerun[key] == recorded[key], key


def test_ray_engine_gives_the_local_rows(tmp_path) -> None:
    pytest.importorskip("ray")
    suite = load_suite(write_suite(tmp_path, scenes=3, feasibility={"points": 3, "starts": 1}))
    local = scene_rows(run_benchmark(suite, tmp_path / "local", engine="local", workers=2))
    on_ray = run_benchmark(suite, tmp_path / "ray", engine="ray", workers=2)  # starts and stops a local instance
    assert not on_ray.errors and on_ray.cached == 0
    remote = scene_rows(on_ray)

    def comparable(rows):
        return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]

    assert len(remote) == 6 and comparable(remote) == comparable(local)
    assert any(r["tick_time_median_us"] > 0 for r in remote)


def test_wilson_interval_matches_known_values() -> None:
    low, high = wilson_interval(0, 10)
    assert low == 0.0 and high == pytest.approx(0.2775, abs=1e-4)
    low, high = wilson_interval(5, 10)
    assert (low, high) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert wilson_interval(10, 10)[1] == pytest.approx(1.0)


def test_benchmark_command_writes_every_file(tmp_path, capsys) -> None:
    path = write_suite(tmp_path, scenes=2, reject=["start_collision"], feasibility={"points": 3, "starts": 1})
    out = tmp_path / "out"
    assert main(["benchmark", str(path), "--out", str(out), "--workers", "2"]) == 0
    printed = capsys.readouterr().out
    assert "| pinv |" in printed and "## Success by feasibility ceiling" in printed
    for name in (
        "benchmark.csv",
        "summary.json",
        "summary.md",
        "benchmark.json",
        "report.md",
        "clearance.png",
        "success_vs_ceiling.png",
    ):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) >= {"name", "seed", "scenes", "rejected", "controllers"}
    assert set(summary["controllers"]["wqp"]) == {
        "n",
        "success_rate",
        "success_ci95",
        "collision_rate",
        "tracking_failure_rate",
        "limit_violation_rate",
        "solver_failure_rate",
        "clearance_median_m",
        "clearance_p5_m",
        "error_median_m",
        "error_p95_m",
        "tick_median_us",
    }
    assert "qp-redundancy run" in (out / "summary.md").read_text()
    assert main(["report", str(out)]) == 0
    assert main(["benchmark", str(path), "--out", str(out), "--address", "x:1"]) == 2
    assert main(["benchmark", str(path), "--out", str(out), "--workers", "0"]) == 2


def test_summary_counts_match_the_rows(tmp_path) -> None:
    suite = load_suite(write_suite(tmp_path, scenes=2))
    outcome = run_benchmark(suite, tmp_path / "out", workers=2)
    rows = scene_rows(outcome)
    summary = summarise(outcome, rows)
    for name, figures in summary["controllers"].items():
        mine = [r for r in rows if r["controller"] == name]
        assert figures["n"] == len(mine) == 2
        assert figures["success_rate"] == sum(r["success"] for r in mine) / 2
        low, high = figures["success_ci95"]
        assert low <= figures["success_rate"] <= high


def test_scenes_drawn_alike_share_a_result_and_the_suite_is_whole(tmp_path) -> None:
    """A degenerate range draws the same scene every time: one key, one run, and every scene
    has its result (the summary is not marked partial)."""
    suite = load_suite(
        write_suite(tmp_path, scenes=3, sample={"obstacles.obstacle_red.radius": {"uniform": [0.05, 0.05]}})
    )
    assert len({scene.key for scene in suite.scenes}) == 1
    outcome = run_benchmark(suite, tmp_path / "out", workers=1)
    summary = summarise(outcome, scene_rows(outcome))
    assert not summary["partial"] and summary["failed"] == 0
    assert all(figures["n"] == 3 for figures in summary["controllers"].values())


def test_the_command_exits_3_when_a_scene_failed_and_2_over_budget(tmp_path, monkeypatch, capsys) -> None:
    path = write_suite(tmp_path)
    crash_second_scene(load_suite(path), monkeypatch)
    assert main(["benchmark", str(path), "--out", str(tmp_path / "o"), "--workers", "2"]) == 3
    assert "1 scene(s) failed to run" in capsys.readouterr().err
    over = tmp_path / "over"
    assert main(["benchmark", str(path), "--out", str(over), "--max-ticks", "10"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--max-ticks" in err[0] and not over.exists()


def test_feasible_split_counts_only_scenes_above_the_ceiling_threshold(tmp_path) -> None:
    suite = load_suite(write_suite(tmp_path, scenes=3, feasibility={"points": 3, "starts": 1}))
    outcome = run_benchmark(suite, tmp_path / "out", workers=2)
    rows = scene_rows(outcome)
    # The threshold between the scenes' ceilings: the split must keep exactly those above it.
    ceilings = sorted({r["ceiling_m"] for r in rows})
    threshold = (ceilings[0] + ceilings[-1]) / 2
    split = feasible_split(rows, threshold)
    for name, figures in split.items():
        kept = [r for r in rows if r["controller"] == name and r["ceiling_m"] >= threshold]
        assert 0 < figures["n"] == len(kept) < 3
        assert figures["successes"] == sum(r["success"] for r in kept)
        ratios = [r["min_clearance_m"] / r["ceiling_m"] for r in kept]
        assert figures["clearance_ratio_median"] == pytest.approx(float(np.median(ratios)))
        bounds = [min(r["ceiling_m"], r["start_clearance_m"]) for r in kept]
        start_aware = [r["min_clearance_m"] / b for r, b in zip(kept, bounds)]
        assert figures["start_aware_ratio_median"] == pytest.approx(float(np.median(start_aware)))
        if all(r["min_clearance_m"] >= 0.0 for r in kept):  # a smaller bound, a larger ratio
            assert figures["start_aware_ratio_median"] >= figures["clearance_ratio_median"] - 1e-12
    summary = summarise(outcome, rows)
    assert summary["feasible"]["controllers"].keys() == split.keys()
    written = write_benchmark_results(outcome, tmp_path / "out", 0.0)
    assert "clearance / ceiling, median" in written and "start pose's clearance" in written


def test_start_aware_ratio_uses_the_start_pose_bound_and_skips_a_touching_start() -> None:
    """min clearance / min(ceiling, start clearance): the start pose's clearance bounds what
    any run keeps; a scene whose start pose touches (c_0 <= 0) has no ratio."""

    def row(kept: float, ceiling: float, start: float) -> dict:
        return {
            "controller": "c",
            "status": "ok",
            "success": True,
            "ceiling_m": ceiling,
            "min_clearance_m": kept,
            "start_clearance_m": start,
        }

    rows = [row(0.02, 0.05, 0.025), row(0.03, 0.04, 0.08), row(0.01, 0.03, 0.0), row(0.04, 0.06, 0.05)]
    figures = feasible_split(rows, 0.02)["c"]
    assert figures["n"] == 4  # the scene set is the ceiling's
    assert figures["clearance_ratio_median"] == pytest.approx(float(np.median([0.4, 0.75, 1 / 3, 2 / 3])))
    # 0.02 / 0.025, 0.03 / 0.04, 0.04 / 0.05; the touching start has none.
    assert figures["start_aware_ratio_median"] == pytest.approx(0.8)


@pytest.mark.parametrize("name", ["<absolute>", "../escape", "a/b", ".hidden"])
def test_a_suite_name_that_is_a_path_is_refused_and_nothing_is_written(tmp_path, capsys, monkeypatch, name) -> None:
    name = str(tmp_path / "escape") if name == "<absolute>" else name
    path = write_suite(tmp_path, name=name, scenes=1)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    before = sorted(p for p in tmp_path.rglob("*"))
    assert main(["benchmark", str(path), "--workers", "1"]) == 2  # the default output is results/<name>
    err = capsys.readouterr().err
    assert err.startswith(f"error: {path}: name: expected a plain name") and err.count("\n") == 1, err
    assert sorted(p for p in tmp_path.rglob("*")) == before


def test_a_suite_without_obstacles_runs_without_clearance_figures(tmp_path, capsys) -> None:
    base = {**BASE, "scene": str(ROOT / "scenes" / "xarm7.xml"), "trajectory": {"leg_time": 0.2, "blend": 0.1}}
    base["controllers"] = {"wqp": {"type": "weighted_qp"}}
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    path = tmp_path / "suite.yaml"
    sample = {"trajectory.leg_time": {"uniform": [0.2, 0.3]}}
    path.write_text(yaml.safe_dump({"name": "s", "base": "base.yaml", "seed": 1, "scenes": 2, "sample": sample}))
    out = tmp_path / "out"
    assert main(["benchmark", str(path), "--out", str(out), "--workers", "2"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    figures = summary["controllers"]["wqp"]
    assert figures["n"] == 2 and not {"clearance_median_m", "clearance_p5_m"} & set(figures)
    markdown = (out / "summary.md").read_text()
    assert "| wqp | 2 |" in markdown and "clearance" not in markdown.lower()
    assert not (out / "clearance.png").exists() and (out / "report.md").is_file()
    rows = list(csv.DictReader((out / "benchmark.csv").open()))
    assert [r["start_clearance_m"] for r in rows] == ["", ""] and "min_clearance_m" not in rows[0]
    assert main(["report", str(out)]) == 0
    # The feasibility ceiling is a clearance from obstacles: refused before any scene runs.
    path.write_text(yaml.safe_dump({"name": "s", "base": "base.yaml", "scenes": 1, "feasibility": True}))
    capsys.readouterr()
    assert main(["benchmark", str(path), "--out", str(tmp_path / "ceiling"), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {path}: feasibility: ") and err.count("\n") == 1, err
    assert not (tmp_path / "ceiling").exists()
