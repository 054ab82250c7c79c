"""The Ray backend of :mod:`.executor`: :class:`RayExecutor`, Ray tasks on a cluster or a new local Ray.

Ray is an optional extra (``pip install 'immunav[ray]'``), imported when an executor is made. What the
executors promise (a dead worker fails its own task only, timeouts, the parent's death) is in
:mod:`.executor`; Ray re-runs nothing itself here (``max_retries=0``), cancels an overrunning task with
``ray.cancel(force=True)``, and a local Ray started here is watched by a reaper (:mod:`.reaper`).
"""

from __future__ import annotations

import contextlib
import functools
import signal
import socket
import threading
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

from .executor_base import BackendError, Executor, _error_text, default_workers

__all__ = ["RayExecutor", "check_reachable"]

T = TypeVar("T")


def _python_handlers() -> dict[int, Any]:
    if threading.current_thread() is not threading.main_thread():
        return {}
    sigs = [signal.SIGINT, signal.SIGTERM] + ([signal.SIGHUP] if hasattr(signal, "SIGHUP") else [])
    return {s: signal.getsignal(s) for s in sigs}


def _restore_handlers(handlers: dict[int, Any]) -> None:
    for sig, handler in handlers.items():
        if handler is not None:
            with contextlib.suppress(ValueError, OSError, TypeError):
                signal.signal(sig, handler)


@contextlib.contextmanager
def _signal_out_of_cython() -> Iterator[None]:
    """A signal handler that raises (Ctrl-C, SIGTERM) while Ray's Cython code waits comes out as a
    ``SystemError`` "returned a result with an exception set"; give the caller the signal's exception."""
    try:
        yield
    except SystemError as exc:
        cause = exc.__cause__ or exc.__context__
        if isinstance(cause, BaseException) and not isinstance(cause, Exception):
            raise cause from None
        raise


def _as_function(fn: Callable[[Any], Any]) -> Callable[[Any], Any]:
    """A plain function calling ``fn`` (Ray's decorator takes functions, not ``functools.partial`` objects)."""

    def task(item: Any) -> Any:
        return fn(item)

    task.__name__ = task.__qualname__ = getattr(getattr(fn, "args", (fn,))[0], "__name__", "task")
    return task


def check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """Refuse, in a few seconds, a Ray address nothing listens at (Ray itself would retry without end)."""
    if address in ("auto", "local"):
        return
    hostport = address.removeprefix("ray://").rstrip("/")
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit() or not host:
        raise BackendError(f"Ray address {address!r} must be 'auto', 'host:port' or 'ray://host:port'")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s):
            pass
    except (OSError, ValueError, OverflowError) as exc:
        raise BackendError(
            f"cannot reach Ray at {address!r}: {getattr(exc, 'strerror', None) or exc or 'no answer'}"
        ) from None


class RayExecutor(Executor):
    """Ray tasks on the cluster at ``address`` (``"auto"``, ``"ray://host:10001"``, ...) or a new local Ray.

    A local Ray gets ``workers`` CPUs (default: one per core); on a cluster, ``workers`` only bounds how many
    tasks are in flight (default: the cluster's CPUs). Ray is an optional extra: ``pip install 'immunav[ray]'``.
    A local Ray started here is watched by a reaper (:mod:`.reaper`), so it does not outlive a killed parent.
    """

    name = "ray"

    def __init__(self, workers: int | None = None, address: str | None = None) -> None:
        try:
            import ray
        except ImportError:
            raise BackendError("--backend ray needs Ray: pip install 'immunav[ray]'") from None
        self._ray = ray
        self._owns = not ray.is_initialized()
        self._reaper: Any = None
        if self._owns:
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
            if address:
                check_reachable(address)
                kwargs["address"] = address
            else:
                kwargs["num_cpus"] = workers or default_workers()
                from .reaper import Reaper

                self._reaper = Reaper.start()
            handlers = _python_handlers()
            try:
                ray.init(**kwargs)
            except Exception as exc:  # ConnectionError, RuntimeError, ...: all mean "no cluster here"
                self._stop_reaper(kill=True)
                raise BackendError(f"cannot start Ray{f' at {address!r}' if address else ''}: {exc}") from None
            finally:
                _restore_handlers(handlers)  # Ray's C++ core installs its own SIGTERM handler in this process
        self.workers = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        self._remote: dict[tuple, Any] = {}

    def _submit(self, fn: Callable[[T], Any], item: T) -> Any:
        key = fn.args if isinstance(fn, functools.partial) else (fn,)
        remote = self._remote.get(key)
        if remote is None:
            task = _as_function(fn)
            remote = self._remote[key] = self._ray.remote(num_cpus=1, max_retries=0)(task)
        return remote.remote(item)

    def _wait(self, handles: list[Any], timeout: float) -> list[Any]:
        with _signal_out_of_cython():
            return list(self._ray.wait(handles, num_returns=1, timeout=timeout)[0])

    def _result(self, handle: Any) -> tuple[Any, str | None, bool]:
        try:
            with _signal_out_of_cython():
                return self._ray.get(handle), None, False
        except Exception as exc:  # RayTaskError wraps the task's own exception; WorkerCrashedError, ...
            return None, _error_text(getattr(exc, "cause", None) or exc), False

    def _cancel(self, handle: Any) -> None:
        with contextlib.suppress(Exception):
            self._ray.cancel(handle, force=True)

    def _stop_reaper(self, kill: bool) -> None:
        if self._reaper is not None:
            self._reaper.stop(kill=kill)
            self._reaper = None

    def close(self) -> None:
        if self._owns and self._ray.is_initialized():
            self._ray.shutdown()
        self._owns = False
        self._stop_reaper(kill=True)  # whatever of this Ray is left after its shutdown

    def terminate(self) -> None:
        self.close()
