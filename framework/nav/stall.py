"""A progress signal any arbiter may read: has the robot got anywhere lately?

The paper's "robot stopped" antigen (antigen 7, :mod:`.antigens`) fires when the bumper is held or the laser scan
stops changing. A robot can also *make no progress while moving*: turning on the spot facing out of an alcove,
or looping between two avoidance turns that undo each other. Neither touches anything and the scan keeps
changing, so antigen 7 stays silent. :class:`StallMonitor` reads only what every arbiter is given (the odometry
pose and the time of each :class:`~immunav.framework.plugins.arbiter.Observation`) and says the robot is
*stalled* when its net displacement over the last ``window_s`` seconds is under ``min_move_m``.

It is a signal, not a behaviour: what an arbiter does with it is the arbiter's own (the ``lookup`` and
``idiotypic`` arbiters take it as an option, ``docs/idiotypic.md`` §3.2). Net displacement rather than path
length, so that a robot shuttling back and forth counts as stalled. The defaults (5 cm in 5 s) are a quarter of
a second of forward driving in five seconds; a full search spin (360° at 1.2 rad/s, ~5.2 s) on the spot also
counts, which is intended: a spin that did not find the door is no progress either.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

__all__ = ["StallMonitor", "StallParams"]


@dataclass(frozen=True)
class StallParams:
    """``window_s``: how far back to look (s); ``min_move_m``: the net displacement that counts as progress (m)."""

    window_s: float = 5.0
    min_move_m: float = 0.05

    def __post_init__(self) -> None:
        for name in ("window_s", "min_move_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"stall parameter {name} must be a finite number > 0, got {v!r}")
        if self.window_s > 600:
            raise ValueError(f"stall window_s must be at most 600 s, got {self.window_s!r}")


class StallMonitor:
    """Fed every decision's time and odometry pose; :attr:`stalled` says whether the last ``window_s`` seconds
    moved the robot less than ``min_move_m`` (False until a whole window has been seen)."""

    def __init__(self, params: StallParams | None = None) -> None:
        self.params = params or StallParams()
        self.reset()

    def reset(self) -> None:
        """Start of a cycle: forget the poses seen."""
        self._poses: deque[tuple[float, float, float]] = deque()
        self.stalled = False
        self.since = -1.0  # when the current stall began (-1: not stalled)

    def update(self, time: float, x: float, y: float) -> bool:
        """Record the pose at ``time`` and return whether the robot is stalled now."""
        P = self.params
        poses = self._poses
        poses.append((float(time), float(x), float(y)))
        # Keep one pose at least window_s old (the reference), drop the older ones.
        while len(poses) > 1 and poses[1][0] <= time - P.window_s + 1e-9:
            poses.popleft()
        t0, x0, y0 = poses[0]
        stalled = time - t0 >= P.window_s - 1e-9 and math.hypot(x - x0, y - y0) < P.min_move_m
        if stalled and not self.stalled:
            self.since = float(time)
        elif not stalled:
            self.since = -1.0
        self.stalled = stalled
        return stalled
