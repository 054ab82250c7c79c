"""Run many independent tasks on local worker processes or Ray, behind one small interface, surviving the workers.

An :class:`Executor` takes a picklable top-level function and an iterable of arguments and yields an
:class:`Outcome` for each, in completion order, so a caller can store results as they arrive. The batch runner
uses it for episodes; an offline optimiser can use it for candidate evaluations. There is no scheduler here:
:class:`ProcessExecutor` is :class:`concurrent.futures.ProcessPoolExecutor` (``spawn`` or ``forkserver``, never
``fork``: a PyBullet client must not be forked after it connects), :class:`RayExecutor` is Ray tasks. Both keep
at most ``2 × workers`` tasks in flight, so a stop (an error, Ctrl-C) leaves little work behind.

What a task cannot take down (``docs/batch.md``):

- **A worker that dies** (``os._exit``, a segfault, the OOM killer) fails its own task only. A process pool
  breaks as a whole when one worker dies and fails every task in flight; the pool is rebuilt, the tasks that were
  queued go again, and the few that may have been running are each re-run *alone*: one that kills its worker
  alone is the culprit (``worker process died …``), the others succeed. Ray does this itself.
- **A task that overruns** its ``timeout``, in seconds of its worker's *CPU time*, is stopped inside its
  worker by ``SIGPROF`` (the worker lives on) and fails with ``timed out …``. CPU time, not wall-clock time: a
  task on a machine busy with other work gets less of a CPU and takes longer, but uses no more CPU, so load never
  fails an innocent task, while a task that computes for ever does reach its limit. A task that waits without
  computing (a deadlock, a read that never returns) is stopped by a wall-clock backstop of ``wall_factor`` (10)
  times the limit (``SIGALRM``). One stuck where Python signals cannot reach it (in C code) is stopped from the
  parent ``grace_s`` (10) seconds later by killing its worker: a local worker tells the parent when it starts
  each task, its process id and its CPU time then, and the parent reads the worker's CPU time from ``/proc``
  (Linux; elsewhere, and with Ray, whose tasks ``ray.cancel(force=True)`` stops, the wall-clock backstop only).
  The time a worker takes to spawn and import, or to get a CPU, never counts against a task.
- **The parent's death**: a local worker sets ``PR_SET_PDEATHSIG`` (Linux, through ``ctypes``) in its
  initializer, so the kernel kills it with SIGKILL the moment the parent dies, even if it is stuck in C code
  holding the GIL (where a watchdog thread could never run). Where ``prctl`` is missing, and with
  ``forkserver`` (whose workers are the fork server's children, and the fork server waits for them), a thread
  polling the parent every second does it instead. Ray's processes are the children of Ray's own daemons, out of reach of that; a small reaper
  process (:mod:`.reaper`) watches the parent and kills them. Workers ignore SIGINT: Ctrl-C is the parent's to
  handle, and a stopping parent kills its workers (:meth:`Executor.terminate`).

:class:`RayExecutor` lives in :mod:`.ray_executor` (imported from here on first use, so this module needs no
Ray and loads nothing of it).
"""

from __future__ import annotations

import contextlib
import functools
import logging
import multiprocessing
import os
import signal
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, TypeVar

from ..runner.limits import active_limits
from .executor_base import (
    WALL_FACTOR,
    BackendError,
    Executor,
    Outcome,
    TaskTimeout,
    _call,
    _died,
    _error_text,
    _worker_init,
    default_workers,
)
from .ray_executor import RayExecutor

__all__ = [
    "Executor",
    "InProcessExecutor",
    "Outcome",
    "ProcessExecutor",
    "make_executor",
    "default_workers",
    "BackendError",
    "TaskTimeout",
    "RayExecutor",
    "WALL_FACTOR",
]

log = logging.getLogger(__name__)

T = TypeVar("T")


class ProcessExecutor(Executor):
    """Local worker processes (:class:`~concurrent.futures.ProcessPoolExecutor`), rebuilt when one dies."""

    name = "process"
    reports_starts = True

    def __init__(self, workers: int | None = None, start_method: str = "spawn") -> None:
        if start_method not in ("spawn", "forkserver"):
            raise ValueError(
                f"start_method must be 'spawn' or 'forkserver' (PyBullet clients must not be forked), "
                f"got {start_method!r}"
            )
        self.workers = workers or default_workers()
        self._context = multiprocessing.get_context(start_method)
        self._pool: ProcessPoolExecutor | None = self._new_pool()
        self._seen: dict[int, Any] = {}  # pid -> Process, to tell how a lost worker ended

    def _new_pool(self) -> ProcessPoolExecutor:
        # A new start queue with each pool: a worker killed while writing to the old one may have left it locked.
        self._starts = self._context.SimpleQueue()
        return ProcessPoolExecutor(
            self.workers, mp_context=self._context, initializer=_worker_init, initargs=(os.getpid(), self._starts)
        )

    def _reported_starts(self) -> list[tuple[Any, ...]]:
        out = []
        with contextlib.suppress(Exception):
            while not self._starts.empty():
                out.append(self._starts.get())
        return out

    def _processes(self) -> dict[int, Any]:
        return dict(getattr(self._pool, "_processes", None) or {})

    def _submit(self, fn: Callable[[T], Any], item: T) -> Future:
        if self._pool is None:
            raise RuntimeError("the executor is closed")
        future = self._pool.submit(fn, item)
        self._seen.update(self._processes())
        return future

    def _wait(self, handles: list[Any], timeout: float) -> list[Any]:
        return list(wait(handles, timeout=timeout, return_when=FIRST_COMPLETED)[0])

    def _result(self, handle: Any) -> tuple[Any, str | None, bool]:
        exc = handle.exception()
        if isinstance(exc, BrokenProcessPool):
            return None, str(exc), True
        if exc is not None:
            return None, _error_text(exc), False
        return handle.result(), None, False

    def _recover(self) -> str:
        deadline = time.monotonic() + 5.0  # reap them, so their exit codes are known (slow on a loaded machine)
        for p in self._seen.values():
            with contextlib.suppress(Exception):
                p.join(timeout=max(0.1, deadline - time.monotonic()))
        dead = [p.exitcode for p in self._seen.values() if p.exitcode not in (None, -signal.SIGTERM)]
        while not dead and time.monotonic() < deadline:  # the pool's own thread may be reaping the same process:
            time.sleep(0.05)  # its exit code is set a moment after our join found it gone
            dead = [p.exitcode for p in self._seen.values() if p.exitcode not in (None, -signal.SIGTERM)]
        dead = dead or [p.exitcode for p in self._seen.values() if p.exitcode is not None]
        self._seen.clear()
        self._shutdown(kill=True)
        self._pool = self._new_pool()
        return _died(dead[0] if dead else None)

    def _stop(self, handle: Any, others: list[Any]) -> list[Any]:
        """A process pool cannot kill one task's worker alone: every worker goes, the pool is rebuilt and what
        else was in flight is handed back to go again."""
        self._shutdown(kill=True)
        self._seen.clear()
        self._pool = self._new_pool()
        return others

    def _cancel(self, handle: Any) -> None:
        handle.cancel()

    def _shutdown(self, kill: bool) -> None:
        pool, self._pool = self._pool, None
        if pool is None:
            return
        procs = list(dict(getattr(pool, "_processes", None) or {}).values())
        if kill:
            for p in procs:
                with contextlib.suppress(Exception):
                    p.kill()
        pool.shutdown(wait=not kill, cancel_futures=True)
        for p in procs:
            with contextlib.suppress(Exception):
                p.join(timeout=5.0)

    def close(self) -> None:
        self._shutdown(kill=False)

    def terminate(self) -> None:
        self._shutdown(kill=True)


class InProcessExecutor(Executor):
    """Runs each task at once, in this process, as it is submitted: no worker processes and no per-task timeout
    (the caller bounds the time). What :func:`make_executor` gives under
    :func:`~immunav.framework.runner.limits.work_limits` with ``in_process`` (tests, fuzzing); also a way to run
    a task under a debugger. ``ray_address`` is checked as :class:`RayExecutor` checks it, so a bad address is
    the same error."""

    name = "in-process"

    def __init__(self, workers: int | None = None, ray_address: str | None = None) -> None:
        if ray_address:
            from .ray_executor import check_reachable

            check_reachable(ray_address, timeout_s=1.0)
        self.workers = 1

    def _submit(self, fn: Callable[[T], Any], item: T) -> Future:
        if isinstance(fn, functools.partial) and fn.func is _call:  # the task itself, without _call's SIGALRM
            fn = fn.args[0]
        fut: Future = Future()
        try:
            fut.set_result(fn(item))
        except Exception as exc:
            fut.set_exception(exc)
        return fut

    def _wait(self, handles: list[Any], timeout: float) -> list[Any]:
        return handles

    def _result(self, handle: Any) -> tuple[Any, str | None, bool]:
        exc = handle.exception()
        return (None, _error_text(exc), False) if exc else (handle.result(), None, False)

    def _cancel(self, handle: Any) -> None:
        pass


def make_executor(
    backend: str = "process", workers: int | None = None, *, ray_address: str | None = None, start_method: str = "spawn"
) -> Executor:
    """The executor for ``backend`` (``"process"`` or ``"ray"``); an :class:`InProcessExecutor` under work
    limits that ask for one (:mod:`immunav.framework.runner.limits`)."""
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    limits = active_limits()
    if limits is not None and limits.in_process:
        if backend not in ("process", "ray"):
            raise ValueError(f"unknown backend {backend!r}; choose process or ray")
        return InProcessExecutor(workers, ray_address if backend == "ray" else None)
    if backend == "process":
        return ProcessExecutor(workers, start_method)
    if backend == "ray":
        from .ray_executor import RayExecutor

        return RayExecutor(workers, ray_address)
    raise ValueError(f"unknown backend {backend!r}; choose process or ray")
