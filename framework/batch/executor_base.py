"""The executors' common part: :class:`Executor` (the parent's loop: tasks in flight, starts reported by the
workers, timeouts, a broken pool), :class:`Outcome`, and what runs in a worker around each task (the CPU-time
and wall-clock limits, the start report). The promises are documented in :mod:`.executor`; the backends are
:class:`~.executor.ProcessExecutor`, :class:`~.executor.InProcessExecutor` and :class:`~.ray_executor.RayExecutor`.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import functools
import itertools
import logging
import os
import signal
import sys
import threading
import time
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

from ..errors import InputError

__all__ = [
    "BackendError",
    "Executor",
    "Outcome",
    "TaskTimeout",
    "WALL_FACTOR",
    "default_workers",
]

log = logging.getLogger(__name__)

T = TypeVar("T")
Timeout = float | Callable[[Any], float | None] | None

_POLL_S = 0.5  # how often the parent looks at the clock while it waits
_GRACE_S = 10.0  # after a task's timeout, how long its worker has to stop it before the parent kills the worker
WALL_FACTOR = 10.0  # a task that is not computing is stopped after this times its (CPU-time) limit of wall clock
_CLK_TCK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
_PR_SET_PDEATHSIG = 1


class BackendError(InputError, RuntimeError):
    """A backend that cannot start (Ray not installed, a cluster address that does not answer, ...)."""


class TaskTimeout(BaseException):
    """Raised inside a worker when its task overruns its limit (CPU time, or the wall-clock backstop) (a ``BaseException``, so a task's own
    ``except Exception`` cannot swallow it; it is re-raised every second until the task gives up)."""


@dataclass
class Outcome(Generic[T]):
    """One finished task: its argument, and its value or the exception it raised (as text, with its type)."""

    item: T
    value: Any = None
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


# ---------------------------------------------------------------------------------------------- in the worker
def _on_alarm(signum: int, frame: object) -> None:
    raise TaskTimeout(signum)


_STARTS: Any = None  # in a worker: the queue on which it tells the parent when each task starts


def _call(
    fn: Callable[[Any], Any], limit: float | None, item: Any, token: int | None = None, wall_factor: float = WALL_FACTOR
) -> Any:
    """Run ``fn(item)`` in a worker, stopped by ``SIGPROF`` after ``limit`` seconds of the worker's CPU time, or
    by ``SIGALRM`` after ``wall_factor × limit`` seconds of wall clock (then every second).

    First it tells the parent (``token``, the time now, its process id, its CPU time now) on the worker's start
    queue: the parent counts a task's limit from there, so the time a worker takes to spawn and import, or waits
    for a CPU, never counts."""
    if token is not None and _STARTS is not None:
        with contextlib.suppress(Exception):  # CLOCK_MONOTONIC: one clock for every process of the machine
            _STARTS.put((token, time.monotonic(), os.getpid(), _own_cpu_s()))
    if limit is None or threading.current_thread() is not threading.main_thread():
        return fn(item)
    previous = {sig: signal.signal(sig, _on_alarm) for sig in (signal.SIGPROF, signal.SIGALRM)}
    signal.setitimer(signal.ITIMER_PROF, limit, 1.0)
    signal.setitimer(signal.ITIMER_REAL, wall_factor * limit, 1.0)
    try:
        return fn(item)
    except TaskTimeout as exc:
        raise TaskTimeout(_timeout_text(limit, wall_factor, exc.args[:1] == (signal.SIGALRM,))) from None
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.setitimer(signal.ITIMER_REAL, 0)
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _timeout_text(limit: float, wall_factor: float, waiting: bool, killed: bool = False) -> str:
    end = ", and it did not stop: its worker was killed" if killed else ""
    if waiting:
        return (
            f"timed out: still running after {wall_factor * limit:g} s of wall-clock time ({wall_factor:g} times "
            f"the run's limit of {limit:g} s of CPU time, which it had not used: waiting, or starved of a CPU){end}"
        )
    return f"timed out: used {limit:g} s of CPU time (the run's limit){end}"


def _own_cpu_s() -> float:
    """This process's CPU time, user and system, as ``/proc/PID/stat`` counts it."""
    t = os.times()
    return t.user + t.system


def _cpu_s(pid: int) -> float | None:
    """Process ``pid``'s CPU time in seconds (user + system, from ``/proc``), or None where it cannot be read."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            fields = fh.read().decode("ascii", "replace").rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / _CLK_TCK  # utime, stime: fields 14 and 15 of stat(5)
    except (OSError, ValueError, IndexError):
        return None


def _die_with_parent(parent: int) -> None:
    """Make this worker end when the batch's process ``parent`` does.

    With ``spawn`` that process is our parent: ``PR_SET_PDEATHSIG`` (Linux) has the kernel SIGKILL us when it
    dies. With ``forkserver`` our parent is the fork server, which waits for its children before it exits, so a
    thread also polls ``parent`` every second (as it does wherever ``prctl`` is missing)."""
    ppid = os.getppid()
    armed = False
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
            armed = libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
        except (OSError, AttributeError):
            armed = False
    if not _alive(parent) or os.getppid() != ppid:  # the batch died before prctl took effect
        os._exit(1)
    if not armed or ppid != parent:

        def watch() -> None:
            while os.getppid() == ppid and _alive(parent):
                time.sleep(1.0)
            os._exit(1)

        threading.Thread(target=watch, name="immunav-parent-watch", daemon=True).start()


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs: a zombie (dead, not yet reaped by its own parent) does not."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            raw = fh.read().decode("ascii", "replace")
    except FileNotFoundError:
        return False
    except OSError:  # no /proc: ask the kernel
        try:
            os.kill(pid, 0)
        except (ProcessLookupError, PermissionError):
            return False
        return True
    return raw[raw.rfind(")") + 2 :][:1] not in ("Z", "X")


def _worker_init(parent: int, starts: Any = None) -> None:
    global _STARTS
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole group: the parent decides
    _STARTS = starts
    _die_with_parent(parent)


def _error_text(exc: BaseException) -> str:
    """``Type: message`` of a task's exception; a timeout says so plainly."""
    if isinstance(exc, TaskTimeout):
        return str(exc) or "timed out"
    return f"{type(exc).__name__}: {exc}"


def _died(exitcode: int | None) -> str:
    if exitcode is None:
        return "worker process died"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        return f"worker process died (killed by {name})"
    return f"worker process died (exit code {exitcode})"


# ---------------------------------------------------------------------------------------------- the parent's loop
@dataclass
class _Flight:
    item: Any
    limit: float | None
    alone: bool = False  # re-run alone after a broken pool: its worker's death is its own
    started: float | None = None
    token: int = 0  # what its worker reports its start with
    pid: int | None = None  # the worker running it, and that worker's CPU time when it started (as reported)
    cpu0: float | None = None


@dataclass
class _Queues:
    """The tasks not yet submitted: fresh ones, those lost with a broken pool (again), suspects (alone)."""

    fresh: Iterator[Any]
    again: deque[Any] = field(default_factory=deque)
    alone: deque[Any] = field(default_factory=deque)


class Executor(ABC):
    """Runs ``fn(item)`` for every item, concurrently; ``name`` is what a results row records as its backend."""

    name = "?"
    workers = 1
    grace_s = _GRACE_S  # after a task's timeout, how long it has to stop before its worker is killed
    wall_factor = WALL_FACTOR  # a task not computing is stopped after this times its limit of wall clock
    #: Whether the workers report when each task starts (:meth:`_reported_starts`); if not, the parent takes
    #: the oldest tasks in flight to be running since it first saw them so (an estimate).
    reports_starts = False

    def _reported_starts(self) -> list[tuple[Any, ...]]:
        """(token, start time, worker pid, worker CPU time) of the tasks that have started since last asked."""
        return []

    def imap_unordered(
        self, fn: Callable[[T], Any], items: Iterable[T], *, timeout: Timeout = None
    ) -> Iterator[Outcome[T]]:
        """Yield one :class:`Outcome` per item as each finishes, with at most ``2 × workers`` in flight.

        ``timeout``: seconds of CPU time a task may use (a number, or a function of the item; None: no limit);
        one that is not computing is stopped after :attr:`wall_factor` times that of wall clock.
        Closing the iterator early cancels the rest.
        """
        limit_of = timeout if callable(timeout) else (lambda _item: timeout)
        q = _Queues(iter(items))
        pending: dict[Any, _Flight] = {}
        try:
            while True:
                self._fill(fn, limit_of, q, pending)
                if not pending:
                    return
                done = self._wait(list(pending), _POLL_S)
                now = time.monotonic()
                self._note_starts(pending, now)
                lost: list[_Flight] = []
                for handle in done:
                    flight = pending.pop(handle)
                    value, error, broken = self._result(handle)
                    if broken:
                        lost.append(flight)
                    else:
                        yield Outcome(flight.item, value, error)
                if lost:
                    yield from self._requeue(lost, pending, q)
                    continue
                yield from self._overdue(now, pending, q)
        finally:
            for handle in pending:
                self._cancel(handle)

    def _note_starts(self, pending: dict, now: float) -> None:
        """When the tasks in flight started: as their workers reported it, or else estimated (FIFO)."""
        if self.reports_starts:
            by_token = {f.token: f for f in pending.values()}
            for token, t, *worker in self._reported_starts():
                flight = by_token.get(token)
                if flight is not None and flight.started is None:
                    flight.started = t
                    if len(worker) == 2:
                        flight.pid, flight.cpu0 = int(worker[0]), float(worker[1])
            return
        for flight in list(pending.values())[: self.workers]:  # FIFO: the oldest ones are running
            if flight.started is None:
                flight.started = now

    def _fill(self, fn: Callable[[T], Any], limit_of: Callable[[Any], Any], q: _Queues, pending: dict) -> None:
        """Submit up to ``2 × workers`` tasks: first those that may have broken a pool, one at a time and alone,
        then those lost with one, then fresh ones."""
        while len(pending) < 2 * self.workers:
            if q.alone:
                if pending:
                    break
                item, solo = q.alone.popleft(), True
            elif q.again:
                item, solo = q.again.popleft(), False
            else:
                item = next(q.fresh, _END)
                if item is _END:
                    break
                solo = False
            limit = limit_of(item)
            token = next(_TOKENS)
            call = functools.partial(
                _call, fn, limit, token=token if self.reports_starts else None, wall_factor=self.wall_factor
            )
            pending[self._submit(call, item)] = _Flight(item, limit, solo, token=token)
            if solo:
                break

    def _requeue(self, lost: list[_Flight], pending: dict, q: _Queues) -> list[Outcome]:
        """The pool broke: what was on it goes again (the suspects one at a time); a task that broke it alone
        fails with the cause."""
        lost += list(pending.values())  # the pool is gone: whatever was on it is lost too
        pending.clear()
        lost.sort(key=lambda f: f.started if f.started is not None else float("inf"))
        cause = self._recover()
        if len(lost) == 1 and lost[0].alone:
            return [Outcome(lost[0].item, None, cause)]
        suspects = lost[: self.workers + 1]  # those that can have been running, and one in transit
        log.warning("%s; re-running %d task(s) one at a time to find which", cause, len(suspects))
        q.alone.extend(f.item for f in suspects)
        q.again.extendleft(f.item for f in reversed(lost[self.workers + 1 :]))
        return []

    def _overdue(self, now: float, pending: dict, q: _Queues) -> list[Outcome]:
        """A task past its limit and its grace: its worker is killed, and the tasks lost with it go again."""
        for handle, flight in list(pending.items()):
            if flight.limit is None or flight.started is None:
                continue
            waiting = now - flight.started > self.wall_factor * flight.limit + self.grace_s
            used = _cpu_s(flight.pid) if flight.pid is not None and flight.cpu0 is not None else None
            computing = used is not None and used - flight.cpu0 > flight.limit + self.grace_s
            if not (waiting or computing):
                continue
            pending.pop(handle)
            others = self._stop(handle, list(pending))
            for h in reversed(others):  # lost with the killed worker: innocent, they go again
                q.again.appendleft(pending.pop(h).item)
            text = _timeout_text(flight.limit, self.wall_factor, waiting and not computing, killed=True)
            return [Outcome(flight.item, None, text)]
        return []

    @abstractmethod
    def _submit(self, fn: Callable[[T], Any], item: T) -> Any:
        """Start ``fn(item)``; returns a handle."""

    @abstractmethod
    def _wait(self, handles: list[Any], timeout: float) -> list[Any]:
        """Wait up to ``timeout`` seconds for some of ``handles`` to finish; returns those that have."""

    @abstractmethod
    def _result(self, handle: Any) -> tuple[Any, str | None, bool]:
        """(value, None, False) for a finished task, (None, "Type: message", False) if it raised, or
        (None, why, True) if its worker (and with it every task in flight) was lost."""

    def _recover(self) -> str:
        """After a lost worker: make the backend usable again; returns what happened, for the culprit's record."""
        return "worker lost"

    def _stop(self, handle: Any, others: list[Any]) -> list[Any]:
        """Stop a task that overran its limit by force; returns those of ``others`` that were lost with it."""
        self._cancel(handle)
        return []

    @abstractmethod
    def _cancel(self, handle: Any) -> None:
        """Cancel a task that has not finished."""

    def close(self) -> None:  # noqa: B027 - optional: an executor with nothing to release needs no override
        """Release the workers once their tasks are done; safe to call twice."""

    def terminate(self) -> None:
        """Stop the workers now, abandoning what runs (after an error or a signal); safe to call twice."""
        self.close()

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.terminate()


_END = object()
_TOKENS = itertools.count(1)
