"""``subsumption``: Brooks-style layers over the shared behaviours and door tracker.

Each layer looks at the observation and either *fires* (proposes a behaviour) or stays silent; the highest
layer that fires suppresses every layer below it (Brooks 1986, "A robust layered control system for a mobile
robot"). The layers, highest first:

| layer | fires when | behaviour |
|---|---|---|
| 1 escape | the robot is stuck (antigen 7) or has just hit something | reverse, then stop-and-turn 45° towards the more open side; the two run to completion |
| 2 avoid | an object is closer than d_mro ahead (antigen 4) | stop-and-turn 45° towards the more open side (kept while the turns go on) |
| | an object on the left (antigen 3) / right (antigen 5) only | forward turning right / left 25° |
| | after it has turned the robot a full circle on the spot (nowhere is clear by d_mro) | reverse twice, then silent for ``hemmed_s`` (3 s) so that the layers below pick the most open way |
| 3 pass door | the door tracker holds a door not already passed | reach target (go to the door's approach point, drive through along its axis) |
| 4 explore | always | search (spin up to 180° looking for the door, then head for the most open direction) |

The avoid layer reads the shared antigens, whose d_mro shrinks as the door nears, so it stops firing on the
door frame while the robot lines up to pass. To go through doors in sequence (``two-room-v0``) the arbiter
remembers the doors it has passed (a door whose centre it got ``passed_m`` beyond along the door's axis) and
does not go back through them when the tracker recognises one again from the other side; a passed door is
forgotten again if the robot finds itself back on the door's near side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from immunav.framework import Antigen, Arbiter, Behaviour, Observation

__all__ = ["SubsumptionArbiter", "SubsumptionConfig", "LAYERS"]

LAYERS = ("escape", "avoid", "pass door", "explore")


@dataclass(frozen=True)
class SubsumptionConfig:
    """``escape_turn_deg``: the turn after reversing out (25 or 45); ``remember_passed``: skip passed doors;
    ``passed_m``: how far beyond a door's centre (along its axis) counts as through it; ``match_m``: how close a
    recognised door must be to a passed one to be taken for it; ``hemmed_s``: how long the avoid layer stays
    silent once it has spun the robot a full circle without finding a clear way."""

    escape_turn_deg: int = 45
    remember_passed: bool = True
    passed_m: float = 0.06
    match_m: float = 0.15
    hemmed_s: float = 3.0

    def __post_init__(self) -> None:
        if self.hemmed_s < 0:
            raise ValueError(f"hemmed_s must be >= 0, got {self.hemmed_s}")
        if self.escape_turn_deg not in (25, 45):
            raise ValueError(f"escape_turn_deg must be 25 or 45, got {self.escape_turn_deg!r}")
        if self.passed_m <= 0 or self.match_m <= 0:
            raise ValueError(f"passed_m and match_m must be > 0, got {self.passed_m}, {self.match_m}")


class SubsumptionArbiter(Arbiter):
    """Escape > avoid > pass door > explore, each layer suppressing those below it."""

    Config = SubsumptionConfig
    description = "Brooks-style layers: escape when stuck > avoid > pass the recognised door > explore."
    version = 0

    def reset(self, rng: np.random.Generator) -> None:
        super().reset(rng)
        self._plan: list[Behaviour] = []  # the escape sequence still to run
        self._issued = False  # whether the plan's first step has been handed to the runner
        self._passed: list[tuple[np.ndarray, np.ndarray]] = []  # (centre, normal) of doors passed, odom frame
        self._layer = LAYERS[-1]
        self._avoid_spin = 0.0  # radians turned on the spot by consecutive avoid decisions
        self._avoid_from = (0.0, 0.0, 0.0)  # the pose of the last avoid decision
        self._avoid_left: bool | None = None  # the side the current run of avoid turns goes to
        self._hemmed_until = -1.0

    # ------------------------------------------------------------------ helpers
    @staticmethod
    def _open_left(obs: Observation) -> bool:
        """Whether the left half of the laser sees more room than the right half."""
        laser = obs.readings.laser
        half = laser.size // 2
        return float(laser[half + 1 :].mean()) >= float(laser[:half].mean())

    def _turn_open(self, obs: Observation, deg: int) -> Behaviour:
        if self._open_left(obs):
            return Behaviour.TURN_LEFT_45 if deg == 45 else Behaviour.TURN_LEFT_25
        return Behaviour.TURN_RIGHT_45 if deg == 45 else Behaviour.TURN_RIGHT_25

    def _door_to_pass(self, obs: Observation):
        """The tracked door unless it is one already passed; updates the memory of passed doors."""
        door, pose = obs.door, obs.odom
        if not self.config.remember_passed:
            return door
        # A passed door is forgotten once the robot is back on its near side (it was pushed back through).
        self._passed = [(c, n) for c, n in self._passed if float(np.dot(pose[:2] - c, n)) > -0.05]
        if door is None:
            return None
        if door.local(pose)[0] > self.config.passed_m:
            self._passed.append((door.centre, door.normal))
            return None
        for c, _n in self._passed:
            if math.hypot(door.cx - c[0], door.cy - c[1]) < self.config.match_m:
                return None
        return door

    def _avoid(self, obs: Observation) -> Behaviour | None:
        a = obs.antigens
        if a[Antigen.OBJECT_CENTRE]:
            x, y, yaw = obs.odom
            px, py, pyaw = self._avoid_from
            if self._avoid_left is not None and math.hypot(x - px, y - py) < 0.03:
                self._avoid_spin += abs(math.remainder(yaw - pyaw, 2 * math.pi))
            else:
                self._avoid_spin, self._avoid_left = 0.0, self._open_left(obs)
            self._avoid_from = (float(x), float(y), float(yaw))
            if self._avoid_spin > 2 * math.pi:  # a full circle and nowhere clear: back out, then let the
                self._hemmed_until = obs.time + self.config.hemmed_s  # lower layers move for a while
                self._avoid_spin, self._avoid_left = 0.0, None
                self._plan, self._issued = [Behaviour.REVERSE, Behaviour.REVERSE], False
                return None
            return Behaviour.TURN_LEFT_45 if self._avoid_left else Behaviour.TURN_RIGHT_45
        self._avoid_spin, self._avoid_left = 0.0, None
        if a[Antigen.OBJECT_LEFT] and not a[Antigen.OBJECT_RIGHT]:
            return Behaviour.FORWARD_RIGHT_25
        if a[Antigen.OBJECT_RIGHT] and not a[Antigen.OBJECT_LEFT]:
            return Behaviour.FORWARD_LEFT_25
        return None

    # ------------------------------------------------------------------ the layers
    def decide(self, obs: Observation) -> int:
        door = self._door_to_pass(obs)
        # Layer 1, escape: a plan in progress runs to completion; being stuck or a new hit starts one.
        if (obs.new_collision or obs.stuck) and (not self._plan or obs.new_collision):
            self._plan = [Behaviour.REVERSE, self._turn_open(obs, self.config.escape_turn_deg)]
            self._issued = False
        while self._plan:
            step = self._plan[0]
            if not self._issued:
                self._issued = True
                self._layer = LAYERS[0]
                return int(step)
            if obs.running == step and not obs.preemptible:
                self._layer = LAYERS[0]
                return int(step)  # still running
            self._plan.pop(0)
            self._issued = False
        # Layer 2, avoid (unless it has been found hemmed in: then it backs out and falls silent for a while).
        choice = self._avoid(obs) if obs.time >= self._hemmed_until else None
        if choice is not None:
            self._layer = LAYERS[1]
            return int(choice)
        if self._plan:
            return self.decide(obs)
        self._avoid_spin, self._avoid_left = 0.0, None
        # Layer 3, pass the door.
        if door is not None:
            self._layer = LAYERS[2]
            return int(Behaviour.REACH_TARGET)
        # Layer 4, explore.
        self._layer = LAYERS[3]
        return int(Behaviour.SEARCH)

    def trace(self) -> dict[str, Any]:
        return {"layer": self._layer, "doors_passed": len(self._passed)}
