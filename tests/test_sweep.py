"""Sweeps: grid and zipped expansion, wildcard keys, the cache, a failing point, the files."""

from __future__ import annotations

import csv
import json

import pytest
import yaml

from qp_redundancy.cli import main
from qp_redundancy.harness import runner
from qp_redundancy.harness.config import ConfigError, set_path
from qp_redundancy.harness.sweep import load_sweep, run_sweep, write_sweep_results
from tests.helpers import ROOT

BASE = {
    "name": "base",
    "scene": str(ROOT / "scenes" / "xarm7_obstacles.xml"),
    "periods": 1,
    "controllers": {"a": {"type": "pseudoinverse"}, "b": {"type": "pseudoinverse", "criterion": "obstacle"}},
}


def write_sweep(tmp_path, body: dict):
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(BASE))
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump({"name": "s", "base": "base.yaml", **body}))
    return path


def test_grid_is_the_cartesian_product_and_zip_varies_together(tmp_path) -> None:
    path = write_sweep(
        tmp_path,
        {
            "grid": {"controllers.*.k1": [50, 150], "controllers.a.kc": [2, 5, 10]},
            "zip": {"controllers.*.k2": [5, 10], "controllers.*.k3": [10, 15]},
        },
    )
    sweep = load_sweep(path)
    (study,) = sweep.studies
    assert study.axes == [["controllers.*.k1"], ["controllers.a.kc"], ["controllers.*.k2", "controllers.*.k3"]]
    assert len(sweep.points) == 2 * 3 * 2
    pairs = {(p.overrides["controllers.*.k2"], p.overrides["controllers.*.k3"]) for p in sweep.points}
    assert pairs == {(5, 10), (10, 15)}  # zipped, never crossed
    point = next(
        p
        for p in sweep.points
        if p.overrides
        == {"controllers.*.k1": 50, "controllers.a.kc": 5, "controllers.*.k2": 10, "controllers.*.k3": 15}
    )
    a, b = point.experiment.controllers["a"].params, point.experiment.controllers["b"].params
    assert (a.k1, a.kc, a.k2, a.k3) == (50, 5, 10, 15)
    assert (b.k1, b.kc, b.k2, b.k3) == (50, 10, 10, 15)  # the wildcard reached b, the plain key did not


def test_studies_are_unions_and_equal_configs_share_a_hash(tmp_path) -> None:
    path = write_sweep(
        tmp_path,
        {"studies": {"k1": {"grid": {"controllers.*.k1": [100, 150]}}, "kc": {"grid": {"controllers.*.kc": [5, 10]}}}},
    )
    sweep = load_sweep(path)
    assert [s.name for s in sweep.studies] == ["k1", "kc"] and len(sweep.points) == 4
    # k1 = 150 and kc = 10 are both the defaults: the same configuration, one hash.
    assert len({p.key for p in sweep.points}) == 3


def test_bad_sweeps_are_config_errors(tmp_path) -> None:
    with pytest.raises(ConfigError, match="zip: expected non-empty lists of one length"):
        load_sweep(write_sweep(tmp_path, {"zip": {"controllers.*.k2": [1, 2], "controllers.*.k3": [1]}}))
    with pytest.raises(ConfigError, match=r"controllers\.a\.k1: expected a value >= 0"):
        load_sweep(write_sweep(tmp_path, {"grid": {"controllers.a.k1": [-1]}}))
    with pytest.raises(ConfigError, match=r"controllers\.zz\*: matches no key"):
        load_sweep(write_sweep(tmp_path, {"grid": {"controllers.zz*.k1": [1]}}))
    with pytest.raises(ConfigError, match="gird: unknown key"):
        load_sweep(write_sweep(tmp_path, {"gird": {"controllers.a.k1": [1]}}))


def test_braces_create_each_alternative() -> None:
    raw = {"controllers": {"w": {"type": "weighted_qp"}}}
    set_path(raw, "controllers.*.tasks.avoid_{red,green}.cost", 0.5, "x")
    assert raw["controllers"]["w"]["tasks"] == {"avoid_red": {"cost": 0.5}, "avoid_green": {"cost": 0.5}}


def test_cache_is_reused_and_force_recomputes(tmp_path) -> None:
    path = write_sweep(tmp_path, {"grid": {"controllers.*.k1": [100, 150]}})
    out = tmp_path / "out"
    first = run_sweep(load_sweep(path), out, workers=2)
    assert first.cached == 0 and len(first.metrics) == 2 and not first.errors
    assert len(list((out / "points").glob("*.json"))) == 2
    second = run_sweep(load_sweep(path), out, workers=2)
    assert second.cached == 2 and second.metrics == first.metrics
    forced = run_sweep(load_sweep(path), out, workers=1, force=True)
    assert forced.cached == 0 and len(forced.metrics) == 2
    # A changed base changes every hash: nothing is reused.
    changed = run_sweep(load_sweep(path, ["periods=2"]), out, workers=2)
    assert changed.cached == 0


def test_a_failing_point_is_recorded_and_the_sweep_goes_on(tmp_path, monkeypatch) -> None:
    path = write_sweep(tmp_path, {"grid": {"controllers.*.k1": [50, 100, 150]}})
    real = runner.run_experiment

    def flaky(experiment, progress=None):
        if experiment.controllers["a"].params.k1 == 100:
            raise RuntimeError("simulated crash")
        return real(experiment, progress)

    monkeypatch.setattr(runner, "run_experiment", flaky)  # forked workers inherit it
    out = tmp_path / "out"
    outcome = run_sweep(load_sweep(path), out, workers=2)
    assert len(outcome.metrics) == 2 and list(outcome.errors.values()) == ["RuntimeError: simulated crash"]
    write_sweep_results(outcome, out)
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    failed = [r for r in rows if r["status"] == "failed"]
    assert len(failed) == 1 and failed[0]["controllers.*.k1"] == "100" and "simulated crash" in failed[0]["error"]
    assert sum(r["status"] == "ok" for r in rows) == 4  # two points x two controllers
    assert len(list((out / "points").glob("*.json"))) == 2  # failures are not cached


def test_sweep_command_writes_tables_plots_and_report(tmp_path, capsys) -> None:
    path = write_sweep(
        tmp_path,
        {
            "studies": {
                "k1": {"grid": {"controllers.*.k1": [100, 150]}},
                "pair": {"grid": {"controllers.*.k2": [5, 10], "controllers.*.k3": [10, 15]}},
            }
        },
    )
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "2"]) == 0
    printed = capsys.readouterr().out
    assert "## k1" in printed and "## pair" in printed
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    assert len(rows) == (2 + 4) * 2
    assert {"ee_error_max_m", "min_clearance_m", "periods_completed", "controller"} <= set(rows[0])
    assert (out / "sweep_k1.png").is_file() and (out / "sweep_pair.png").is_file()  # line plot, heat map
    report = (out / "report.md").read_text()
    assert "![sweep_k1.png](sweep_k1.png)" in report and "## Environment" in report and "mujoco" in report
    assert json.loads((out / "sweep.json").read_text())["partial"] is False
    assert main(["report", str(out)]) == 0


def test_sweep_on_the_ray_engine_gives_the_local_metrics(tmp_path) -> None:
    pytest.importorskip("ray")
    path = write_sweep(tmp_path, {"grid": {"controllers.*.k1": [100, 150]}})
    local = run_sweep(load_sweep(path), tmp_path / "local", workers=2)
    assert main(["sweep", str(path), "--out", str(tmp_path / "ray"), "--workers", "2", "--engine", "ray"]) == 0
    on_ray = run_sweep(load_sweep(path), tmp_path / "ray", workers=2)  # read back from the Ray run's cache
    assert on_ray.cached == 2

    def comparable(metrics):
        timing = ("tick_time_median_us", "tick_time_p99_us")
        return {
            k: {n: {m: v for m, v in c.items() if m not in timing} for n, c in p.items()} for k, p in metrics.items()
        }

    assert comparable(on_ray.metrics) == comparable(local.metrics)


def test_a_sweep_without_obstacles_writes_every_file_without_clearance(tmp_path, capsys) -> None:
    base = {**BASE, "scene": str(ROOT / "scenes" / "xarm7.xml"), "trajectory": {"leg_time": 0.2, "blend": 0.1}}
    base["controllers"] = {"qp": {"type": "weighted_qp"}}
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    studies = {
        "line": {"grid": {"controllers.qp.damping": [1e-4, 1e-3]}},
        "map": {"grid": {"controllers.qp.damping": [1e-4, 1e-3], "controllers.qp.velocity_limit": [2, 3]}},
    }
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump({"name": "s", "base": "base.yaml", "studies": studies}))
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "2"]) == 0
    markdown = (out / "sweep.md").read_text()
    assert "| 1 | 0.0001 | qp |" in markdown and "clr" not in markdown  # no clearance column
    assert (out / "sweep_line.png").is_file() and (out / "sweep_map.png").is_file()  # line plot, heat map
    assert "## Environment" in (out / "report.md").read_text()
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    assert len(rows) == 6 and "min_clearance_m" not in rows[0]
    assert main(["report", str(out)]) == 0


def test_a_sweep_or_benchmark_into_another_commands_folder_keeps_it_whole_in_previous(tmp_path, capsys) -> None:
    from qp_redundancy.harness.results.folders import PREVIOUS

    out = tmp_path / "out"
    run_config = tmp_path / "run.yaml"
    run_config.write_text(yaml.safe_dump({**BASE, "trajectory": {"leg_time": 0.2, "blend": 0.1}}))
    assert main(["run", str(run_config), "--out", str(out), "--quiet"]) == 0
    run_files = sorted(p.name for p in out.iterdir())
    path = write_sweep(tmp_path, {"grid": {"controllers.*.k1": [100]}})
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 0
    assert sorted(p.name for p in (out / PREVIOUS).iterdir()) == run_files  # the run, whole
    assert not (out / "metrics.json").exists() and (out / "sweep.json").is_file()
    assert (out / "report.md").read_text().startswith("# Sweep s")
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 0  # its own folder: the cache
    assert "1 reused from the cache" in capsys.readouterr().out
    assert (out / PREVIOUS / "metrics.json").is_file()
    suite = tmp_path / "suite.yaml"
    suite.write_text(yaml.safe_dump({"name": "b", "base": "base.yaml", "seed": 1, "scenes": 1}))
    assert main(["benchmark", str(suite), "--out", str(out), "--workers", "1"]) == 0
    assert (out / PREVIOUS / "sweep.json").is_file() and (out / PREVIOUS / "points").is_dir()
    assert not (out / PREVIOUS / PREVIOUS).exists()  # only the results before are kept
    assert not (out / "sweep.json").exists() and (out / "benchmark.json").is_file()
    assert (out / "report.md").read_text().startswith("# Benchmark b")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["base.yaml", "out", "run.yaml", "suite.yaml", "sweep.yaml"]
