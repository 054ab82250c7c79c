"""Online reinforcement of the paratope mapping (paper §2.2; ``docs/idiotypic.md`` §5).

Two rules, as the paper gives them, applied to the behaviour that actually ran (which is not always the
network's winner: a turn in place or a reverse cannot be pre-empted):

1. *Measure twice.* When a behaviour starts, the situation that the dominant antigen p stands for is measured
   (:func:`situation_measure`, lower is better: for "object ahead" minus the least laser reading in that sector,
   for "door known" the distance to the door). When that behaviour ends (it is replaced, or finishes), the same
   situation is measured again, at the decision that ended it (before the next behaviour has moved the robot). If the first measure is larger by more than ``tie_tol`` (the situation
   improved) the affinity m_ip of the behaviour i for p is raised by ``rate``; smaller by more than ``tie_tol``,
   lowered; otherwise (a tie, e.g. a turn in place does not change the distance to the door) nothing changes.
   Antigens with no measure of their own (open space, door unknown) are not reinforced this way. A behaviour
   during which the robot hit something is penalised whatever the measure says (our addition, from the paper's
   own fitness, which charges 500 s per collision: driving forward away from something behind into the wall
   ahead improves the rear measure, and without it a naive network learns to do exactly that).
2. *Door recognised.* When "target known" appears, the behaviour running then (the one that achieved it) has its
   affinity for "target unknown" raised by ``rate``, and each of the other antibodies' lowered by
   ``rate / (N − 1)``, so that the column's total stays the same: credit moves between antibodies, the
   network's excitability does not drift.

Bounded, and anchored to the starting mapping m0: every time an affinity is credited it first decays towards
its starting value by the fraction ``decay``, ``m ← m0 + (1 − decay)(m − m0) ± rate``. So however long the
robot learns, ``|m − m0| ≤ rate / decay`` (2.0 with the defaults): a consistently rewarded affinity settles at
that distance instead of growing without end, and one that stops being credited keeps its value. ``limit``
(an absolute clip, 20) is a safety net this bound never reaches for the shipped mappings.

Three options of ours, each off by default (``docs/idiotypic.md`` §5.1): ``credit_interval_s`` judges a behaviour
still running after that long as if it had ended and measures it afresh; ``stuck_tie_penalty`` makes "stopped"
at both measures a penalty instead of a tie; ``progress_credit`` makes an improvement judged while the stall
signal holds (``update(..., stalled=True)``) a penalty instead of a reward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from immunav.framework import Antigen, Observation
from immunav.framework.nav.antigens import make_sectors

__all__ = ["ReinforcementParams", "Reinforcer", "situation_measure"]


@dataclass(frozen=True)
class ReinforcementParams:
    rate: float = 0.02
    decay: float = 0.01
    tie_tol: float = 0.005  # m: the laser's noise; smaller changes are not evidence either way
    limit: float = 20.0
    credit_interval_s: float = 0.0  # ours: credit a behaviour still running after this long (0: only at its end)
    stuck_tie_penalty: bool = False  # ours: "stopped" at both measures is a penalty, not a tie
    progress_credit: bool = False  # ours: an improvement judged while the stall signal holds is a penalty

    def __post_init__(self) -> None:
        for name in ("rate", "decay", "limit"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"reinforcement parameter {name} must be a finite number > 0, got {v!r}")
        if self.decay > 1:
            raise ValueError(f"reinforcement decay is a fraction, must be in (0, 1], got {self.decay!r}")
        if not (math.isfinite(self.tie_tol) and self.tie_tol >= 0):
            raise ValueError(f"reinforcement tie_tol must be a finite number >= 0, got {self.tie_tol!r}")
        c = self.credit_interval_s
        if not (isinstance(c, (int, float)) and math.isfinite(c) and 0 <= c <= 600):
            raise ValueError(f"reinforcement credit_interval_s must be seconds in [0, 600] (0: off), got {c!r}")
        for flag in ("stuck_tie_penalty", "progress_credit"):
            if not isinstance(getattr(self, flag), bool):
                raise ValueError(f"reinforcement {flag} must be true or false, got {getattr(self, flag)!r}")

    @property
    def bound(self) -> float:
        """The furthest learning can move an affinity from its starting value."""
        return self.rate / self.decay


_sector_cache: dict[tuple[int, int, float], tuple] = {}


def situation_measure(antigen: int, obs: Observation, side_deg: float = 30.0) -> float | None:
    """How bad the situation antigen ``antigen`` stands for is now (lower is better); None if it has no measure.

    ``side_deg`` is where the side sectors begin (``AntigenParams.side_deg``), so the measure looks at the beams
    that raise the antigen.
    """
    rd = obs.readings
    if antigen in (Antigen.OBJECT_LEFT, Antigen.OBJECT_CENTRE, Antigen.OBJECT_RIGHT, Antigen.OBSTACLE_BEHIND):
        key = (rd.laser.size, rd.sonar.size, side_deg)
        if key not in _sector_cache:
            _sector_cache[key] = make_sectors(rd.laser_angles, rd.sonar.size, side_deg)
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
    """Applies the two rules to a paratope matrix in place (shared with the network that reads it)."""

    def __init__(self, paratope: np.ndarray, params: ReinforcementParams | None = None, side_deg: float = 30.0) -> None:
        self.paratope = paratope
        self.initial = paratope.copy()
        self.params = params or ReinforcementParams()
        self.side_deg = side_deg
        reach = float(np.abs(self.initial).max(initial=0.0)) + self.params.bound
        if reach >= self.params.limit:
            raise ValueError(
                f"reinforcement limit {self.params.limit} must exceed the largest starting affinity "
                f"plus rate / decay ({reach:.3g}), or learning could reach the clip"
            )
        self.counts = {"rewards": 0, "penalties": 0, "ties": 0, "door_rewards": 0}
        self.reset()

    def reset(self) -> None:
        """Start of a cycle: forget pending measures (the learnt affinities are kept)."""
        self._instance: tuple[int | None, float] = (None, -1.0)  # (behaviour, start time) now running
        self._pending: tuple[int, int, float, int] | None = None  # (behaviour, antigen, first measure, collisions)
        self._decision: tuple[float, int, float | None, int] | None = None  # (time, dominant, measure, collisions)
        self._latest: tuple[float, float | None, int] | None = None  # the pending antigen at the last decision
        self._door_known = False  # whether "target known" was present at the last decision (rule 2's edge)
        self._opened = 0.0  # when the pending measure was taken (credit_interval_s)
        self._stalled = False  # the stall signal at this decision (progress_credit)

    def _end_measure(self, p: int, obs: Observation, started: float) -> tuple[float | None, int]:
        """The pending behaviour's situation when it ended: at the decision that started the next one."""
        last = self._latest
        if last is not None and abs(last[0] - started) < 1e-9:
            return last[1], last[2]
        return situation_measure(p, obs, self.side_deg), obs.collisions

    def _credit(self, i: int, p: int, delta: float) -> None:
        m0 = self.initial[i, p]
        value = m0 + (1.0 - self.params.decay) * (self.paratope[i, p] - m0) + delta
        self.paratope[i, p] = min(self.params.limit, max(-self.params.limit, value))

    def update(self, obs: Observation, dominant: int, stalled: bool = False) -> None:
        """Call at every decision, before the arbiter chooses, with the observation, its dominant antigen and
        whether the stall signal holds now (read only with ``progress_credit``)."""
        P = self.params
        self._stalled = stalled
        running = None if obs.running is None else int(obs.running)
        instance = (running, float(obs.running_since))
        if instance != self._instance:
            # The previous behaviour has ended: rule 1's second measure.
            if self._pending is not None:
                i, p, first, hits = self._pending
                self._judge(i, p, first, hits, *self._end_measure(p, obs, instance[1]))
            self._pending = None
            # A new one started from the last decision's situation: rule 1's first measure.
            d = self._decision
            if running is not None and d is not None and abs(d[0] - instance[1]) < 1e-9 and d[2] is not None:
                self._pending = (running, d[1], d[2], d[3])
            self._instance = instance
            self._opened = instance[1]
            reopen = False
        else:
            reopen = self._interval_credit(obs, running)
        known = bool(obs.antigens[Antigen.TARGET_KNOWN])
        if known and not self._door_known and running is not None:  # rule 2
            n = self.paratope.shape[0]
            col = int(Antigen.TARGET_UNKNOWN)
            for k in range(n):
                self._credit(k, col, P.rate if k == running else -P.rate / (n - 1))
            self.counts["door_rewards"] += 1
        self._door_known = known
        measure = situation_measure(dominant, obs, self.side_deg)
        self._decision = (obs.time, dominant, measure, obs.collisions)
        if reopen and running is not None and measure is not None:  # credit_interval_s: measured afresh from now
            self._pending = (running, dominant, measure, obs.collisions)
            self._opened = obs.time
        if self._pending is not None:
            p = self._pending[1]
            self._latest = (
                obs.time,
                measure if p == dominant else situation_measure(p, obs, self.side_deg),
                obs.collisions,
            )

    def _judge(self, i: int, p: int, first: float, hits: int, second: float | None, hits_then: int) -> None:
        """Rule 1's verdict on behaviour ``i`` for antigen ``p`` from its two measures and collision counts."""
        P = self.params
        if hits_then > hits:
            self._credit(i, p, -P.rate)
            self.counts["penalties"] += 1
        elif second is not None:
            if first - second > P.tie_tol and not (P.progress_credit and self._stalled):
                self._credit(i, p, P.rate)
                self.counts["rewards"] += 1
            elif (
                first - second > P.tie_tol
                or second - first > P.tie_tol
                or (P.stuck_tie_penalty and p == Antigen.STUCK and second > 0)
            ):
                self._credit(i, p, -P.rate)
                self.counts["penalties"] += 1
            else:
                self.counts["ties"] += 1

    def _interval_credit(self, obs: Observation, running: int | None) -> bool:
        """``credit_interval_s``: the same behaviour has run that long since its pending measure was taken (or,
        with none pending, since the last reopening): judge it now as if it had ended, and say to measure afresh."""
        P = self.params
        if P.credit_interval_s <= 0 or running is None or obs.time - self._opened < P.credit_interval_s - 1e-9:
            return False
        if self._pending is not None:
            i, p, first, hits = self._pending
            self._judge(i, p, first, hits, situation_measure(p, obs, self.side_deg), obs.collisions)
            self._pending = None
        self._opened = obs.time
        return True

    @property
    def drift(self) -> float:
        """The largest distance of any affinity from its starting value."""
        return float(np.abs(self.paratope - self.initial).max(initial=0.0))

    def saturated(self, share: float = 0.95) -> int:
        """How many affinities have been pushed to within ``1 − share`` of the bound ``rate / decay`` (the
        decay's clip: credit there can no longer move them further)."""
        return int(np.sum(np.abs(self.paratope - self.initial) >= share * self.params.bound))
