"""How a command ends: exit codes, signals, and a plugin's own exception told apart from immunav's.

| exit | meaning |
|---|---|
| 0 | done |
| 1 | a plugin's own exception (one line naming the plugin; ``--debug`` shows the traceback), a :class:`~immunav.framework.errors.PluginFailure`, some runs of a batch failed (each listed as ``FAILED …``), or a replay that differs |
| 2 | any other :class:`~immunav.framework.errors.ImmunavError`: bad input (an option, a value, a name: ``InputError``), a file or record that cannot be read or written (``DataError``); one line saying what is allowed |
| 70 | an error inside immunav itself (a bug: ``--debug`` shows the traceback to report) |
| 128 + N | stopped by signal N: 130 SIGINT (Ctrl-C), 143 SIGTERM, 129 SIGHUP; what was finished is kept |

Which error class exits with which code is the one table :data:`~immunav.framework.errors.EXIT_CODES`; ``main``
catches :class:`~immunav.framework.errors.ImmunavError` once.

SIGTERM and SIGHUP are turned into :class:`Stopped` (a ``BaseException``, so no ``except Exception`` in a plugin
swallows it), SIGINT stays ``KeyboardInterrupt``; a signal the caller ignores (``nohup``) stays ignored.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
import traceback
from collections.abc import Iterator
from importlib import metadata
from types import TracebackType

from ..errors import EXIT_CODES, InputError, PluginFailure

__all__ = [
    "EXIT_OK",
    "EXIT_FAILED",
    "EXIT_USAGE",
    "EXIT_INTERNAL",
    "Stopped",
    "RunFailure",
    "stop_on_signals",
    "plugin_module",
    "explain",
]

EXIT_OK, EXIT_INTERNAL = 0, 70
EXIT_FAILED, EXIT_USAGE = EXIT_CODES[PluginFailure], EXIT_CODES[InputError]  # the table of errors.py
_SIGNALS = tuple(s for s in (getattr(signal, "SIGTERM", None), getattr(signal, "SIGHUP", None)) if s is not None)
_PLUGIN_GROUPS = ("immunav.arbiters", "immunav.scenarios", "immunav.commands")


class Stopped(BaseException):
    """The process was asked to stop by signal ``signum``; ``detail`` says what was kept."""

    def __init__(self, signum: int, detail: str = "") -> None:
        super().__init__(signum, detail)
        self.signum, self.detail = signum, detail

    @property
    def name(self) -> str:
        try:
            return signal.Signals(self.signum).name
        except ValueError:
            return f"signal {self.signum}"

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


class RunFailure(Exception):
    """An exception while running something a user can name (``context``: "seed 3, arbiter random-v0 in
    one-door-v0"); the original is ``__cause__``."""

    def __init__(self, context: str) -> None:
        super().__init__(context)
        self.context = context


def _raise_stopped(signum: int, frame: object) -> None:
    raise Stopped(signum)


@contextlib.contextmanager
def stop_on_signals() -> Iterator[None]:
    """While inside, SIGTERM and SIGHUP raise :class:`Stopped` in the main thread (a no-op elsewhere)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {}
    for sig in _SIGNALS:
        old = signal.getsignal(sig)
        if old is signal.SIG_IGN:  # nohup: the caller wants it ignored
            continue
        previous[sig] = old
        signal.signal(sig, _raise_stopped)
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old if old is not None else signal.SIG_DFL)


def _plugin_prefixes() -> list[str]:
    """The modules of every plugin and third-party command entry point (the framework's own excluded)."""
    out: set[str] = set()
    try:
        for group in _PLUGIN_GROUPS:
            for ep in metadata.entry_points(group=group):
                module = ep.value.split(":")[0].strip()
                if module and not module.startswith("immunav.framework"):
                    out.add(module)
    except Exception:  # broken metadata: attribute nothing
        return []
    return sorted(out)


def plugin_module(exc: BaseException) -> str | None:
    """The innermost module of a plugin in ``exc``'s traceback (or its causes'), or None if only immunav's own
    code and libraries are in it."""
    prefixes = _plugin_prefixes()
    seen: set[int] = set()
    e: BaseException | None = exc
    while e is not None and id(e) not in seen:
        seen.add(id(e))
        modules = []
        tb: TracebackType | None = e.__traceback__
        while tb is not None:
            modules.append(str(tb.tb_frame.f_globals.get("__name__", "")))
            tb = tb.tb_next
        for name in reversed(modules):
            if any(name == p or name.startswith(p + ".") for p in prefixes):
                return name
        e = e.__cause__ or e.__context__
    return None


def _root(exc: BaseException) -> BaseException:
    while isinstance(exc, RunFailure) and exc.__cause__ is not None:
        exc = exc.__cause__
    return exc


def explain(exc: Exception, command: str, debug: bool) -> tuple[int, str]:
    """(exit code, the one line) for an unexpected exception in ``command``; with ``debug`` the traceback is
    printed to stderr first."""
    if debug:
        traceback.print_exception(type(exc), exc, exc.__traceback__, file=sys.stderr)
    root = _root(exc)
    context = f"{exc.context}: " if isinstance(exc, RunFailure) else ""
    what = f"{type(root).__name__}: {root}".rstrip(": ")
    if len(what) > 300:
        what = what[:297] + "..."
    hint = "" if debug else " (--debug shows the traceback)"
    module = plugin_module(root)
    if module is not None:
        return EXIT_FAILED, f"immunav {command}: error in plugin {module}: {context}{what}{hint}"
    return (
        EXIT_INTERNAL,
        f"immunav {command}: internal error: {context}{what}; this is a bug in immunav, please report it{hint}",
    )
