"""Run the missing jobs of a batch on an executor and store each result as it arrives (in this process)."""

from __future__ import annotations

import logging
import subprocess
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from .executor import Executor
from .jobs import Job, run_job
from .store import ResultStore

__all__ = ["run_batch", "run_jobs", "BatchReport", "git_commit", "replay", "progress_bar"]

log = logging.getLogger(__name__)


@cache
def git_commit() -> str | None:
    """The commit of the source tree immunav runs from (``+dirty`` when it has uncommitted changes), if any."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5)
        if head.returncode != 0:
            return None
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", "."],
            cwd=here.parent.parent,
            capture_output=True,
            text=True,
            timeout=10,
        )
        return head.stdout.strip() + ("+dirty" if dirty.returncode == 0 and dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


@dataclass
class BatchReport:
    planned: int
    already: int  # stored before this run
    ran: int = 0
    stored: int = 0
    failed: list[tuple[Job, str]] = field(default_factory=list)


def run_batch(jobs: list[Job], store: ResultStore, executor: Executor, *, progress: bool = True) -> BatchReport:
    """Run the jobs ``store`` does not hold yet; each result is committed before the next is awaited.

    A :class:`~.store.StoreError` (disk full, ...) stops the batch and propagates: what was stored stays, and the
    same call later runs only what is missing. An episode that raises is reported in ``failed`` and not stored.
    """
    todo = store.missing(jobs)
    report = BatchReport(planned=len(jobs), already=len(jobs) - len(todo))
    if not todo:
        return report
    commit = git_commit()
    bar = _bar(len(todo), progress)
    items = [j.to_dict() for j in todo]
    by_id = {id(d): j for d, j in zip(items, todo)}
    outcomes = executor.imap_unordered(run_job, items)
    try:
        for out in outcomes:
            job = by_id.get(id(out.item)) or Job(out.item["config"], out.item["seed"])
            report.ran += 1
            if out.ok:
                report.stored += store.add(job, out.value, backend=executor.name, git_commit=commit)
            else:
                report.failed.append((job, out.error or "?"))
                log.error("%s seed %d failed: %s", "/".join(job.label), job.seed, out.error)
            if bar is not None:
                bar.update(1)
    finally:
        close = getattr(outcomes, "close", None)  # a generator: closing it cancels what is still in flight
        if close is not None:
            close()
        if bar is not None:
            bar.close()
    return report


def run_jobs(
    jobs: list[Job],
    db: str | Path | None = None,
    workers: int | None = None,
    *,
    progress: bool = False,
    backend: str = "process",
) -> list[Any]:
    """Run whatever of ``jobs`` the store ``db`` lacks (a temporary file when None) and return exactly their
    stored rows, in the jobs' order: the one-call form the benchmark scripts use.

    An episode that raised stops it with a ``RuntimeError`` naming the first failure (after the others ran).
    """
    import tempfile

    from .executor import make_executor

    with tempfile.TemporaryDirectory() as tmp, ResultStore(Path(db) if db else Path(tmp) / "runs.sqlite") as store:
        if store.missing(jobs):
            with make_executor(backend, workers) as ex:
                report = run_batch(jobs, store, ex, progress=progress)
            if report.failed:
                job, err = report.failed[0]
                raise RuntimeError(
                    f"{len(report.failed)} run(s) failed; first: {'/'.join(job.label)} seed {job.seed}: {err}"
                )
        by_key = {(r.job.config_key, r.seed): r for r in store.rows({j.config_key for j in jobs})}
    return [by_key[(j.config_key, j.seed)] for j in jobs]


def progress_bar(total: int, desc: str, *, enabled: bool = True, unit: str = "it") -> Any:
    """A tqdm bar on stderr that shows only on a terminal (tqdm's ``disable=None``) and never when not
    ``enabled`` (``--json``, ``--no-progress``): what ``immunav run``, ``immunav bench`` and the benchmarks show."""
    import sys

    from tqdm import tqdm

    return tqdm(
        total=total,
        desc=desc,
        unit=unit,
        file=sys.stderr,
        dynamic_ncols=True,
        smoothing=0.1,
        leave=False,
        disable=None if enabled else True,
    )


def _bar(total: int, enabled: bool) -> Any:
    return progress_bar(total, "bench", enabled=enabled, unit="run") if enabled else None


def replay(row: Any) -> dict[str, Any]:
    """Run a stored row's episode again in this process (a fresh PyBullet client) and return its metrics."""
    return run_job(row.job.to_dict(), reuse=False)["metrics"]
