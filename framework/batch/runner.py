"""Run the missing jobs of a batch on an executor and store each result as it arrives (in this process)."""

from __future__ import annotations

import contextlib
import logging
import signal
import subprocess
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from ..plugins.config import ConfigError
from .executor import Executor
from .jobs import Job
from .sim_json import current_sim_dict
from .store import ResultStore
from .worker import run_job, scenario_time_limit

__all__ = [
    "run_batch",
    "run_jobs",
    "BatchReport",
    "git_commit",
    "replay",
    "progress_bar",
    "default_timeout",
    "REAL_TIME_FACTOR",
]

log = logging.getLogger(__name__)

REAL_TIME_FACTOR = 50.0  # simulated seconds per CPU second a run is expected to reach at least (measured: 100-150)
TIMEOUT_FACTOR = 10.0  # the default --episode-timeout is this times the expected wall time ...
MIN_TIMEOUT_S = 60.0  # ... and at least this
_HELD = tuple(s for s in (signal.SIGINT, getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None)) if s)


def default_timeout(config: dict[str, Any]) -> float:
    """A run's default limit in seconds of CPU time: 10 × its longest simulated time / 50, at least 60 s.

    The longest simulated time is ``budget_s`` if set, else cycles × the cycle's time limit (the scenario's
    when ``time_limit`` is unset).
    """
    sim = current_sim_dict(config["sim"]).get("protocol", {})
    if sim.get("budget_s") is not None:
        longest = float(sim["budget_s"])
    else:
        limit = sim.get("time_limit") or scenario_time_limit(config["scenario"], config["scenario_options"])
        longest = float(limit) * int(sim.get("cycles") or 1)
    return max(MIN_TIMEOUT_S, TIMEOUT_FACTOR * longest / REAL_TIME_FACTOR)


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Hold SIGINT, SIGTERM and SIGHUP while a result is committed: one arriving then is handled right after."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _HELD)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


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


def run_batch(
    jobs: list[Job],
    store: ResultStore,
    executor: Executor,
    *,
    progress: bool = True,
    episode_timeout: float | None = None,
) -> BatchReport:
    """Run the jobs ``store`` does not hold yet; each result is committed before the next is awaited.

    ``episode_timeout``: seconds of CPU time one run may use (None: :func:`default_timeout` of each; a run that
    is not computing is stopped after :data:`~.executor.WALL_FACTOR` times that of wall clock). A run that
    raises, whose worker dies or that overruns is recorded in the store's failures (``--summary-only`` lists
    it), reported in ``failed`` and not stored; the others go on. A :class:`~.store.StoreError` (disk full, ...)
    stops the batch and propagates: what was stored stays, and the same call later runs only what is missing.
    A signal arriving while a result is committed waits until the commit is done.
    """
    todo = store.missing(jobs)
    report = BatchReport(planned=len(jobs), already=len(jobs) - len(todo))
    if not todo:
        return report
    commit = git_commit()
    bar = _bar(len(todo), progress)
    items = [j.to_dict() for j in todo]
    by_id = {id(d): j for d, j in zip(items, todo)}
    limits: dict[str, float] = {}

    def limit(item: dict[str, Any]) -> float:
        if episode_timeout is not None:
            return episode_timeout
        key = by_id[id(item)].config_key if id(item) in by_id else Job(item["config"], item["seed"]).config_key
        if key not in limits:
            limits[key] = default_timeout(item["config"])
        return limits[key]

    outcomes = executor.imap_unordered(run_job, items, timeout=limit)
    try:
        for out in outcomes:
            job = by_id.get(id(out.item)) or Job(out.item["config"], out.item["seed"])
            report.ran += 1
            with _signals_held():
                if out.ok:
                    report.stored += store.add(job, out.value, backend=executor.name, git_commit=commit)
                else:
                    report.failed.append((job, out.error or "?"))
                    store.add_failure(job, out.error or "?", backend=executor.name, git_commit=commit)
            if not out.ok:
                log.info("%s seed %d failed: %s", "/".join(job.label), job.seed, out.error)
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


_CONFIG_FIELDS = {"arbiter": str, "arbiter_options": dict, "scenario": str, "scenario_options": dict, "sim": dict}


def _refuse_code_options(config: dict[str, Any]) -> None:
    """A stored row never names code to run: an arbiter option that imports code (``Arbiter.code_options``, e.g.
    ``policy-v0``'s ``policy=module:attr``) set in it is refused, before any plugin is made."""
    from ..plugins.registry import arbiters
    from .jobs import JobConfig

    registry = arbiters()
    for m in JobConfig.from_dict(config).members:
        try:
            cls = registry.get(m.id)
        except Exception:  # an unknown arbiter: the run itself reports it
            continue
        for opt in getattr(cls, "code_options", ()):
            if any(isinstance(o, dict) and o.get(opt) not in (None, "") for o in (m.options, m.defaults)):
                raise ConfigError(
                    f"it sets {m.id}'s option {opt!r}, which imports and runs code: a stored row is never "
                    f"trusted with that; run it from the command line instead"
                )


def replay(row: Any) -> dict[str, Any]:
    """Run a stored row's episode again in this process (a fresh PyBullet client) and return its metrics.

    A row whose ``config_json`` lacks a field or has one of the wrong type (edited by hand, written by another
    program) is a :class:`~immunav.framework.plugins.config.ConfigError`."""
    config = row.job.config
    bad = [k for k, kind in _CONFIG_FIELDS.items() if not isinstance(config.get(k), kind)]
    if bad:
        raise ConfigError(f"its configuration lacks or garbles {', '.join(bad)}")
    _refuse_code_options(config)
    return run_job(row.job.to_dict(), reuse=False)["metrics"]
