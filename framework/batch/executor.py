"""Run many independent tasks on local worker processes or Ray, behind one small interface.

An :class:`Executor` takes a picklable top-level function and an iterable of arguments and yields an
:class:`Outcome` for each, in completion order, so a caller can store results as they arrive. The batch runner
uses it for episodes; an offline optimiser can use it for candidate evaluations. There is no scheduler here:
:class:`ProcessExecutor` is :class:`concurrent.futures.ProcessPoolExecutor` (``spawn`` or ``forkserver``, never
``fork``: a PyBullet client must not be forked after it connects), :class:`RayExecutor` is Ray tasks. Both keep
at most ``2 × workers`` tasks in flight, so a stop (an error, Ctrl-C) leaves little work behind.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

__all__ = ["Executor", "Outcome", "ProcessExecutor", "RayExecutor", "make_executor", "default_workers", "BackendError"]

log = logging.getLogger(__name__)

T = TypeVar("T")


class BackendError(RuntimeError):
    """A backend that cannot start (Ray not installed, a cluster address that does not answer, ...)."""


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


class Executor(ABC):
    """Runs ``fn(item)`` for every item, concurrently; ``name`` is what a results row records as its backend."""

    name = "?"
    workers = 1

    def imap_unordered(self, fn: Callable[[T], Any], items: Iterable[T]) -> Iterator[Outcome[T]]:
        """Yield one :class:`Outcome` per item as each finishes, with at most ``2 × workers`` in flight. Closing
        the iterator early cancels the rest."""
        pending: dict[Any, T] = {}
        it = iter(items)
        window = 2 * self.workers
        try:
            while True:
                for item in it:
                    pending[self._submit(fn, item)] = item
                    if len(pending) >= window:
                        break
                if not pending:
                    return
                for handle in self._wait(list(pending)):
                    item = pending.pop(handle)
                    value, error = self._result(handle)
                    yield Outcome(item, value, error)
        finally:
            for handle in pending:
                self._cancel(handle)

    @abstractmethod
    def _submit(self, fn: Callable[[T], Any], item: T) -> Any:
        """Start ``fn(item)``; returns a handle."""

    @abstractmethod
    def _wait(self, handles: list[Any]) -> list[Any]:
        """Block until at least one of ``handles`` has finished; returns those that have."""

    @abstractmethod
    def _result(self, handle: Any) -> tuple[Any, str | None]:
        """(value, None) for a finished task, or (None, "Type: message") if it raised."""

    @abstractmethod
    def _cancel(self, handle: Any) -> None:
        """Cancel a task that has not finished."""

    def close(self) -> None:  # noqa: B027 - optional: an executor with nothing to release needs no override
        """Release the workers; safe to call twice."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class ProcessExecutor(Executor):
    """Local worker processes (:class:`~concurrent.futures.ProcessPoolExecutor`)."""

    name = "process"

    def __init__(self, workers: int | None = None, start_method: str = "spawn") -> None:
        if start_method not in ("spawn", "forkserver"):
            raise ValueError(
                f"start_method must be 'spawn' or 'forkserver' (PyBullet clients must not be forked), "
                f"got {start_method!r}"
            )
        self.workers = workers or default_workers()
        self._pool: ProcessPoolExecutor | None = ProcessPoolExecutor(
            self.workers, mp_context=multiprocessing.get_context(start_method)
        )

    def _submit(self, fn: Callable[[T], Any], item: T) -> Future:
        if self._pool is None:
            raise RuntimeError("the executor is closed")
        return self._pool.submit(fn, item)

    def _wait(self, handles: list[Any]) -> list[Any]:
        return list(wait(handles, return_when=FIRST_COMPLETED)[0])

    def _result(self, handle: Any) -> tuple[Any, str | None]:
        exc = handle.exception()
        return (None, f"{type(exc).__name__}: {exc}") if exc else (handle.result(), None)

    def _cancel(self, handle: Any) -> None:
        handle.cancel()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class RayExecutor(Executor):
    """Ray tasks on the cluster at ``address`` (``"auto"``, ``"ray://host:10001"``, ...) or a new local Ray.

    A local Ray gets ``workers`` CPUs (default: one per core); on a cluster, ``workers`` only bounds how many
    tasks are in flight (default: the cluster's CPUs). Ray is an optional extra: ``pip install 'immunav[ray]'``.
    """

    name = "ray"

    def __init__(self, workers: int | None = None, address: str | None = None) -> None:
        try:
            import ray
        except ImportError:
            raise BackendError("--backend ray needs Ray: pip install 'immunav[ray]'") from None
        self._ray = ray
        self._owns = not ray.is_initialized()
        if self._owns:
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
            if address:
                kwargs["address"] = address
            else:
                kwargs["num_cpus"] = workers or default_workers()
            try:
                ray.init(**kwargs)
            except Exception as exc:  # ConnectionError, RuntimeError, ...: all mean "no cluster here"
                raise BackendError(f"cannot start Ray{f' at {address!r}' if address else ''}: {exc}") from None
        self.workers = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        self._remote: dict[Callable, Any] = {}

    def _submit(self, fn: Callable[[T], Any], item: T) -> Any:
        remote = self._remote.get(fn)
        if remote is None:
            remote = self._remote[fn] = self._ray.remote(num_cpus=1, max_retries=0)(fn)
        return remote.remote(item)

    def _wait(self, handles: list[Any]) -> list[Any]:
        return list(self._ray.wait(handles, num_returns=1)[0])

    def _result(self, handle: Any) -> tuple[Any, str | None]:
        try:
            return self._ray.get(handle), None
        except Exception as exc:  # RayTaskError wraps the task's own exception
            cause = getattr(exc, "cause", None) or exc
            return None, f"{type(cause).__name__}: {cause}"

    def _cancel(self, handle: Any) -> None:
        self._ray.cancel(handle, force=True)

    def close(self) -> None:
        if self._owns and self._ray.is_initialized():
            self._ray.shutdown()
        self._owns = False


def make_executor(
    backend: str = "process", workers: int | None = None, *, ray_address: str | None = None, start_method: str = "spawn"
) -> Executor:
    """The executor for ``backend`` (``"process"`` or ``"ray"``)."""
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if backend == "process":
        return ProcessExecutor(workers, start_method)
    if backend == "ray":
        return RayExecutor(workers, ray_address)
    raise ValueError(f"unknown backend {backend!r}; choose process or ray")
