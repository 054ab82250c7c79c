"""A wall-clock deadline for one call in the main thread (``SIGALRM``): the fuzzing harness's hang detector."""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator

__all__ = ["Hang", "deadline"]


class Hang(BaseException):
    """The call ran past its deadline (a ``BaseException``: no ``except Exception`` in the code swallows it)."""


def _on_alarm(signum: int, frame: object) -> None:
    raise Hang()


@contextlib.contextmanager
def deadline(seconds: float) -> Iterator[None]:
    """Raise :class:`Hang` in the block after ``seconds`` of wall-clock time; call from the main thread."""
    previous = signal.signal(signal.SIGALRM, _on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
