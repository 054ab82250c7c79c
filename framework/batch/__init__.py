"""Batch experiments: arbiters × scenarios × seeds on worker processes or Ray, a crash-safe SQLite store,
statistics and plots (``immunav bench``; see docs/batch.md)."""

from __future__ import annotations

from .executor import BackendError, Executor, Outcome, ProcessExecutor, RayExecutor, default_workers, make_executor
from .jobs import Job, package_versions, parse_spec, plan_jobs, run_job, sim_config_from_dict, sim_config_to_dict
from .runner import BatchReport, git_commit, progress_bar, replay, run_batch, run_jobs
from .store import ResultStore, StoredRow, StoreError
from .summary import GroupSummary, PairTest, format_pairs, format_table, pairwise, summarise, wilson_interval, write_csv

__all__ = [
    "BackendError",
    "BatchReport",
    "Executor",
    "GroupSummary",
    "Job",
    "Outcome",
    "PairTest",
    "ProcessExecutor",
    "RayExecutor",
    "ResultStore",
    "StoreError",
    "StoredRow",
    "default_workers",
    "format_pairs",
    "format_table",
    "git_commit",
    "make_executor",
    "package_versions",
    "pairwise",
    "parse_spec",
    "plan_jobs",
    "progress_bar",
    "replay",
    "run_batch",
    "run_job",
    "run_jobs",
    "sim_config_from_dict",
    "sim_config_to_dict",
    "summarise",
    "wilson_interval",
    "write_csv",
]
