"""Batch experiments: arbiters × scenarios × seeds on worker processes or Ray, a crash-safe SQLite store,
statistics and plots (``immunav bench``; see docs/batch.md)."""

from __future__ import annotations

from .executor import (
    BackendError,
    Executor,
    InProcessExecutor,
    Outcome,
    ProcessExecutor,
    default_workers,
    make_executor,
)
from .jobs import Job, JobConfig, Member, parse_spec
from .planning import plan_jobs
from .ray_executor import RayExecutor
from .runner import BatchReport, git_commit, progress_bar, replay, run_batch, run_jobs
from .sim_cache import cached_simulation
from .sim_json import sim_config_from_dict, sim_config_to_dict
from .store import ResultStore, StoredRow, StoreError
from .summary import GroupSummary, PairTest, format_pairs, format_table, pairwise, summarise, wilson_interval, write_csv
from .worker import package_versions, run_job

__all__ = [
    "BackendError",
    "BatchReport",
    "Executor",
    "GroupSummary",
    "InProcessExecutor",
    "Job",
    "JobConfig",
    "Member",
    "Outcome",
    "PairTest",
    "ProcessExecutor",
    "RayExecutor",
    "ResultStore",
    "StoreError",
    "StoredRow",
    "cached_simulation",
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
