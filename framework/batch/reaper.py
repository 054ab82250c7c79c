"""A watcher that kills what a process started if that process dies without cleaning up (Linux).

Ray's local daemons and agents are started by Ray, not by us, so our worker initializer cannot tie them to our
life; after a ``kill -9`` of the batch, Ray's dashboard and runtime-env agents stay up for good. The
:class:`Reaper` is a tiny separate process (standard library only, in a session of its own so a signal to the
caller's process group does not stop it first, its stdio on ``/dev/null`` so it holds none of the caller's
pipes). Every ``_POLL_S`` it records every descendant of its parent that started after it did (pid and start
time, so a reused pid is never touched). It reads a pipe from the parent: ``q`` means "all is well,
exit", ``k`` "kill what you recorded, then exit"; end-of-file without either means the parent died, and it
kills what it recorded (SIGTERM, then SIGKILL after a second) and exits.

Run as a script (``python -I reaper.py PARENT_PID``); nothing of immunav is imported in it.
"""

from __future__ import annotations

import contextlib
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["Reaper", "descendants"]

_POLL_S = 0.5


def _stat(pid: int) -> tuple[int, int] | None:
    """(parent pid, start time) of ``pid`` from /proc, or None if it is gone or a zombie."""
    try:
        raw = Path(f"/proc/{pid}/stat").read_bytes().decode("ascii", "replace")
    except OSError:
        return None
    rest = raw[raw.rfind(")") + 2 :].split()  # the command name may hold spaces and parentheses
    if not rest or rest[0] in ("Z", "X"):
        return None
    return int(rest[1]), int(rest[19])


def descendants(root: int) -> dict[int, int]:
    """Every living descendant of ``root``: pid -> start time (clock ticks since boot)."""
    children: dict[int, list[int]] = {}
    started: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            st = _stat(int(entry))
            if st is not None:
                children.setdefault(st[0], []).append(int(entry))
                started[int(entry)] = st[1]
    out: dict[int, int] = {}
    todo = list(children.get(root, []))
    while todo:
        pid = todo.pop()
        if pid not in out and pid in started:
            out[pid] = started[pid]
            todo += children.get(pid, [])
    return out


def _kill(recorded: dict[int, int]) -> None:
    alive = {pid for pid, t in recorded.items() if (st := _stat(pid)) is not None and st[1] == t}
    for sig in (signal.SIGTERM, signal.SIGKILL):
        for pid in alive:
            with contextlib.suppress(OSError):
                os.kill(pid, sig)
        deadline = time.monotonic() + 1.0
        while alive and time.monotonic() < deadline:
            time.sleep(0.05)
            alive = {pid for pid in alive if (st := _stat(pid)) is not None and st[1] == recorded[pid]}
        if not alive:
            return


def _watch(parent: int) -> int:
    me = os.getpid()
    own = _stat(me)
    since = own[1] if own else 0
    recorded: dict[int, int] = {}

    def record() -> None:
        for pid, t in descendants(parent).items():
            if t >= since and pid != me:
                recorded.setdefault(pid, t)

    fd = sys.stdin.fileno()
    while True:
        record()
        ready, _, _ = select.select([fd], [], [], _POLL_S)
        if not ready:
            continue
        data = os.read(fd, 64)
        if data.startswith(b"q"):
            return 0
        if data.startswith(b"k") or not data:  # told to, or the parent is gone
            record()
            _kill(recorded)
            return 0


class Reaper:
    """The parent's handle on a reaper process (a no-op where there is no ``/proc``)."""

    def __init__(self, proc: subprocess.Popen | None) -> None:
        self._proc = proc

    @classmethod
    def start(cls) -> Reaper:
        if not os.path.isdir("/proc"):
            return cls(None)
        proc = subprocess.Popen(
            [sys.executable, "-I", str(Path(__file__).resolve()), str(os.getpid())],
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            close_fds=True,
            start_new_session=True,
        )
        return cls(proc)

    def stop(self, kill: bool) -> None:
        """``kill``: have it kill the descendants it recorded (what is left of a shut-down Ray); then it exits."""
        proc, self._proc = self._proc, None
        if proc is None or proc.stdin is None:
            return
        with contextlib.suppress(OSError):
            proc.stdin.write(b"k" if kill else b"q")
            proc.stdin.flush()
        with contextlib.suppress(OSError):
            proc.stdin.close()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


if __name__ == "__main__":
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    sys.exit(_watch(int(sys.argv[1])))
