"""Running many independent jobs (sweep points, benchmark scenes) with a cache: a local
process pool or a Ray cluster, one implementation of caching and resuming for both."""

from .jobs import ENGINES, Job, JobOutcome, run_jobs

__all__ = ["ENGINES", "Job", "JobOutcome", "run_jobs"]
