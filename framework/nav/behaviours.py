"""The paper's 12 behaviours (paper §2) as motion primitives, shared by every arbiter, in two sets.

Each behaviour turns the robot's situation into wheel speeds at every control step until it is *done*. Speeds
are fractions of the top wheel speed (8 rad/s = 0.2 m/s); headings come from the gyro, positions from
odometry. Ten behaviours are the same in both sets; with the default :class:`BehaviourParams`:

| id | behaviour | wheels | ends | pre-emptible |
|---|---|---|---|---|
| 0 | reverse | both −0.5 (−0.1 m/s) | after 0.5 s, or when the rear sonar reads < 0.04 m clearance | no |
| 1, 2 | stop, turn slowly right / left 25° | ±0.3 (1.2 rad/s), slowing near the target | turned 25° ± 3° (or 3 s) | no |
| 8, 9 | stop, turn slowly right / left 45° | the same | turned 45° ± 3° (or 3 s) | no |
| 3 | forward | both 1.0 (0.2 m/s) | after 1.0 s | yes |
| 4, 5 | forward turning right / left 25° | 0.15 m/s on an arc of 25° per second | turned 25° (or 2 s) | yes |
| 10, 11 | forward turning right / left 45° | 0.15 m/s on an arc of 45° per second | turned 45° (or 2 s) | yes |

Reach target (6) and search (7) differ (``SimConfig.behaviour_set``):

| set | id | behaviour | ends | pre-emptible |
|---|---|---|---|---|
| ``primitive`` (default) | 6 | reach target: forward at 0.15 m/s, turning at ``reach_gain`` (2/s) × μ, μ the paper's heading deviation (eq. 7) of the door seen in this scan, or the tracked door's bearing when it is out of view; straight on when the door is behind (μ beyond ±90°) and its centre within 0.15 m (the robot is in the doorway); straight on when no door is recognised. No approach point, no back-out, no obstacle avoidance | never (runs until pre-empted) | yes |
| ``primitive`` | 7 | search: turn in place at the slow turn speed (1.2 rad/s) up to 360° so that the laser sweeps the whole room, the way the robot last turned (left at first) | turned 360° | yes |
| ``assisted`` | 6 | reach target: go to a point 0.15 m before the door on its axis, face through it, drive along the axis steering against the sideways offset, back out to the approach point if the offset grows past 0.035 m near the frame; with no door, as search | never | yes |
| ``assisted`` | 7 | search: spin up to 180°, then head for the most open direction (the widest clear window, at least the body's width) for 1.5 s | after the drive | yes |

``assisted`` is the planner set: its two composite behaviours are planners that pass the door on
their own ("search, then reach target" passes every seed of ``one-door-v0``), so with them every arbiter
looks alike. ``primitive`` leaves obstacle avoidance and the door-frame negotiation to the antigens (d_mro
shrinks from 0.15 m to 0.02 m as the door nears) and to the arbiter: it is the set the framework measures
arbitration with, and the one behind every figure quoted against the paper.

**Arbitration.** The arbiter is consulted at every control step (10 Hz). Choosing the running behaviour again
continues it; choosing another pre-empts it only if the running one is pre-emptible or done. Stop-and-turn and
reverse are not pre-emptible: a turn in place cannot hit anything (the body is round), and a 45° turn needs
~0.7 s, so a behaviour re-chosen every 0.1 s would never turn more than a few degrees. A new collision ends any
behaviour at once so the arbiter can respond.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Literal

import numpy as np

from ..sim.robot import RobotSpec
from ..sim.sensors import Readings, rear_transducers
from .door import DoorSighting, TrackedDoor

__all__ = [
    "Behaviour",
    "BehaviourParams",
    "BehaviourContext",
    "BehaviourRunner",
    "BehaviourSet",
    "BEHAVIOUR_SETS",
    "N_BEHAVIOURS",
]

BehaviourSet = Literal["primitive", "assisted"]
BEHAVIOUR_SETS: tuple[str, ...] = ("primitive", "assisted")


class Behaviour(IntEnum):
    """The paper's 12 behaviours (antibodies), in the paper's order."""

    REVERSE = 0
    TURN_RIGHT_25 = 1
    TURN_LEFT_25 = 2
    FORWARD = 3
    FORWARD_RIGHT_25 = 4
    FORWARD_LEFT_25 = 5
    REACH_TARGET = 6
    SEARCH = 7
    TURN_RIGHT_45 = 8
    TURN_LEFT_45 = 9
    FORWARD_RIGHT_45 = 10
    FORWARD_LEFT_45 = 11


N_BEHAVIOURS = len(Behaviour)

# Signed turn angle (degrees, left > 0) of the turning behaviours.
_TURNS = {
    Behaviour.TURN_RIGHT_25: -25,
    Behaviour.TURN_LEFT_25: 25,
    Behaviour.TURN_RIGHT_45: -45,
    Behaviour.TURN_LEFT_45: 45,
}
_TURN_RAD = {b: math.radians(deg) for b, deg in _TURNS.items()}  # the same angles in radians, converted once
_ARCS = {
    Behaviour.FORWARD_RIGHT_25: -25,
    Behaviour.FORWARD_LEFT_25: 25,
    Behaviour.FORWARD_RIGHT_45: -45,
    Behaviour.FORWARD_LEFT_45: 45,
}
_NOT_PREEMPTIBLE = {Behaviour.REVERSE, *_TURNS}
_BY_INDEX = tuple(Behaviour)  # behaviour by index, a tuple lookup (calling the enum costs ~30 times more)
# The members the wheel commands compare with, read once (an attribute of the enum class costs ~0.1 µs a read).
_REVERSE, _FORWARD, _REACH = Behaviour.REVERSE, Behaviour.FORWARD, Behaviour.REACH_TARGET


@dataclass(frozen=True)
class BehaviourParams:
    """Speeds (fractions of the top wheel speed), durations (s) and tolerances of the behaviours.

    ``reach_*``, ``doorway_m`` and ``search_turn_deg`` are the primitive set's (module docstring);
    ``approach_*``, ``pass_speed_mps``, ``lateral_ok_m``, ``back_out_m`` and ``search_spin_rate``/``search_drive_s``
    the assisted set's.
    """

    forward_speed: float = 1.0
    forward_s: float = 1.0
    arc_speed_mps: float = 0.15
    arc_s: float = 1.0
    turn_speed: float = 0.3
    turn_tol_deg: float = 3.0
    turn_timeout_s: float = 3.0
    reverse_speed: float = 0.5
    reverse_s: float = 0.5
    reverse_stop_m: float = 0.04
    approach_m: float = 0.15
    approach_speed_mps: float = 0.15
    pass_speed_mps: float = 0.1
    lateral_ok_m: float = 0.015
    back_out_m: float = 0.035
    search_spin_rate: float = 1.5
    search_drive_s: float = 1.5
    reach_speed_mps: float = 0.15
    reach_gain: float = 2.0
    doorway_m: float = 0.15
    search_turn_deg: float = 360.0

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if value <= 0:
                raise ValueError(f"behaviour parameter {name} must be > 0, got {value!r}")
        for name in ("forward_speed", "turn_speed", "reverse_speed"):
            if getattr(self, name) > 1:
                raise ValueError(f"behaviour parameter {name} is a fraction of top speed, must be <= 1")


@dataclass(slots=True)
class BehaviourContext:
    """What a behaviour may use at one control step."""

    readings: Readings
    odom: np.ndarray  # (x, y, yaw)
    door: TrackedDoor | None
    time: float
    new_collision: bool = False
    sighting: DoorSighting | None = None  # the door seen in this scan, if any


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


class BehaviourRunner:
    """Runs one robot's current behaviour and applies the pre-emption rule."""

    def __init__(
        self,
        spec: RobotSpec,
        params: BehaviourParams | None = None,
        control_dt: float = 0.1,
        behaviour_set: str = "primitive",
    ) -> None:
        if behaviour_set not in BEHAVIOUR_SETS:
            raise ValueError(f"unknown behaviour set {behaviour_set!r}; valid: {', '.join(BEHAVIOUR_SETS)}")
        self.spec = spec
        self.params = params or BehaviourParams()
        self.control_dt = control_dt
        self.behaviour_set = behaviour_set
        self.current: Behaviour | None = None
        self.started_at = 0.0  # when the running behaviour started (identifies one run of it)
        self._turn_sign = 1.0  # the way the robot last turned (primitive search keeps turning that way)
        self.done = True
        self._start_t = 0.0
        self._start_yaw = 0.0
        self._phase = ""
        self._spun = 0.0
        self._dir = 1.0
        self._last_yaw = 0.0
        self._goal_yaw = 0.0
        # read at every turn's step: the spec's derived top turn rate and the tolerance in radians, once
        self._top_turn = self.params.turn_speed * spec.max_turn_rate
        self._turn_tol = math.radians(self.params.turn_tol_deg)

    @property
    def preemptible(self) -> bool:
        return self.done or self.current not in _NOT_PREEMPTIBLE

    def select(self, choice: int, ctx: BehaviourContext) -> Behaviour:
        """Apply the arbiter's choice under the pre-emption rule; returns the behaviour that will run."""
        if ctx.new_collision:
            self.done = True
        k = int(choice)
        b = _BY_INDEX[k] if 0 <= k < len(_BY_INDEX) else Behaviour(k)  # the enum's call raises for a bad index
        if self.done or (b != self.current and self.preemptible):
            self._start(b, ctx)
        return self.current  # type: ignore[return-value]

    def _start(self, b: Behaviour, ctx: BehaviourContext) -> None:
        self.current, self.done = b, False
        self.started_at = ctx.time
        self._start_t, self._start_yaw, self._last_yaw = ctx.time, ctx.odom[2], ctx.odom[2]
        self._phase, self._spun = "", 0.0
        self._dir = self._turn_sign  # primitive search: the way the robot last turned, fixed for the whole scan

    # ------------------------------------------------------------------ wheel commands
    def command(self, ctx: BehaviourContext) -> np.ndarray:
        """Wheel speeds (left, right) in rad/s for this control step; sets ``done`` when the behaviour ends."""
        b, P = self.current, self.params
        elapsed = ctx.time - self._start_t
        vmax = self.spec.max_wheel_speed
        if b is None:
            return np.zeros(2)
        last = elapsed + self.control_dt  # the time this step's command has run for at its end
        if b == _REVERSE:
            rear = _rear_sonar(ctx.readings) - self.spec.radius
            if rear < P.reverse_stop_m:
                self.done = True
                return np.zeros(2)
            self.done = last >= P.reverse_s - 1e-9
            return np.full(2, -P.reverse_speed * vmax)
        if b in _TURNS:
            return self._turn_to(_TURN_RAD[b], ctx, elapsed)
        if b == _FORWARD:
            self.done = last >= P.forward_s - 1e-9
            return np.full(2, P.forward_speed * vmax)
        if b in _ARCS:
            ang = math.radians(_ARCS[b])
            rate = ang / P.arc_s
            remaining = abs(ang) - abs(_wrap(ctx.odom[2] - self._start_yaw))
            if remaining <= abs(rate) * self.control_dt or last >= 2 * P.arc_s - 1e-9:
                self.done = True  # the last step turns only what is left
                rate = math.copysign(max(remaining, 0.0) / self.control_dt, ang)
            return self._unicycle(P.arc_speed_mps, rate)
        if self.behaviour_set == "primitive":
            if b == _REACH:
                return self._reach_primitive(ctx)
            return self._search_primitive(ctx)
        if b == _REACH and ctx.door is not None:
            return self._reach(ctx)
        return self._search(ctx, elapsed)

    def _unicycle(self, v: float, w: float) -> np.ndarray:
        """Wheel speeds for forward speed v (m/s) and turn rate w (rad/s), scaled down to the wheels' limit."""
        if abs(w) > 1e-9:
            self._turn_sign = math.copysign(1.0, w)
        r, half = self.spec.wheel_radius, self.spec.track / 2
        wl, wr = (v - w * half) / r, (v + w * half) / r
        peak = max(abs(wl), abs(wr))
        if peak > self.spec.max_wheel_speed:
            wl, wr = wl * self.spec.max_wheel_speed / peak, wr * self.spec.max_wheel_speed / peak
        return np.array([wl, wr])

    def _spin(self, rate: float) -> np.ndarray:
        return self._unicycle(0.0, rate)

    def _turn_to(self, angle: float, ctx: BehaviourContext, elapsed: float) -> np.ndarray:
        """Turn in place by ``angle`` from the start heading, slowing near the goal so as not to overshoot."""
        remaining = _wrap(self._start_yaw + angle - ctx.odom[2])
        if abs(remaining) <= self._turn_tol or elapsed >= self.params.turn_timeout_s:
            self.done = True
            return np.zeros(2)
        rate = math.copysign(min(self._top_turn, max(0.25, 4.0 * abs(remaining))), remaining)
        return self._spin(rate)

    def _steer(self, heading_err: float, v: float, spin_above: float = math.radians(30)) -> np.ndarray:
        """Turn in place if far off the wanted heading, else drive on an arc that corrects it."""
        if abs(heading_err) > spin_above:
            return self._spin(math.copysign(min(2.0, 3.0 * abs(heading_err)), heading_err))
        return self._unicycle(v * math.cos(heading_err), 3.0 * heading_err)

    def _reach(self, ctx: BehaviourContext) -> np.ndarray:
        """Approach point, align, drive along the door's axis (``docs/design.md``: aiming straight at the door
        from an oblique start jams the body on a post)."""
        P, door = self.params, ctx.door
        assert door is not None
        pose = ctx.odom
        along, lateral = door.local(pose)
        tangent = np.array([-door.normal[1], door.normal[0]])
        approach = door.centre - P.approach_m * door.normal
        if self._phase == "back":
            if along <= -P.approach_m:
                self._phase = ""
            else:  # reverse straight back, steering the tail towards the approach point
                rel = approach - pose[:2]
                err = _wrap(math.atan2(-rel[1], -rel[0]) - pose[2])
                return self._unicycle(-P.pass_speed_mps, -3.0 * err)
        near_frame = along > -P.approach_m * 0.6
        if near_frame and abs(lateral) > P.back_out_m and along < self.spec.radius:
            self._phase = "back"
            return self._unicycle(-P.pass_speed_mps, 0.0)
        if not near_frame and abs(lateral) > P.lateral_ok_m and self._phase != "pass":
            rel = approach - pose[:2]
            if float(np.hypot(*rel)) > 0.02:
                err = _wrap(math.atan2(rel[1], rel[0]) - pose[2])
                return self._steer(err, P.approach_speed_mps)
        self._phase = "pass"
        want = door.normal - np.clip(6.0 * lateral, -0.8, 0.8) * tangent
        err = _wrap(math.atan2(want[1], want[0]) - pose[2])
        return self._steer(err, P.pass_speed_mps, spin_above=math.radians(20))

    # ------------------------------------------------------------------ the primitive set
    def _reach_primitive(self, ctx: BehaviourContext) -> np.ndarray:
        """Forward, turning at ``reach_gain`` × μ towards the recognised door (paper eq. 7)."""
        P, door = self.params, ctx.door
        if door is None:
            return self._unicycle(P.reach_speed_mps, 0.0)
        bearing, dist = door.bearing_distance(ctx.odom)
        mu = bearing
        s = ctx.sighting
        if s is not None and _sighting_is(s, door, ctx.odom):
            mu = s.mu  # eq. 7 on this scan's posts
        if abs(mu) > math.pi / 2 and dist < P.doorway_m:
            return self._unicycle(P.reach_speed_mps, 0.0)  # in the doorway: the centre is behind, keep going
        return self._unicycle(P.reach_speed_mps, P.reach_gain * mu)

    def _search_primitive(self, ctx: BehaviourContext) -> np.ndarray:
        """Turn in place up to ``search_turn_deg`` so the laser sweeps the room, then end."""
        P = self.params
        self._spun += abs(_wrap(ctx.odom[2] - self._last_yaw))
        self._last_yaw = ctx.odom[2]
        rate = P.turn_speed * self.spec.max_turn_rate
        left = math.radians(P.search_turn_deg) - self._spun
        if left <= rate * self.control_dt:
            self.done = True
            rate = max(left, 0.0) / self.control_dt
        return self._spin(self._dir * rate)

    # ------------------------------------------------------------------ the assisted set
    def _search(self, ctx: BehaviourContext, elapsed: float) -> np.ndarray:
        """Spin up to 180° looking for the door, then head for the most open direction."""
        P = self.params
        if self._phase == "":
            self._spun += abs(_wrap(ctx.odom[2] - self._last_yaw))
            self._last_yaw = ctx.odom[2]
            if self._spun < math.pi:
                return self._spin(P.search_spin_rate)
            k = _widest_opening(ctx.readings.laser, ctx.readings.laser_angles, self.spec.radius)
            self._goal_yaw = ctx.odom[2] + float(ctx.readings.laser_angles[k])
            self._phase, self._start_t = "drive", ctx.time
            elapsed = 0.0
        if elapsed + self.control_dt >= P.search_drive_s - 1e-9:
            self.done = True
        err = _wrap(self._goal_yaw - ctx.odom[2])
        return self._steer(err, self.spec.max_speed * 0.75)


def _widest_opening(laser: np.ndarray, angles: np.ndarray, radius: float, reach: float = 0.5) -> int:
    """The beam to head for: the one whose clear distance, taken as the least reading over a window as wide as
    the body at ``reach`` metres, is largest (a single long beam through a gap narrower than the body is not a
    way out)."""
    step = float(angles[1] - angles[0])
    half = max(1, math.ceil(math.atan2(radius * 1.2, reach) / step))
    padded = np.pad(laser, half, mode="edge")
    clear = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1).min(axis=1)
    return int(np.argmax(clear))


def _sighting_is(s: DoorSighting, door: TrackedDoor, pose, agree_m: float = 0.06) -> bool:
    """Whether a sighting (robot frame) is the tracked door (odometry frame)."""
    c, sn = math.cos(pose[2]), math.sin(pose[2])
    mx, my = (s.left[0] + s.right[0]) / 2, (s.left[1] + s.right[1]) / 2
    return math.hypot(pose[0] + c * mx - sn * my - door.cx, pose[1] + sn * mx + c * my - door.cy) <= agree_m


def _rear_sonar(readings: Readings) -> float:
    """The nearest reading of the sonar transducers facing backwards (:func:`~..sim.sensors.rear_transducers`)."""
    idx = _rear(readings.sonar.size)
    return float(readings.sonar[idx].min()) if idx.size else math.inf


@functools.lru_cache(maxsize=8)
def _rear(count: int) -> np.ndarray:
    """:func:`~..sim.sensors.rear_transducers` of a ring of ``count``, computed once per count (read-only)."""
    idx = rear_transducers(count)
    idx.flags.writeable = False
    return idx
