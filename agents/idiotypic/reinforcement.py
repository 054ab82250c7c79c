"""Reinforcement of the paratope mapping (paper §2.2, SPEC §4).

Two rules, as the paper gives them:

1. *Measure twice.* When antibody i wins under dominant antigen p, the situation p stands for is measured
   (``measure``: lower is better, e.g. for "object ahead" the depth of the intrusion into d_mro). ``delay_s``
   later it is measured again. If the first measure is larger (the situation improved) the affinity m_pi is
   raised by ``rate``, otherwise lowered by ``rate``. Antigens with no measure of their own (open space, door
   unknown) are not reinforced this way.
2. *Door recognised.* When "target known" appears, the behaviour that was running (the one that achieved it)
   has its affinity for "target unknown" raised by ``rate`` and every other antibody's lowered by ``rate``.

Affinities are kept within ±``limit`` so that learning can never make the dynamics blow up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from immunav.framework import Antigen, Observation
from immunav.framework.antigens import make_sectors

__all__ = ["ReinforcementParams", "Reinforcer", "situation_measure"]


@dataclass(frozen=True)
class ReinforcementParams:
    rate: float = 0.02
    delay_s: float = 0.5
    limit: float = 10.0

    def __post_init__(self) -> None:
        for name in ("rate", "delay_s", "limit"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"reinforcement parameter {name} must be a finite number > 0, got {v!r}")


_sector_cache: dict[tuple[int, int], tuple] = {}


def situation_measure(antigen: int, obs: Observation) -> float | None:
    """How bad the situation antigen ``antigen`` stands for is now (lower is better); None if it has no measure."""
    rd = obs.readings
    if antigen in (Antigen.OBJECT_LEFT, Antigen.OBJECT_CENTRE, Antigen.OBJECT_RIGHT, Antigen.OBSTACLE_BEHIND):
        key = (rd.laser.size, rd.sonar.size)
        if key not in _sector_cache:
            _sector_cache[key] = make_sectors(rd.laser_angles, rd.sonar.size, 30.0)
        left, centre, right, rear = _sector_cache[key]
        if antigen == Antigen.OBSTACLE_BEHIND:
            return -float(rd.sonar[rear].min())
        sector = {Antigen.OBJECT_LEFT: left, Antigen.OBJECT_CENTRE: centre, Antigen.OBJECT_RIGHT: right}[antigen]
        return -float(rd.laser[sector].min())
    if antigen == Antigen.STUCK:
        return 1.0 if obs.stuck else 0.0
    if antigen == Antigen.TARGET_KNOWN:
        return obs.door.bearing_distance(obs.odom)[1] if obs.door is not None else None
    if antigen == Antigen.CLUTTERED:
        return -float(rd.laser.mean())
    return None


class Reinforcer:
    """Applies the two rules to a paratope matrix in place."""

    def __init__(self, paratope: np.ndarray, params: ReinforcementParams | None = None) -> None:
        self.paratope = paratope
        self.params = params or ReinforcementParams()
        self.rewards = 0
        self.penalties = 0
        self.reset()

    def reset(self) -> None:
        """Start of an episode: forget pending measures (the learned affinities are kept)."""
        self._pending: tuple[float, int, int, float] | None = None
        self._door_known = False

    def update(self, obs: Observation, dominant: int, winner: int) -> None:
        P = self.params
        known = bool(obs.antigens[Antigen.TARGET_KNOWN])
        if known and not self._door_known and obs.running is not None:
            achiever = int(obs.running)
            col = self.paratope[:, Antigen.TARGET_UNKNOWN]
            col -= P.rate
            col[achiever] += 2 * P.rate
            self.rewards += 1
            self.penalties += self.paratope.shape[0] - 1
        self._door_known = known
        if self._pending is not None and obs.time >= self._pending[0] + P.delay_s - 1e-9:
            _t0, p, i, first = self._pending
            second = situation_measure(p, obs)
            self._pending = None
            if second is not None:
                if first > second:
                    self.paratope[i, p] += P.rate
                    self.rewards += 1
                else:
                    self.paratope[i, p] -= P.rate
                    self.penalties += 1
        if self._pending is None:
            m = situation_measure(dominant, obs)
            if m is not None:
                self._pending = (obs.time, dominant, winner, m)
        np.clip(self.paratope, -P.limit, P.limit, out=self.paratope)
