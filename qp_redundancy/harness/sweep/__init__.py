"""Parameter sweeps: definition, parallel execution with a cache, results."""

from .definition import Point, Study, Sweep, config_hash, load_sweep
from .execute import SweepOutcome, run_sweep
from .output import sweep_rows, write_sweep_results

__all__ = [
    "Point",
    "Study",
    "Sweep",
    "SweepOutcome",
    "config_hash",
    "load_sweep",
    "run_sweep",
    "sweep_rows",
    "write_sweep_results",
]
