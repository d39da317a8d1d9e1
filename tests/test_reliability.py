"""Impossible scenarios, numerical faults and interrupts end in a completed, honest run."""

from __future__ import annotations

import importlib
import json
import multiprocessing
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from qp_redundancy.cli import main
from qp_redundancy.control.controllers import (
    HierarchicalQpController,
    PseudoinverseController,
    WeightedQpController,
)
from qp_redundancy.control.controllers.base import Controller
from qp_redundancy.harness.results import write_atomic
from tests.helpers import DT, ROOT, assert_limits_hold_every_tick, report_trajectory, run_controller

SCENE = str(ROOT / "scenes" / "xarm7_obstacles.xml")
CONTROLLERS = {
    "pinv": {"type": "pseudoinverse"},
    "weighted": {"type": "weighted_qp", "collision_limit": {"min_distance": 0.01}},
    "hierarchical": {"type": "hierarchical_qp", "collision_limit": {"min_distance": 0.01}},
}
SCENARIOS = {
    "pb_out_of_reach": {"trajectory": {"pb": [1.2, 0.2, 0.199]}},
    "obstacle_on_the_line": {"obstacles": {"obstacle_red": {"pos": [0.617, 0.14, 0.4]}}},
    "fully_stretched": {"trajectory": {"pa": [0.0, 0.0, 1.2], "pb": [0.0, 0.0, 1.2]}},
}


@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_impossible_scenarios_complete_with_limits_and_say_where(tmp_path, capsys, scenario) -> None:
    config = {"name": scenario, "scene": SCENE, "periods": 1, "controllers": CONTROLLERS, **SCENARIOS[scenario]}
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(config))
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 0
    printed = (out / "summary.md").read_text()
    metrics = json.loads((out / "metrics.json").read_text())["controllers"]
    for name in ("weighted", "hierarchical"):
        m = metrics[name]
        assert m["ticks"] == 301
        assert m["joint_limit_violations"] == 0 and m["joint_velocity_violations"] == 0
        assert not m["task_met"]
        assert all({"tick", "time", "kind", "message"} <= set(e) for e in m["events"])
        assert m["solver_failures"] == sum(e["kind"] == "solver_failure" for e in m["events"])
        assert np.isfinite(m["ee_error_max_m"]) and np.isfinite(m["min_clearance_m"])
    assert metrics["pinv"]["ticks"] == 301
    assert "the task could not be met" in printed
    if scenario in ("pb_out_of_reach", "fully_stretched", "obstacle_on_the_line"):
        assert any(e["kind"] == "tracking_lost" for e in metrics["weighted"]["events"])


def test_an_obstacle_through_the_arm_at_the_start_is_refused_by_the_config_and_survived_by_the_loop(
    tmp_path, capsys
) -> None:
    """A configuration that starts the arm inside an obstacle is bad input (one line, exit 2);
    the loop itself, given that start anyway, completes and the QP controllers get out."""
    config = {"name": "inside", "scene": SCENE, "periods": 1, "controllers": CONTROLLERS}
    config["obstacles"] = {"obstacle_red": {"pos": [0.45, 0.0, 0.4]}}
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(config))
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "start pose in collision" in err and "obstacle_red" in err
    for cls in (WeightedQpController, HierarchicalQpController):
        log = run_controller(
            cls(DT, collision_limit={"min_distance": 0.01}),
            report_trajectory(1),
            obstacles={"obstacle_red": {"pos": [0.45, 0.0, 0.4]}},
        )
        assert_limits_hold_every_tick(log)
        # The obstacle's axis lies on the forearm's at the start (-11.3 cm, the deepest
        # possible); the penetration never deepens and the arm gets out.
        clearance = log.distances.reshape(log.ticks, -1).min(axis=1)
        assert clearance[0] < 0 and min(clearance) >= clearance[0] - 1e-3
        assert clearance[-1] > 0


class NaNAt(Controller):
    """Zero velocity, but NaN at tick 5."""

    type_name = "test"

    def __init__(self):
        super().__init__(DT, params=object())

    def reset(self, scene, q0):
        pass

    def __call__(self, state, reference):
        if state.tick == 5:
            return np.full(7, np.nan)
        return np.full(7, 0.1)


def test_non_finite_commands_and_states_never_reach_the_integrator(monkeypatch) -> None:
    simulate = importlib.import_module("qp_redundancy.control.plant")
    real = simulate.integrate
    calls = {"n": 0}

    def faulty_plant(q, qdot, dt):  # the plant returns garbage once, after tick 9
        calls["n"] += 1
        return np.full_like(q, np.inf) if calls["n"] == 10 else real(q, qdot, dt)

    monkeypatch.setattr(simulate, "integrate", faulty_plant)
    log = run_controller(NaNAt(), trajectory=report_trajectory(1))
    assert np.isfinite(log.q).all() and np.isfinite(log.qdot).all()
    kinds = [(e.tick, e.message) for e in log.events]
    assert (5, "non-finite command; zero velocity") in kinds
    assert (10, "non-finite state; last finite state held") in kinds
    np.testing.assert_array_equal(log.qdot[5], 0.0)
    np.testing.assert_array_equal(log.q[10], log.q[9])


def test_a_solver_that_fails_is_counted_and_replaced_by_zero_velocity(monkeypatch) -> None:
    from qp_redundancy.control.qp import base

    controller = WeightedQpController(DT)
    log_ok = run_controller(controller, trajectory=report_trajectory(1))
    assert not log_ok.events
    failing = WeightedQpController(DT)
    real_reset = failing.reset

    def reset(scene, q0):
        real_reset(scene, q0)
        original = failing.backend.solve
        calls = {"n": 0}

        def flaky(*args, **kwargs):
            calls["n"] += 1
            if calls["n"] % 50 == 0:
                return base.QpSolution(None, False, "injected failure")
            return original(*args, **kwargs)

        failing.backend.solve = flaky

    failing.reset = reset
    log = run_controller(failing, trajectory=report_trajectory(1))
    assert_limits_hold_every_tick(log)
    failures = [e for e in log.events if e.kind == "solver_failure"]
    assert len(failures) == 301 // 50
    assert all("injected failure" in e.message and "zero velocity" in e.message for e in failures)
    for e in failures:
        np.testing.assert_array_equal(log.qdot[e.tick], 0.0)


def test_pseudoinverse_at_a_singularity_stays_finite() -> None:
    from qp_redundancy.control.trajectory import LineTrajectory

    stretched = LineTrajectory.for_periods([0.0, 0.0, 1.2], [0.0, 0.0, 1.2], periods=1)
    log = run_controller(PseudoinverseController(DT), trajectory=stretched)
    assert np.isfinite(log.q).all() and np.isfinite(log.qdot).all()


def test_atomic_write_leaves_the_old_file_or_the_new_one(tmp_path, monkeypatch) -> None:
    target = tmp_path / "metrics.json"
    write_atomic(target, '{"old": true}')

    def crash(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(OSError):
        write_atomic(target, '{"new": tru')
    assert target.read_text() == '{"old": true}'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metrics.json"]


def _after(seconds: float):
    start = time.time()
    return lambda: time.time() > start + seconds


def _interrupt(args: list[str], cwd, wait_for) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    process = subprocess.Popen(
        [sys.executable, "-m", "qp_redundancy.cli", *args],
        cwd=cwd,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    deadline = time.time() + 60
    while time.time() < deadline and not wait_for():
        time.sleep(0.05)
    time.sleep(0.3)
    os.killpg(process.pid, signal.SIGINT)
    stdout, stderr = process.communicate(timeout=60)
    return subprocess.CompletedProcess(process.args, process.returncode, stdout, stderr)


def _interrupted_sweep(
    tmp_path, base: dict, grid: dict, workers: int
) -> tuple[subprocess.CompletedProcess, Path, Path]:
    """A sweep of ``grid`` over ``base`` interrupted by Ctrl-C once its first point is
    written: (the finished process, the sweep file, the results folder)."""
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump({"name": "s", "base": "base.yaml", "grid": grid}))
    out = tmp_path / "out"
    points = out / "points"
    done = _interrupt(
        ["sweep", str(path), "--out", str(out), "--workers", str(workers)],
        tmp_path,
        lambda: points.is_dir() and len(list(points.glob("*.json"))) >= 1,
    )
    return done, path, out


def test_ctrl_c_during_run_writes_partial_results(tmp_path) -> None:
    config = {
        "name": "long",
        "scene": SCENE,
        "periods": 400,
        "controllers": {"pinv": {"type": "pseudoinverse"}, "qp": {"type": "weighted_qp"}},
    }
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(config))
    out = tmp_path / "out"
    done = _interrupt(["run", str(path), "--out", str(out)], tmp_path, _after(2.0))
    assert done.returncode == 130, done.stderr
    assert "Traceback" not in done.stderr
    document = json.loads((out / "metrics.json").read_text())
    assert document["partial"] is True
    ticks = document["controllers"]["pinv"]["ticks"]
    assert 0 < ticks < 400 * 200 + 101
    assert "(partial)" in (out / "summary.md").read_text()


def test_ctrl_c_during_sweep_keeps_finished_points_and_resumes(tmp_path) -> None:
    base = {"name": "b", "scene": SCENE, "periods": 3, "controllers": {"qp": {"type": "hierarchical_qp"}}}
    grid = {"controllers.qp.tasks.avoid_red.cost": [0.05, 0.1, 0.15, 0.2, 0.25, 0.3]}
    done, path, out = _interrupted_sweep(tmp_path, base, grid, workers=1)
    points = out / "points"
    assert done.returncode == 130, done.stderr
    assert "Traceback" not in done.stderr
    finished = len(list(points.glob("*.json")))
    assert 1 <= finished < 6
    assert json.loads((out / "sweep.json").read_text())["partial"] is True
    again = subprocess.run(
        [sys.executable, "-m", "qp_redundancy.cli", "sweep", str(path), "--out", str(out)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert again.returncode == 0, again.stderr
    assert f"{finished} reused from the cache" in again.stdout
    assert len(list(points.glob("*.json"))) == 6


def test_ctrl_c_with_an_idle_worker_prints_no_traceback(tmp_path) -> None:
    """Two workers, a short and a long point: Ctrl-C arrives while one worker waits idle for
    a job that will never come and the other runs; neither prints a traceback."""
    base = {"name": "b", "scene": SCENE, "periods": 1, "controllers": {"pinv": {"type": "pseudoinverse"}}}
    done, _, out = _interrupted_sweep(tmp_path, base, {"periods": [1, 600]}, workers=2)
    points = out / "points"
    assert done.returncode == 130, done.stderr
    assert "Traceback" not in done.stderr, done.stderr
    assert len(list(points.glob("*.json"))) == 1


def _deaf_to_sigterm(started: str) -> str:
    """A job that ignores SIGTERM, as a worker does whose SIGTERM the pool's own result
    handling swallowed, says so in the file ``started``, then runs on."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    Path(started).write_text(str(os.getpid()))
    time.sleep(60.0)
    return started


def _dies_on_two(x: int) -> dict:
    if x == 2:
        os._exit(3)  # as a crash in compiled code or the out-of-memory killer would end it
    return {"x": x}


def test_a_worker_that_dies_fails_its_job_alone(tmp_path) -> None:
    """A dead worker breaks the whole process pool: the other jobs still run and are cached,
    the job whose worker died is the only one recorded as failed, on every invocation."""
    from qp_redundancy.harness.engine.jobs import Job, run_jobs

    jobs = [Job(f"k{i}", i, {"i": i}) for i in range(5)]
    for cached in (0, 4):
        outcome = run_jobs(jobs, _dies_on_two, tmp_path, workers=2)
        assert outcome.cached == cached and sorted(outcome.results) == ["k0", "k1", "k3", "k4"]
        assert list(outcome.errors) == ["k2"] and "WorkerDied" in outcome.errors["k2"]


def test_stopping_the_local_pool_ends_a_worker_that_survives_sigterm(tmp_path) -> None:
    """An interrupted pool's stop ends every worker, also one that outlives SIGTERM, so that
    the interpreter's exit (which joins the pool's workers) cannot hang on it."""
    from qp_redundancy.harness.engine.jobs import Job
    from qp_redundancy.harness.engine.local import local_stream

    started = tmp_path / "started"
    before = {p.pid for p in multiprocessing.active_children()}
    _, stop = local_stream(_deaf_to_sigterm, {"a": Job("a", str(started))}, workers=1)
    deadline = time.time() + 60
    while not started.exists() and time.time() < deadline:
        time.sleep(0.05)
    worker = int(started.read_text())  # the job runs, deaf to SIGTERM
    t0 = time.time()
    stop()
    assert time.time() - t0 < 30
    assert not [p for p in multiprocessing.active_children() if p.pid not in before]
    with pytest.raises(ProcessLookupError):
        os.kill(worker, 0)  # gone, not only reaped from the list


_ORPHAN_PROGRAM = """
import os, sys, time
from pathlib import Path
from qp_redundancy.harness.engine.jobs import Job
from qp_redundancy.harness.engine.local import local_stream

def job(folder):
    Path(folder, str(os.getpid())).write_text("")
    time.sleep(120.0)
    return folder

folder = sys.argv[1]
stream, stop = local_stream(job, {k: Job(k, folder) for k in "abcd"}, workers=2)
for _ in stream:
    pass
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the parent-death signal is Linux's")
def test_workers_end_when_their_sweep_is_killed(tmp_path) -> None:
    """SIGKILL on the process that runs the pool (nothing of it can clean up): its busy
    workers end by themselves instead of waiting for ever for the next job (they did, as
    orphans, for 18 minutes in one campaign)."""
    parent = subprocess.Popen([sys.executable, "-c", _ORPHAN_PROGRAM, str(tmp_path)], cwd=ROOT)
    deadline = time.time() + 60
    while len(list(tmp_path.iterdir())) < 2 and time.time() < deadline:
        time.sleep(0.05)
    workers = [int(p.name) for p in tmp_path.iterdir()]
    assert len(workers) == 2
    parent.kill()
    parent.wait()
    deadline = time.time() + 20
    alive = workers
    while alive and time.time() < deadline:
        time.sleep(0.1)
        alive = [pid for pid in workers if _alive(pid)]
    assert not alive, alive


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as stat:  # a zombie is gone but for its exit status
        return stat.read().split(")")[-1].split()[0] != "Z"


def _two_controllers(folder: Path) -> Path:
    """A short run of the law and the weighted QP, written to ``folder``/exp.yaml."""
    config = folder / "exp.yaml"
    controllers = {"pinv": {"type": "pseudoinverse"}, "qp": {"type": "weighted_qp"}}
    scene = str(ROOT / "scenes" / "xarm7_obstacles.xml")
    trajectory = {"leg_time": 0.2, "blend": 0.1}
    config.write_text(
        yaml.safe_dump(
            {"name": "quick", "scene": scene, "periods": 1, "trajectory": trajectory, "controllers": controllers}
        )
    )
    return config


def test_an_interrupt_while_a_time_series_is_written_keeps_it_with_its_metrics(tmp_path, monkeypatch, capsys) -> None:
    """Ctrl-C arriving just as a controller's run is being saved: the partial results list
    that controller only with its time series (the signal waits for the write)."""
    from qp_redundancy.harness.results import run_folder

    original = run_folder.StagedRun.add

    def interrupted_add(self, name, log):
        signal.raise_signal(signal.SIGINT)  # delivered now unless held
        original(self, name, log)

    monkeypatch.setattr(run_folder.StagedRun, "add", interrupted_add)
    config = _two_controllers(tmp_path)
    out = tmp_path / "out"
    assert main(["run", str(config), "--out", str(out), "--quiet"]) == 130
    document = json.loads((out / "metrics.json").read_text())
    assert document["partial"] and list(document["controllers"]) == ["pinv"]
    assert (out / "timeseries_pinv.csv").is_file()


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_the_finished_run_is_written_keeps_it_whole(tmp_path, monkeypatch, signum) -> None:
    """Ctrl-C or SIGTERM while the plots and report of a finished run are drawn: the signal
    waits until the folder is in place, then ends the command; the run is written whole
    (it was lost, folder and all, when the signal arrived there)."""
    from qp_redundancy.harness.results import run_folder

    original = run_folder.StagedRun.finish

    def interrupted_finish(self, *args, **kwargs):
        signal.raise_signal(signum)  # delivered now unless held
        return original(self, *args, **kwargs)

    monkeypatch.setattr(run_folder.StagedRun, "finish", interrupted_finish)
    config = _two_controllers(tmp_path)
    out = tmp_path / "out"
    assert main(["run", str(config), "--out", str(out), "--quiet"]) == 128 + signum
    document = json.loads((out / "metrics.json").read_text())
    assert not document.get("partial") and list(document["controllers"]) == ["pinv", "qp"]
    assert (out / "report.md").is_file() and (out / "ee_error.png").is_file()
