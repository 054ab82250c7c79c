"""Caps on the work done inside a ``with work_limits(...)`` block (or one ``immunav.framework.cli.main`` call
given ``limits=``): short cycles, few of them, few runs, batch tasks in this process.

For tests and fuzzing, which must run a few hundred command lines in seconds and still go through everything a
user's command does before the first step (parsing, plugin options, files, planning, the store). Outside such
a block nothing is capped. The caps are per thread of control (a :class:`contextvars.ContextVar`).

- ``cycle_s``: every :class:`~.simulation.Simulation` built gets a cycle time limit of at most this;
- ``cycles``, ``budget_s``: a run of several cycles (or of a budget) gets at most this many / this long;
- ``runs``: the run after this many (:meth:`~.simulation.Simulation.reset` calls) raises :class:`LimitReached`
  (a ``BaseException``: no ``except Exception`` swallows it) -- the work has shown what it does;
- ``in_process``: :func:`~immunav.framework.batch.make_executor` gives an executor that runs each task at once
  in this process (no worker processes, no per-task timeout).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from contextvars import ContextVar
from dataclasses import dataclass, replace
from typing import Any

__all__ = ["WorkLimits", "LimitReached", "work_limits", "active_limits", "capped", "count_run"]


class LimitReached(BaseException):
    """The run after :attr:`WorkLimits.runs` runs was asked for."""


@dataclass(frozen=True)
class WorkLimits:
    """What :func:`work_limits` caps (None: not capped); the module's docstring says how."""

    cycle_s: float | None = None
    cycles: int | None = None
    budget_s: float | None = None
    runs: int | None = None
    in_process: bool = False

    def apply(self, config: Any) -> Any:
        """``config`` (a :class:`~.simulation.SimConfig`) with its time limit, cycles and budget capped."""
        p = config.protocol
        changes: dict[str, float | int] = {}
        if self.cycle_s is not None:
            changes["time_limit"] = min(p.time_limit or math.inf, self.cycle_s)
        if self.cycles is not None and p.cycles is not None:
            changes["cycles"] = min(p.cycles, self.cycles)
        if self.budget_s is not None and p.budget_s is not None:
            changes["budget_s"] = min(p.budget_s, self.budget_s)
        return replace(config, protocol=replace(p, **changes)) if changes else config


@dataclass
class _Active:
    limits: WorkLimits
    runs: int = 0


_ACTIVE: ContextVar[_Active | None] = ContextVar("immunav_work_limits", default=None)


@contextlib.contextmanager
def work_limits(limits: WorkLimits | None) -> Iterator[None]:
    """Cap the work done inside the block (``None``: no caps, the block runs as it would)."""
    if limits is None:
        yield
        return
    token = _ACTIVE.set(_Active(limits))
    try:
        yield
    finally:
        _ACTIVE.reset(token)


def active_limits() -> WorkLimits | None:
    """The caps in force here, or None."""
    active = _ACTIVE.get()
    return None if active is None else active.limits


def capped(config: Any) -> Any:
    """``config`` under the caps in force (itself when there are none)."""
    active = _ACTIVE.get()
    return config if active is None else active.limits.apply(config)


def count_run() -> None:
    """Count one run against the caps in force; raises :class:`LimitReached` past ``runs``."""
    active = _ACTIVE.get()
    if active is None or active.limits.runs is None:
        return
    active.runs += 1
    if active.runs > active.limits.runs:
        raise LimitReached(f"more than {active.limits.runs} run(s) under work limits")
