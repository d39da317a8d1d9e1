"""The main comparison from Python: load the shipped experiment, shorten it, run it, print.

Run: python examples/compare_from_python.py
"""

from __future__ import annotations

from qp_redundancy.harness.config import load_experiment
from qp_redundancy.harness.results.tables import summary_table
from qp_redundancy.harness.runner import run_experiment

# The shipped comparison by name, with the same overrides `--set` would take on the command line.
experiment = load_experiment("compare", ["periods=1"])
result = run_experiment(experiment)
print(summary_table(result.metrics))
for name, metrics in result.metrics.items():
    print(f"{name}: task met: {metrics['task_met']}, largest error {metrics['ee_error_max_m'] * 1e3:.3f} mm")
