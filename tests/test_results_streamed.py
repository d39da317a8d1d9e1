"""A run's memory: the closed loop's log is preallocated, and ``qp-redundancy run`` writes each
controller's results as its run ends (keeping only what the plots draw), with the very files
the full logs give."""

from __future__ import annotations

import json

import numpy as np

from qp_redundancy.control.controllers import WeightedQpController, WeightedQpParams
from qp_redundancy.control.simulate import LOG_ARRAYS, RunLog, simulate
from qp_redundancy.control.trajectory import LineTrajectory
from qp_redundancy.harness.config import load_experiment
from qp_redundancy.harness.results.curves import RunCurves
from qp_redundancy.harness.runner import run_and_save, run_experiment, save_result


def test_run_log_is_preallocated_and_never_grows(scene, monkeypatch) -> None:
    made: list[RunLog] = []
    real_init = RunLog.__init__

    def capture(self, *args, **kwargs) -> None:
        real_init(self, *args, **kwargs)
        made.append(self)

    monkeypatch.setattr(RunLog, "__init__", capture)
    seen: list[dict[str, tuple[tuple[int, ...], int]]] = []

    def on_progress(done: int, total: int) -> None:  # the arrays' shapes and buffers, mid-run
        seen.append({name: (getattr(made[0], name).shape, getattr(made[0], name).ctypes.data) for name in LOG_ARRAYS})

    trajectory = LineTrajectory(np.array([0.617, -0.2, 0.199]), np.array([0.617, 0.2, 0.199]), 1.0, 0.1, legs=2)
    controller = WeightedQpController(0.01, WeightedQpParams())
    log = simulate(scene, controller, trajectory, 0.01, on_progress=on_progress, progress_every=50)
    assert len(made) == 1 and made[0] is log
    assert len(seen) >= 4 and all(state == seen[0] for state in seen)  # never reallocated
    assert all(shape[0] == log.ticks for shape, _ in seen[0].values())  # every tick's row from the start


def _without_tick_times(folder) -> dict[str, object]:
    """Every file of a results folder, tick times and provenance left out."""
    files: dict[str, object] = {}
    for path in sorted(folder.iterdir()):
        if path.name == "metrics.json":
            document = json.loads(path.read_text())
            document.pop("provenance")
            for metrics in document["controllers"].values():
                metrics.pop("tick_time_median_us"), metrics.pop("tick_time_p99_us")
            files[path.name] = document
        elif path.name.startswith("timeseries_"):
            rows = [line.split(",") for line in path.read_bytes().decode().split("\r\n")]
            column = rows[0].index("compute_us")
            files[path.name] = [row[:column] + row[column + 1 :] for row in rows]
        elif path.suffix == ".md":
            dated = ("| tick time", "- Run on ", "Report written ")
            files[path.name] = [line for line in path.read_text().splitlines() if not line.startswith(dated)]
        else:
            files[path.name] = path.read_bytes()
    return files


def test_streamed_results_are_those_of_the_full_logs(tmp_path) -> None:
    """13 periods (drawn as envelopes), two controllers: the streamed folder holds the files,
    plots included, that writing the full logs at the end gives."""
    experiment = load_experiment("long_horizon", ["periods=13"])
    experiment.controllers = {name: experiment.controllers[name] for name in ("pinv_midpoint", "pinv_obstacle")}
    full = run_experiment(experiment)
    save_result(full, tmp_path / "full", ["qp-redundancy", "run"])
    saved = run_and_save(experiment, tmp_path / "streamed", command=["qp-redundancy", "run"])
    assert saved is not None
    result, summary = saved
    assert not result.logs and summary == (tmp_path / "streamed" / "summary.md").read_text()
    full_files, streamed_files = _without_tick_times(tmp_path / "full"), _without_tick_times(tmp_path / "streamed")
    assert set(full_files) >= {"joints.png", "timeseries_pinv_obstacle.csv", "metrics.json", "report.md"}
    for name in full_files:
        assert streamed_files[name] == full_files[name], name
    assert set(streamed_files) == set(full_files)
    # What is kept of a long run is its envelopes, never a view of a full log's arrays.
    curves = RunCurves.of(full.logs)
    assert curves.long
    for figures in curves.panels.values():
        for panel in figures.values():
            for curve in panel:
                assert curve.envelope is not None and curve.values.size < 250
                for array in (curve.time_s, curve.values, *curve.envelope):
                    for log in full.logs.values():
                        assert not any(np.shares_memory(array, getattr(log, name)) for name in LOG_ARRAYS)
