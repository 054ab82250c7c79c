"""Faults on purpose, for the reliability tests: tasks and an arbiter that die, hang or raise.

Imported by worker processes too (spawned workers get the tests' ``sys.path``); :func:`install` makes a fake
distribution whose entry point registers :class:`FaultArbiter` as ``fault-v0``, so that ``immunav`` run as a
subprocess (and its workers) find it as they would a third-party plugin.
"""

from __future__ import annotations

import os
import signal
import time
from dataclasses import dataclass
from pathlib import Path

from immunav.framework import Arbiter, Observation


def task(item: tuple[str, int]) -> int:
    """``("ok", v)`` -> 2 v after 0.2 s; ``die``/``kill``: the worker exits / is SIGKILLed; ``hang``: sleeps
    for ever (Python can stop it); ``hard``: sleeps with SIGALRM blocked (only killing the worker stops it);
    ``spin``/``hardspin``: computes for ever, the same two ways (SIGALRM and SIGPROF blocked); ``raise``:
    ValueError."""
    kind, v = item
    if kind == "die":
        os._exit(3)
    if kind == "kill":
        os.kill(os.getpid(), signal.SIGKILL)
    if kind == "hang":
        while True:
            time.sleep(0.1)
    if kind == "hard":
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM})
        time.sleep(3600)
    if kind == "spin":
        while True:
            pass
    if kind == "hardspin":
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM, signal.SIGPROF})
        while True:
            pass
    if kind == "raise":
        raise ValueError(f"bad {v}")
    time.sleep(0.2)
    return 2 * v


@dataclass(frozen=True)
class FaultConfig:
    """``mode``: ok, die (the process exits), hang (computes for ever), sleep (sleeps for ever), raise; ``after_s``: simulated seconds of
    normal driving before the fault."""

    mode: str = "ok"
    after_s: float = 0.5


class FaultArbiter(Arbiter):
    """Drives forward, then does what ``mode`` says."""

    Config = FaultConfig
    description = "A test arbiter that dies, hangs or raises on purpose."

    def decide(self, obs: Observation) -> int:
        if obs.time >= self.config.after_s:
            if self.config.mode == "die":
                os._exit(3)
            if self.config.mode == "hang":  # a run stuck computing, as a hung run is
                while True:
                    pass
            if self.config.mode == "sleep":  # a run stuck waiting
                while True:
                    time.sleep(0.1)
            if self.config.mode == "raise":
                raise RuntimeError("the fault arbiter raised on purpose")
        return 0


def install(folder: Path) -> dict[str, str]:
    """A ``faults-0.1.dist-info`` in ``folder`` declaring ``fault-v0``; returns the environment for a
    subprocess that should see it (``PYTHONPATH`` with ``folder`` and this file's)."""
    info = folder / "faults-0.1.dist-info"
    info.mkdir(parents=True, exist_ok=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: faults\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[immunav.arbiters]\nfault-v0 = faults:FaultArbiter\n")
    path = os.pathsep.join([str(folder), str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")])
    return {**os.environ, "PYTHONPATH": path.rstrip(os.pathsep)}
