"""Benchmark: QP controller tick times against the pseudoinverse law and the naive mink path,
measured in one process on the same ticks, plus obstacle scaling and the experiment's wall time.

Machines are shared and noisy, so every figure that is compared is measured interleaved with
the figures it is compared with (same ticks, rotating order) and only ratios are judged.
"""

from __future__ import annotations

import copy
import math
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mink
import numpy as np

from ..control.controllers import Controller, WeightedQpController, WeightedQpParams
from ..control.qp.osqp_ import DEFAULT_SETTINGS
from ..control.scene import Scene
from ..control.state import Reference, State
from ..control.tasks import ObstacleDistanceSpec
from ..errors import ConfigError
from .config import Experiment, load_experiment
from .runner import build_scene, build_trajectory, run_experiment

# The naive path solves with the same OSQP settings, from a cold start every tick.
NAIVE_SETTINGS = {k: v for k, v in DEFAULT_SETTINGS.items() if k != "warm_starting"}


def naive_settings(params: WeightedQpParams) -> dict[str, Any]:
    """The OSQP settings of the persistent backend, for a cold solve."""
    return {**NAIVE_SETTINGS, **{k: v for k, v in params.solver_settings.items() if k != "warm_starting"}}


SCALING_COUNTS = (2, 8, 32)
TARGETS = {
    "weighted_vs_pseudoinverse": ("weighted QP tick <= 3 x the original law's", 3.0, "<="),
    "naive_vs_weighted": ("weighted QP at least 4 x faster than naive mink.solve_ik", 4.0, ">="),
    "hierarchical_vs_weighted": ("hierarchical QP (3 levels) <= 2.5 x weighted", 2.5, "<="),
    "scaling_32_vs_2": ("32 obstacles <= 3 x the tick with 2", 3.0, "<="),
}


class NaiveMinkWeightedQp(WeightedQpController):
    """The weighted QP through ``mink.solve_ik(..., solver="osqp")``: the same tasks, limits
    and damping, but the dense problem is rebuilt, converted to sparse and set up in a new
    OSQP workspace on every tick."""

    def __call__(self, state: State, reference: Reference) -> np.ndarray:
        stack = self.stack
        stack.prepare(state, reference)
        limits = [stack.joint_box, *self.limits]
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # qpsolvers warns about dense inputs
                return mink.solve_ik(
                    stack.configuration,
                    self.tasks,
                    self.dt,
                    solver="osqp",
                    damping=self.params.damping,
                    limits=limits,
                    **naive_settings(self.params),
                )
        except mink.NoSolutionFound as exc:
            self._report(state, "solver_failure", f"naive mink path: {exc}; zero velocity")
            return np.zeros(len(state.q))


@dataclass
class Timing:
    """Tick times of one contender (us)."""

    samples_us: list[float]

    @property
    def median_us(self) -> float:
        return float(np.median(self.samples_us))

    @property
    def p99_us(self) -> float:
        return float(np.percentile(self.samples_us, 99))


def _timed(controller: Controller, state: State, reference: Reference) -> tuple[np.ndarray, float]:
    start = time.perf_counter_ns()
    qdot = controller(state, reference)
    return qdot, (time.perf_counter_ns() - start) / 1e3


def _driver_name(experiment: Experiment) -> str:
    for name, spec in experiment.controllers.items():
        if spec.type == "weighted_qp":
            return name
    raise ConfigError(
        experiment.source, "controllers", "the benchmark needs a weighted_qp controller to drive the loop"
    )


def interleaved_run(
    controllers: dict[str, tuple[Controller, Scene]], driver: str, experiment: Experiment, ticks: int
) -> tuple[dict[str, Timing], float]:
    """Drive the loop with ``driver``; at every tick time every controller on the same state,
    in a fresh random order (so that no controller always runs after the same one, with its
    caches). Returns the timings and the largest |qdot_naive - qdot_driver| seen (when a
    naive controller is among them)."""
    trajectory = build_trajectory(experiment)
    dt = experiment.dt
    q = next(iter(controllers.values()))[1].q0.copy()
    for controller, scene in controllers.values():
        controller.attach_trajectory(trajectory)
        controller.reset(scene, q.copy())
    names = list(controllers)
    timings = {name: Timing([]) for name in names}
    deviation = 0.0
    order = np.random.default_rng(0)
    for tick in range(ticks):
        state = State(tick, tick * dt, q.copy())
        reference = trajectory(tick * dt)
        commands = {}
        for k in order.permutation(len(names)):
            name = names[k]
            commands[name], elapsed = _timed(controllers[name][0], state, reference)
            timings[name].samples_us.append(elapsed)
        if "naive_mink_osqp" in commands:
            deviation = max(deviation, float(np.abs(commands["naive_mink_osqp"] - commands[driver]).max()))
        q = q + commands[driver] * dt
    return timings, deviation


def extra_cylinder_positions(count: int) -> list[list[float]]:
    """``count`` cylinder centres on a circle of radius 1.5 m behind the arm (x < 0)."""
    angles: list[float] = list(np.linspace(0.6 * math.pi, 1.4 * math.pi, count)) if count else []
    return [[1.5 * math.cos(a), 1.5 * math.sin(a), 0.4] for a in angles]


def scaling_run(experiment: Experiment, params: WeightedQpParams, ticks: int) -> dict[str, float]:
    """Median weighted-QP tick with 2, 8 and 32 obstacles, one soft distance task each,
    the three loops interleaved tick by tick."""
    runs: list[tuple[str, Controller[Any], np.ndarray, list[float]]] = []
    for count in SCALING_COUNTS:
        scene = Scene.with_extra_cylinders(experiment.scene_path, extra_cylinder_positions(count - 2))
        scene.apply_obstacles({n: {"pos": o.pos, "radius": o.radius} for n, o in experiment.obstacles.items()})
        scaled = copy.deepcopy(params)
        template = scaled.tasks.get("avoid_red", ObstacleDistanceSpec(obstacle="obstacle_red"))
        for name in scene.obstacle_ids:
            if name.startswith("extra_"):
                scaled.tasks[f"avoid_{name}"] = ObstacleDistanceSpec(**{**vars(template), "obstacle": name})
        controller = WeightedQpController(experiment.dt, scaled)
        controller.reset(scene, scene.q0.copy())
        runs.append((str(count), controller, scene.q0.copy(), []))
    trajectory = build_trajectory(experiment)
    order = np.random.default_rng(1)
    for tick in range(ticks):
        reference = trajectory(tick * experiment.dt)
        for index in order.permutation(len(runs)):
            label, controller, q, samples = runs[index]
            qdot, elapsed = _timed(controller, State(tick, tick * experiment.dt, q.copy()), reference)
            samples.append(elapsed)
            q += qdot * experiment.dt
    return {label: float(np.median(samples)) for label, _, _, samples in runs}


def run_benchmark(config: str | Path = "experiments/compare.yaml", ticks: int | None = None) -> dict[str, Any]:
    """Every figure of the benchmark, as a JSON-ready mapping."""
    experiment = load_experiment(config)
    driver = _driver_name(experiment)
    total_ticks = int(round(build_trajectory(experiment).duration / experiment.dt)) + 1
    ticks = total_ticks if ticks is None else min(ticks, total_ticks)
    controllers: dict[str, tuple[Controller, Scene]] = {}
    for name, spec in experiment.controllers.items():
        controllers[name] = (spec.build(experiment.dt), build_scene(experiment))
    driver_params = experiment.controllers[driver].params
    controllers["naive_mink_osqp"] = (NaiveMinkWeightedQp(experiment.dt, driver_params), build_scene(experiment))
    timings, deviation = interleaved_run(controllers, driver, experiment, ticks)

    pinv = next(n for n, s in experiment.controllers.items() if s.type == "pseudoinverse")
    hierarchical = next(
        (n for n, s in experiment.controllers.items() if s.type == "hierarchical_qp" and len(s.params.levels) == 3),
        None,
    )
    scaling = scaling_run(experiment, driver_params, min(ticks, 600))
    start = time.perf_counter()
    run_experiment(experiment)
    wall = time.perf_counter() - start

    result: dict[str, Any] = {
        "ticks": ticks,
        "driver": driver,
        "controllers": {
            name: {"type": experiment.controllers[name].type, "median_us": t.median_us, "p99_us": t.p99_us}
            for name, t in timings.items()
            if name in experiment.controllers
        },
        "naive_mink_osqp": {
            "median_us": timings["naive_mink_osqp"].median_us,
            "p99_us": timings["naive_mink_osqp"].p99_us,
        },
        "pseudoinverse": {"name": pinv, "median_us": timings[pinv].median_us, "p99_us": timings[pinv].p99_us},
        "naive_max_deviation_rad_s": deviation,
        "scaling_us": scaling,
        "compare_wall_s": wall,
        "compare_ticks": total_ticks,
    }
    weighted = timings[driver].median_us
    ratios = {
        "weighted_vs_pseudoinverse": weighted / timings[pinv].median_us,
        "naive_vs_weighted": timings["naive_mink_osqp"].median_us / weighted,
        "scaling_32_vs_2": scaling["32"] / scaling["2"],
    }
    if hierarchical:
        result["hierarchical"] = hierarchical
        ratios["hierarchical_vs_weighted"] = timings[hierarchical].median_us / weighted
    result["ratios"] = ratios
    result["targets"] = {
        key: {
            "text": text,
            "limit": limit,
            "ratio": ratios[key],
            "met": ratios[key] <= limit if sense == "<=" else ratios[key] >= limit,
        }
        for key, (text, limit, sense) in TARGETS.items()
        if key in ratios
    }
    return result


def format_benchmark(result: dict[str, Any]) -> str:
    lines = [
        f"tick times over {result['ticks']} ticks of the comparison scenario, loop driven by "
        f"{result['driver']}, every controller timed on the same ticks:",
        "",
        f"{'controller':<20} {'type':<18} {'median_us':>10} {'p99_us':>10}",
    ]
    for name, row in result["controllers"].items():
        lines.append(f"{name:<20} {row['type']:<18} {row['median_us']:>10.1f} {row['p99_us']:>10.1f}")
    naive = result["naive_mink_osqp"]
    lines.append(f"{'naive_mink_osqp':<20} {'(reference)':<18} {naive['median_us']:>10.1f} {naive['p99_us']:>10.1f}")
    lines += [
        "",
        f"persistent vs naive joint velocities: max |difference| {result['naive_max_deviation_rad_s']:.2e} rad/s",
        "scaling (weighted QP, one distance task per obstacle), median tick: "
        + ", ".join(f"{k} obstacles {v:.1f} us" for k, v in result["scaling_us"].items()),
        f"comparison experiment wall time ({result['compare_ticks']} ticks per controller, metrics included): "
        f"{result['compare_wall_s']:.2f} s",
        "",
        "targets (ratios of medians from this run):",
    ]
    for target in result["targets"].values():
        verdict = "met" if target["met"] else "NOT MET"
        lines.append(f"  {target['text']}: {target['ratio']:.2f} (limit {target['limit']}) {verdict}")
    return "\n".join(lines)
