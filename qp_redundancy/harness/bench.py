"""Benchmark: QP controller tick times (OSQP and the exact DAQP backend) against the
pseudoinverse law and the naive mink paths (``mink.solve_ik`` with OSQP and with DAQP), measured
in one process on the same ticks; obstacle scaling; every backend's distance from the exact
solution; the experiment's wall time and the long-horizon run's peak memory.

Machines are shared and noisy, so every figure that is compared is measured interleaved with
the figures it is compared with (same ticks, rotating order) and only ratios are judged.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import resource
import subprocess
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mink
import numpy as np

from ..control.controllers import Controller, WeightedQpController, WeightedQpParams
from ..control.controllers.qp_stack import QpParams, obstacle_task_names
from ..control.qp.osqp_ import DEFAULT_SETTINGS
from ..control.qp.quadprog_ import installed as quadprog_installed
from ..control.scene import Scene
from ..control.state import Reference, State
from ..control.tasks import ObstacleDistanceSpec
from ..errors import ConfigError
from .config import Experiment, load_experiment
from .config.obstacles import ObstacleConfig
from .exactness import exactness
from .runner import build_scene, build_trajectory, run_experiment
from .tick_components import tick_components

# The naive path solves with the same OSQP settings, from a cold start every tick.
NAIVE_SETTINGS = {k: v for k, v in DEFAULT_SETTINGS.items() if k != "warm_starting"}


def naive_settings(params: WeightedQpParams) -> dict[str, Any]:
    """The OSQP settings of the persistent backend, for a cold solve."""
    return {**NAIVE_SETTINGS, **{k: v for k, v in params.solver_settings.items() if k != "warm_starting"}}


SCALING_COUNTS = (2, 8, 32, 128)
EXACT_SOLVER = "daqp_exact"
TARGETS = {
    "weighted_vs_pseudoinverse": ("weighted QP (OSQP) tick <= 1.3 x the pseudoinverse law's", 1.3, "<="),
    "weighted_exact_vs_pseudoinverse": ("weighted QP (exact DAQP) <= 1.1 x the pseudoinverse law's", 1.1, "<="),
    "hierarchical_vs_pseudoinverse": ("hierarchical QP (3 levels) <= 2.5 x the pseudoinverse law's", 2.5, "<="),
    "naive_vs_weighted": ("naive mink.solve_ik with OSQP >= 10 x the weighted QP tick", 10.0, ">="),
    "mink_daqp_vs_weighted": ("mink.solve_ik with DAQP >= 1.5 x the weighted QP tick", 1.5, ">="),
    "scaling_128_vs_2": ("128 obstacles <= 2 x the tick with 2", 2.0, "<="),
    "exactness_osqp_rad_s": ("OSQP within 1e-6 rad/s of the exact solution (nominal and binding)", 1e-6, "<="),
    "exactness_exact_rad_s": ("exact backend within 1e-9 rad/s of the exact solution", 1e-9, "<="),
    "long_horizon_peak_rss_mb": ("long_horizon.yaml peak resident memory <= 200 MB", 200.0, "<="),
    "safe_vs_pseudoinverse": ("safe_qp tick <= 3 x the pseudoinverse law's", 3.0, "<="),
    "preview_mean_vs_pseudoinverse": (
        "preview_qp mean tick (its replanning every few ticks included) <= 10 x the pseudoinverse law's mean",
        10.0,
        "<=",
    ),
}


class NaiveMinkWeightedQp(WeightedQpController):
    """The weighted QP through ``mink.solve_ik(..., solver="osqp")``: the same tasks, limits
    and damping, but the dense problem is rebuilt, converted to sparse and set up in a new
    OSQP workspace on every tick."""

    mink_solver = "osqp"

    def solver_settings(self) -> dict[str, Any]:
        return naive_settings(self.params)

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
                    solver=self.mink_solver,
                    damping=self.params.damping,
                    limits=limits,
                    **self.solver_settings(),
                )
        except mink.NoSolutionFound as exc:
            self._report(state, "solver_failure", f"naive mink path: {exc}; zero velocity")
            return np.zeros(len(state.q))


class MinkDaqpWeightedQp(NaiveMinkWeightedQp):
    """The weighted QP through ``mink.solve_ik(..., solver="daqp")`` (qpsolvers' DAQP at its
    default settings, set up anew every tick)."""

    mink_solver = "daqp"

    def solver_settings(self) -> dict[str, Any]:
        return {}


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

    @property
    def mean_us(self) -> float:
        """The mean: what a controller that does more on some ticks costs per tick."""
        return float(np.mean(self.samples_us))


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


def with_extra_cylinders(experiment: Experiment, positions: list[list[float]]) -> Experiment:
    """The experiment with vertical cylinders ``bench_extra_<k>`` (radius 5 cm, half-height
    40 cm) added at ``positions``, beside its own robot and obstacles."""
    extra = {
        f"bench_extra_{k}": ObstacleConfig(shape="cylinder", pos=list(pos), radius=0.05, half_height=0.4)
        for k, pos in enumerate(positions)
    }
    return dataclasses.replace(experiment, obstacles={**experiment.obstacles, **extra})


def extra_cylinder_positions(count: int) -> list[list[float]]:
    """``count`` cylinder centres on a circle of radius 1.5 m behind the arm (x < 0)."""
    angles: list[float] = list(np.linspace(0.6 * math.pi, 1.4 * math.pi, count)) if count else []
    return [[1.5 * math.cos(a), 1.5 * math.sin(a), 0.4] for a in angles]


# The worst case: the distance task's reach covers the whole workspace, so that every
# arm-obstacle pair is measured exactly and is a row of the QP on every tick.
ALL_NEAR_REACH_M = 3.0
ALL_NEAR_COUNTS = (2, 32, 128)


def scaling_run(
    experiment: Experiment,
    params: WeightedQpParams,
    ticks: int,
    counts: tuple[int, ...] = SCALING_COUNTS,
    reach_m: float | None = None,
) -> dict[str, float]:
    """Median weighted-QP tick with ``counts`` obstacles (the experiment's own and added
    cylinders; a count below the experiment's own is measured at its own), one soft distance
    task (``obstacle: '*'``) covering them all in place of the per-obstacle ones, the loops
    interleaved tick by tick; ``reach_m`` replaces the task's activation distance (the
    worst case: :data:`ALL_NEAR_REACH_M`, every pair near)."""
    runs: list[tuple[str, Controller[Any], np.ndarray, list[float]]] = []
    distance_specs = [spec for spec in params.tasks.values() if isinstance(spec, ObstacleDistanceSpec)]
    template = distance_specs[0] if distance_specs else ObstacleDistanceSpec(obstacle="*")
    scaled = copy.deepcopy(params)
    for name in [n for n, spec in scaled.tasks.items() if isinstance(spec, ObstacleDistanceSpec)]:
        del scaled.tasks[name]
    fields = {**vars(template), "obstacle": "*"}
    if reach_m is not None:
        fields["activation_distance"] = reach_m
    scaled.tasks["avoid_all"] = ObstacleDistanceSpec(**fields)
    base = len(build_scene(experiment).obstacle_ids)
    for count in sorted({max(count, base) for count in counts}):
        scene = build_scene(with_extra_cylinders(experiment, extra_cylinder_positions(count - base)))
        own = copy.deepcopy(scaled)
        own.removed_tasks = {*own.removed_tasks, *obstacle_task_names(scene)}  # no per-obstacle defaults
        controller = WeightedQpController(experiment.dt, own)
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


def exact_variant(experiment: Experiment, name: str) -> Controller[Any]:
    """Controller ``name`` with the exact backend instead of its own solver."""
    params = copy.deepcopy(experiment.controllers[name].params)
    params.solver, params.solver_settings = EXACT_SOLVER, {}
    return experiment.controllers[name].cls(experiment.dt, params)


def long_horizon_peak_rss_mb() -> float:
    """Peak resident memory (MB) of ``qp-redundancy run long_horizon`` in a child process."""
    import tempfile

    with tempfile.TemporaryDirectory() as out:
        command = "import sys; from qp_redundancy.cli import main; sys.exit(main(sys.argv[1:]))"
        subprocess.run(
            [sys.executable, "-c", command, "run", "long_horizon", "--quiet", "--out", out],
            check=True,
            stdout=subprocess.DEVNULL,
        )
    return resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0  # kB on Linux


def run_benchmark(
    config: str | Path = "experiments/compare.yaml",
    ticks: int | None = None,
    memory: bool = True,
    components: bool = False,
) -> dict[str, Any]:
    """Every figure of the benchmark, as a JSON-ready mapping (``memory``: also run the long
    horizon for its peak memory, a few minutes; ``components``: also the stages of one
    weighted and one hierarchical tick, :mod:`.tick_components`)."""
    experiment = load_experiment(config)
    driver = _driver_name(experiment)
    pinv = next((n for n, s in experiment.controllers.items() if s.type == "pseudoinverse"), None)
    if pinv is None:  # every target is a ratio to its tick
        raise ConfigError(
            experiment.source, "controllers", "the benchmark needs a pseudoinverse controller to compare against"
        )
    total_ticks = int(round(build_trajectory(experiment).duration / experiment.dt)) + 1
    ticks = total_ticks if ticks is None else min(ticks, total_ticks)
    controllers: dict[str, tuple[Controller, Scene]] = {}
    for name, spec in experiment.controllers.items():
        controllers[name] = (spec.build(experiment.dt), build_scene(experiment))
    qp_names = [n for n, s in experiment.controllers.items() if isinstance(s.params, QpParams)]
    for name in qp_names:
        controllers[f"{name}_{EXACT_SOLVER}"] = (exact_variant(experiment, name), build_scene(experiment))
    driver_params = experiment.controllers[driver].params
    controllers["naive_mink_osqp"] = (NaiveMinkWeightedQp(experiment.dt, driver_params), build_scene(experiment))
    controllers["mink_daqp"] = (MinkDaqpWeightedQp(experiment.dt, driver_params), build_scene(experiment))
    timings, deviation = interleaved_run(controllers, driver, experiment, ticks)
    solvers = {name: getattr(c.params, "solver", "") for name, (c, _) in controllers.items()}

    hierarchical = next(
        (n for n, s in experiment.controllers.items() if s.type == "hierarchical_qp" and len(s.params.levels) == 3),
        None,
    )
    scaling = scaling_run(experiment, driver_params, min(ticks, 600))
    all_near = scaling_run(experiment, driver_params, min(ticks, 300), ALL_NEAR_COUNTS, ALL_NEAR_REACH_M)
    # The exact reference is quadprog, a test extra: without it there are no exactness figures.
    exact, reference_failures = (
        exactness(
            experiment,
            {"osqp": "osqp", "exact": EXACT_SOLVER},
            ticks,
            [driver, *([hierarchical] if hierarchical else [])],
        )
        if quadprog_installed()
        else (None, None)
    )
    start = time.perf_counter()
    run_experiment(experiment)
    wall = time.perf_counter() - start

    result: dict[str, Any] = {
        "experiment": experiment.name,
        "ticks": ticks,
        "driver": driver,
        "controllers": {
            name: {
                "type": controller.type_name,
                "solver": solvers[name] or "none",
                "median_us": timings[name].median_us,
                "p99_us": timings[name].p99_us,
                "mean_us": timings[name].mean_us,
            }
            for name, (controller, _) in controllers.items()
            if name not in ("naive_mink_osqp", "mink_daqp")
        },
        "naive_mink_osqp": {
            "median_us": timings["naive_mink_osqp"].median_us,
            "p99_us": timings["naive_mink_osqp"].p99_us,
        },
        "pseudoinverse": {"name": pinv, "median_us": timings[pinv].median_us, "p99_us": timings[pinv].p99_us},
        "mink_daqp": {"median_us": timings["mink_daqp"].median_us, "p99_us": timings["mink_daqp"].p99_us},
        "naive_max_deviation_rad_s": deviation,
        "scaling_us": scaling,
        "all_near_us": all_near,
        "compare_wall_s": wall,
        "compare_ticks": total_ticks,
        "exactness_rad_s": exact,
        "exactness_reference_failures": reference_failures,
        "long_horizon_peak_rss_mb": long_horizon_peak_rss_mb() if memory else None,
        "components_us": (
            {
                name: tick_components(experiment, name, ticks)
                for name in [driver, *([hierarchical] if hierarchical else [])]
            }
            if components
            else None
        ),
    }
    weighted = timings[driver].median_us
    # 2 obstacles, or the experiment's own if it has more (then also the largest count)
    fewest, most = scaling[min(scaling, key=int)], scaling[max(scaling, key=int)]
    ratios = {
        "weighted_vs_pseudoinverse": weighted / timings[pinv].median_us,
        "naive_vs_weighted": timings["naive_mink_osqp"].median_us / weighted,
        "scaling_32_vs_2": scaling.get("32", most) / fewest,
        "weighted_exact_vs_pseudoinverse": timings[f"{driver}_{EXACT_SOLVER}"].median_us / timings[pinv].median_us,
        "mink_daqp_vs_weighted": timings["mink_daqp"].median_us / weighted,
        "scaling_128_vs_2": scaling.get("128", most) / fewest,
    }
    for key, kind, statistic in (
        ("safe_vs_pseudoinverse", "safe_qp", "median_us"),
        ("preview_mean_vs_pseudoinverse", "preview_qp", "mean_us"),
    ):
        match = next((n for n, s in experiment.controllers.items() if s.type == kind), None)
        if match is not None:
            ratios[key] = getattr(timings[match], statistic) / getattr(timings[pinv], statistic)
    if hierarchical:
        result["hierarchical"] = hierarchical
        ratios["hierarchical_vs_weighted"] = timings[hierarchical].median_us / weighted
        ratios["hierarchical_vs_pseudoinverse"] = timings[hierarchical].median_us / timings[pinv].median_us
    result["ratios"] = ratios
    figures = dict(ratios)
    if exact is not None:
        figures["exactness_osqp_rad_s"] = max(exact["osqp"].values())
        figures["exactness_exact_rad_s"] = max(exact["exact"].values())
    if result["long_horizon_peak_rss_mb"] is not None:
        figures["long_horizon_peak_rss_mb"] = result["long_horizon_peak_rss_mb"]
    result["targets"] = {
        key: {
            "text": text,
            "limit": limit,
            "ratio": figures[key],
            "met": figures[key] <= limit if sense == "<=" else figures[key] >= limit,
        }
        for key, (text, limit, sense) in TARGETS.items()
        if key in figures
    }
    return result
