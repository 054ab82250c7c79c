"""``wall-follower``: keep the wall on the right until the door tracker recognises the door, then go through.

An example of a third-party arbiter plugin for immunav (see this package's README). It uses only the public
API: :class:`immunav.framework.Arbiter`, the shared behaviours and antigens, and the door tracker's estimate
in the observation.
"""

from __future__ import annotations

from dataclasses import dataclass

from immunav.framework import Antigen, Arbiter, Behaviour, Observation, RobotSpec

__all__ = ["WallFollower", "WallFollowerConfig"]

_RADIUS = RobotSpec().radius  # the standard robot's body radius


@dataclass(frozen=True)
class WallFollowerConfig:
    """How far from the wall on the right to keep the body's edge (metres)."""

    near_m: float = 0.08
    far_m: float = 0.2

    def __post_init__(self) -> None:
        if not 0 < self.near_m < self.far_m:
            raise ValueError(f"need 0 < near_m < far_m, got near_m={self.near_m}, far_m={self.far_m}")


class WallFollower(Arbiter):
    """Right-hand wall following; reach target as soon as a door is recognised."""

    Config = WallFollowerConfig
    description = "Example plugin: follow the wall on the right until the door is recognised, then pass it."
    version = 0

    def decide(self, obs: Observation) -> int:
        if obs.new_collision or obs.stuck:
            return Behaviour.REVERSE
        if obs.antigens[Antigen.OBJECT_CENTRE]:
            return Behaviour.TURN_LEFT_45
        if obs.door is not None:
            return Behaviour.REACH_TARGET
        laser = obs.readings.laser
        right = float(laser[: laser.size // 4].min())  # the right-most quarter of the scan (-90° .. -45°)
        gap = right - _RADIUS  # from the body's edge
        if gap < self.config.near_m:
            return Behaviour.FORWARD_LEFT_25
        if gap > self.config.far_m:
            return Behaviour.FORWARD_RIGHT_25
        return Behaviour.FORWARD
