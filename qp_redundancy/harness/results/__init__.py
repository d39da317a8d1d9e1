"""Results on disk: files written atomically, tables, plots, the report."""

from .files import atomic_path, read_timeseries, timeseries_csv, write_atomic, write_folder, write_timeseries
from .report import render_report, write_report
from .run_folder import describe_results, write_results

__all__ = [
    "atomic_path",
    "describe_results",
    "read_timeseries",
    "render_report",
    "timeseries_csv",
    "write_timeseries",
    "write_atomic",
    "write_folder",
    "write_report",
    "write_results",
]
