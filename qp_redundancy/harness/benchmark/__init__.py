"""Randomised benchmark suites: scenes drawn over config keys, screened, run on an engine
with a cache, a controller-free feasibility ceiling per scene, and their statistics."""

from .definition import BenchmarkScene, FeasibilitySettings, Suite, load_suite
from .execute import BenchmarkOutcome, run_benchmark, run_scene
from .feasibility import CeilingResult, clearance, clearance_ceiling
from .output import write_benchmark_results
from .summary import feasible_split, scene_rows, summarise, wilson_interval

__all__ = [
    "BenchmarkOutcome",
    "BenchmarkScene",
    "CeilingResult",
    "FeasibilitySettings",
    "Suite",
    "clearance",
    "clearance_ceiling",
    "feasible_split",
    "load_suite",
    "run_benchmark",
    "run_scene",
    "scene_rows",
    "summarise",
    "wilson_interval",
    "write_benchmark_results",
]
