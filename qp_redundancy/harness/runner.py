"""Run an experiment: every controller on the same scenario, then metrics and results."""

from __future__ import annotations

import contextlib
import gc
import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from ..control.motion import Motion, build_motion
from ..control.paths import Trajectory
from ..control.scene import Scene
from ..control.simulate import RunLog, simulate
from .config import Experiment
from .config.experiment import load_scene
from .config.trajectory import build_trajectory as trajectory_from_config
from .metrics import compute_metrics
from .progress import TICKS_PER_UPDATE, Progress
from .results import write_folder, write_results
from .results.locks import held_signals
from .results.run_folder import StagedRun

log = logging.getLogger(__name__)
LOGGED_EVENTS = 5  # per controller; metrics.json lists them all


@dataclass
class ExperimentResult:
    """Metrics and per-tick logs of every controller of one experiment run."""

    experiment: Experiment
    metrics: dict[str, dict[str, Any]] = field(default_factory=dict)
    logs: dict[str, RunLog] = field(default_factory=dict)
    interrupted: bool = False


def build_scene(experiment: Experiment) -> Scene:
    """A fresh scene: the robot, the obstacles added, moved and resized as configured."""
    return load_scene(experiment)


def build_motions(experiment: Experiment, scene: Scene) -> dict[str, Motion]:
    """The motion law of every obstacle that has one, from its (possibly overridden) position."""
    return {
        name: build_motion(o.motion, scene.obstacle_position(name))
        for name, o in experiment.obstacles.items()
        if o.motion is not None
    }


def build_trajectory(experiment: Experiment, scene: Scene | None = None) -> Trajectory:
    """The experiment's path; waypoint and circle paths start where the end effector of
    ``scene`` (default: a fresh one) is at the start pose."""
    scene = scene or build_scene(experiment)
    data = mujoco.MjData(scene.model)
    data.qpos[:] = scene.q0
    mujoco.mj_kinematics(scene.model, data)
    return trajectory_from_config(experiment.trajectory, experiment.periods, data.site_xpos[scene.ee_site_id].copy())


def velocity_limits(experiment: Experiment, scene: Scene) -> float | np.ndarray:
    """The speed limits the metrics score against (rad/s): the robot's per joint, or the
    experiment's one for every joint."""
    return scene.velocity_limits if scene.velocity_limits is not None else experiment.velocity_limit


def run_experiment(
    experiment: Experiment,
    progress: Progress | None = None,
    on_run: Callable[[str, RunLog], None] | None = None,
) -> ExperimentResult:
    """Simulate every controller of ``experiment`` on a fresh scene each; Ctrl-C stops early
    with what is done. The events of a run are logged at INFO level (``-v``); the summary
    names where each controller did not meet the task.

    Args:
        experiment: a validated experiment.
        progress: shows each controller's run tick by tick (a bar on a terminal, a line per
            finished controller elsewhere); None shows nothing.
        on_run: if given, handed each controller's log (``on_run(name, log)``) once its
            metrics are computed, and the log is then dropped rather than kept in the result
            (so that a long experiment holds one full log at a time).

    Returns:
        Metrics per controller, and logs unless ``on_run`` took them; ``interrupted`` when
        stopped early.
    """
    result = ExperimentResult(experiment)
    trajectory = build_trajectory(experiment)
    try:
        for name, spec in experiment.controllers.items():
            controller = spec.build(experiment.dt)
            scene = build_scene(experiment)
            run = simulate(
                scene,
                controller,
                trajectory,
                experiment.dt,
                velocity_limit=velocity_limits(experiment, scene),
                motions=build_motions(experiment, scene),
                plant=experiment.simulation,
                on_progress=_ticks(progress, f"{name} ({spec.type})"),
                progress_every=TICKS_PER_UPDATE,
            )
            if progress:
                progress.finish()  # off a terminal: "name (type): N ticks in T s"
            for event in run.events[:LOGGED_EVENTS]:
                log.info("%s: tick %d (t = %.2f s) %s: %s", name, event.tick, event.time, event.kind, event.message)
            if len(run.events) > LOGGED_EVENTS:
                log.info("%s: %d more events (all in metrics.json)", name, len(run.events) - LOGGED_EVENTS)
            if run.ticks:
                # A signal while the metrics and the time series are made waits for both: the
                # results never list a controller whose time series is missing.
                with held_signals():
                    result.metrics[name] = compute_metrics(run)
                    if on_run is None:
                        result.logs[name] = run
                    else:
                        on_run(name, run)
            if run.interrupted:
                result.interrupted = True
                break
            # The controller, its MuJoCo data and mink objects form reference cycles: free them
            # (and a log handed to on_run) before the next controller runs rather than
            # whenever the collector gets to them.
            del controller, run
            gc.collect()
    except KeyboardInterrupt:  # between two controllers
        result.interrupted = True
    return result


def _ticks(progress: Progress | None, label: str) -> Callable[[int, int], None] | None:
    """The closed loop's progress callback for one controller's run (None: no display)."""
    if progress is None:
        return None

    def report(done: int, total: int) -> None:
        if done == 0:
            progress.start(label, total, "tick")
        progress.update(done)

    return report


def save_result(result: ExperimentResult, out_dir: Path, command: list[str] | None = None) -> str:
    """Write the results folder (atomically), recording ``command`` as the command line that
    produced it, and return the summary text."""
    return write_results(
        out_dir,
        result.experiment.name,
        result.experiment.resolved(),
        result.metrics,
        result.logs,
        partial=result.interrupted,
        command=command,
    )


class _NothingFinished(Exception):
    """No controller finished a tick: the staged results folder is discarded."""


def run_and_save(
    experiment: Experiment,
    out_dir: Path,
    progress: Progress | None = None,
    command: list[str] | None = None,
    before_writing: Callable[[], None] | None = None,
) -> tuple[ExperimentResult, str] | None:
    """Run ``experiment`` (as :func:`run_experiment`) straight into its results folder: each
    controller's time series is written as soon as its run ends and only what the report and
    plots take of its log is kept, so a long experiment holds one full log at a time; the
    folder is swapped in whole at the end (as :func:`save_result`).

    Args:
        experiment: a validated experiment.
        out_dir: the results folder (replaced as a whole).
        progress: the run's progress display (None: nothing shown).
        command: the command line recorded with the results (default: this process's).
        before_writing: called once the runs are done, before the rest of the folder is written.

    Returns:
        The result (metrics, no logs) and the summary text; None when no controller finished
        a tick (interrupted at once), and then nothing is written.
    """
    done: list[tuple[ExperimentResult, str]] = []
    # From the end of the runs to the folder in place a signal waits (and is acted on after):
    # a finished run is never lost to one arriving while the plots are drawn.
    writing = contextlib.ExitStack()

    def fill(staging: Path) -> None:
        staged = StagedRun(staging)
        result = run_experiment(experiment, progress, on_run=staged.add)
        if not result.metrics:
            raise _NothingFinished
        writing.enter_context(held_signals())
        if before_writing is not None:
            before_writing()
        summary = staged.finish(experiment.name, experiment.resolved(), result.metrics, result.interrupted, command)
        done.append((result, summary))

    try:
        with writing:
            write_folder(out_dir, fill)
    except _NothingFinished:
        return None
    return done[0]


def default_out_dir(experiment: Experiment) -> Path:
    return Path("results") / experiment.name
