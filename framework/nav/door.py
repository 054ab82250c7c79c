"""Finding the door in a laser scan (paper §2.1, eqs. 3–8), and tracking it between scans.

A door of known width shows in a scan as a *near → far → near* pattern: a sharp jump up where a beam passes the
right door post, beams that reach beyond both posts, and a sharp jump down at the left post. With x the left
post's reading, y the right post's and θ the angle between those two beams:

- eq. 3: the opening's width ``d = sqrt(x² + y² − 2xy cos θ)`` (law of cosines);
- eqs. 4–6: the distance to the door's centre, the median of that triangle, ``h = sqrt(x²/2 + y²/2 − d²/4)``;
- eq. 5: ``cos φ = (x² + d² − y²) / (2xd)``, the angle at the left post;
- eq. 8: ``cos ω = (x² + h² − (d/2)²) / (2xh)``, the angle between the left beam and the line to the centre;
- eq. 7: the heading correction ``μ = (γ − 180°) × 0.5 − ω``. The paper's laser has 361 beams at 0.5° over
  180°, so ``(γ − 180) × 0.5`` is the bearing of beam index γ (the left post's jump) relative to the heading.
  We write it for any layout as ``μ = bearing(left post) − ω``: the bearing of the door's centre.

A region is a door when ``|d − (width + bias_k · h · Δθ)| ≤ tol``, Δθ the angle between adjacent beams. The
estimate's error is one-sided: the two posts' beams are the last ones that still hit the wall, so each lies up to
one beam's arc (h · Δθ) outside the true edge and d reads long, the more so the farther the door. Measured with
the default laser (σ 0.005 m) over 600 scans from region B per gap, d − width averaged +0.6 h·Δθ with a residual
spread (1–99 %) of about ±0.012 m, for 181 and 361 beams alike (``docs/idiotypic.md`` §4): so the band is centred on
the expected overshoot (``bias_k`` = 0.6) with half-width ``tol`` = 0.02 m, which accepts a 0.22 m door in
≥ 99 % of scans and rejects 0.18 m and 0.26 m gaps in ≥ 99 %. Two filters keep false doors out (``docs/design.md``):
every beam between the posts must reach beyond both posts by ``margin`` (walls seen at a grazing angle jump
too), and the tracker accepts a door only after ``confirm`` consistent scans and forgets it after a contact,
after ``forget_s`` unseen, or once the robot is through it; a door it has been through is remembered, and
sightings of it from the far side are ignored (so a robot in the second of two rooms does not turn back).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..sim.lazy_kernels import kernels as _k

__all__ = [
    "DOOR_TOL",
    "DOOR_BIAS_K",
    "door_width",
    "door_distance",
    "angle_phi",
    "angle_omega",
    "heading_deviation",
    "DoorSighting",
    "detect_doors",
    "DoorTracker",
    "TrackedDoor",
    "DoorTrackers",
]


def door_width(x: float, y: float, theta: float) -> float:
    """Paper eq. 3: the width of the gap between two beams of lengths x, y separated by angle theta (rad)."""
    return math.sqrt(max(x * x + y * y - 2.0 * x * y * math.cos(theta), 0.0))


def door_distance(x: float, y: float, d: float) -> float:
    """Paper eq. 6: distance from the sensor to the gap's centre (the median h of the triangle x, y, d)."""
    return math.sqrt(max(x * x / 2.0 + y * y / 2.0 - d * d / 4.0, 0.0))


def angle_phi(x: float, y: float, d: float) -> float:
    """Paper eq. 5: the triangle's angle at the left post, radians."""
    return math.acos(_clip((x * x + d * d - y * y) / (2.0 * x * d)))


def angle_omega(x: float, h: float, d: float) -> float:
    """Paper eq. 8: the angle between the left beam x and the line h to the gap's centre, radians."""
    return math.acos(_clip((x * x + h * h - (d / 2.0) ** 2) / (2.0 * x * h)))


def heading_deviation(left_bearing: float, omega: float) -> float:
    """Paper eq. 7, generalised: bearing of the door's centre relative to the heading, radians (left > 0)."""
    return left_bearing - omega


def _clip(c: float) -> float:
    return min(1.0, max(-1.0, c))


class DoorSighting(NamedTuple):
    """One door seen in one scan, in the robot's frame (x ahead, y to the left). Immutable; a named tuple because
    one is made at nearly every control step (a frozen dataclass costs three times as much to build)."""

    d: float  # estimated width (eq. 3)
    h: float  # distance to the centre (eq. 6)
    omega: float  # eq. 8
    mu: float  # bearing of the centre (eq. 7)
    left: tuple[float, float]  # the left post's point
    right: tuple[float, float]  # the right post's point
    left_index: int
    right_index: int


DOOR_TOL = 0.02  # m, half-width of the acceptance band (see the module docstring)
DOOR_BIAS_K = 0.6  # expected overshoot of eq. 3, in beam arcs at the door's distance
DOOR_JUMP = 0.12  # m, the least change between adjacent beams that marks a post
DOOR_MARGIN = 0.05  # m, how far beyond both posts the beams between them must reach


def detect_doors(
    ranges: np.ndarray,
    angles: np.ndarray,
    width: float = 0.22,
    tol: float = DOOR_TOL,
    jump: float = DOOR_JUMP,
    margin: float = DOOR_MARGIN,
    bias_k: float = DOOR_BIAS_K,
) -> list[DoorSighting]:
    """All gaps in one laser scan whose width (eq. 3) is within ``tol`` of ``width`` plus the expected
    overshoot ``bias_k · h · Δθ`` (see the module docstring), nearest first.

    ``ranges`` and ``angles`` run right to left; ``jump`` is the least change between adjacent beams that marks
    a post; ``margin`` how far beyond both posts the beams between them must reach.
    """
    rows = _sightings(ranges, angles, width, tol, jump, margin, bias_k, (0.0, 0.0, 0.0))
    return [_sighting(row) for row in rows.tolist()]


def _sightings(ranges, angles, width, tol, jump, margin, bias_k, pose) -> np.ndarray:
    """:func:`~immunav.framework.sim.kernels.door_sightings` on float64 arrays of one length (any sequences in)."""
    r, a = np.asarray(ranges, dtype=float), np.asarray(angles, dtype=float)
    if r.shape != a.shape or r.ndim != 1:
        raise ValueError(f"ranges and angles must be 1-D and of one length, got shapes {r.shape} and {a.shape}")
    return _k.door_sightings(r, a, width, tol, jump, margin, bias_k, float(pose[0]), float(pose[1]), float(pose[2]))


def _sighting(row: list[float]) -> DoorSighting:
    """A :class:`DoorSighting` from one row of :func:`~immunav.framework.sim.kernels.door_sightings`."""
    d, h = row[0], row[1]
    om = angle_omega(row[2], h, d)
    return DoorSighting(
        d, h, om, heading_deviation(row[3], om), (row[4], row[5]), (row[6], row[7]), int(row[8]), int(row[9])
    )


class TrackedDoor(NamedTuple):
    """A recognised door in the odometry frame: its centre, the unit normal pointing through it, its width.
    Immutable (a named tuple, as :class:`DoorSighting`)."""

    cx: float
    cy: float
    nx: float
    ny: float
    width: float
    last_seen: float

    @property
    def centre(self) -> np.ndarray:
        return np.array([self.cx, self.cy])

    @property
    def normal(self) -> np.ndarray:
        return np.array([self.nx, self.ny])

    def local(self, pose) -> tuple[float, float]:
        """(along, lateral) of a pose relative to the door: along < 0 before the door, lateral to its left."""
        rx, ry = pose[0] - self.cx, pose[1] - self.cy
        return rx * self.nx + ry * self.ny, -rx * self.ny + ry * self.nx

    def distance(self, pose) -> float:
        """Distance from a pose to the door's centre (the second half of :meth:`bearing_distance`)."""
        return math.hypot(self.cx - pose[0], self.cy - pose[1])

    def bearing_distance(self, pose) -> tuple[float, float]:
        """Bearing (rad, relative to the heading) and distance from a pose to the door's centre."""
        rx, ry = self.cx - pose[0], self.cy - pose[1]
        b = math.atan2(ry, rx) - pose[2]
        return math.atan2(math.sin(b), math.cos(b)), math.hypot(rx, ry)


class DoorTracker:
    """Turns per-scan sightings into a recognised door held in the odometry frame."""

    def __init__(
        self,
        width: float = 0.22,
        tol: float = DOOR_TOL,
        confirm: int = 3,
        agree_m: float = 0.06,
        forget_s: float = 4.0,
        passed_m: float = 0.1,
        bias_k: float = DOOR_BIAS_K,
    ) -> None:
        self.width, self.tol, self.confirm, self.bias_k = width, tol, confirm, bias_k
        self.agree_m, self.forget_s, self.passed_m = agree_m, forget_s, passed_m
        self.door: TrackedDoor | None = None
        self._candidate: TrackedDoor | None = None
        self._streak = 0
        self.last_sighting: DoorSighting | None = None
        self.passed: list[TrackedDoor] = []  # doors gone through; seen again from the far side, they are ignored

    def reset(self) -> None:
        """Forget every door, recognised, candidate and passed."""
        self.forget()
        self.last_sighting = None
        self.passed = []

    @property
    def known(self) -> bool:
        return self.door is not None

    def forget(self) -> None:
        self.door, self._candidate, self._streak = None, None, 0

    def update(
        self, pose, ranges: np.ndarray, angles: np.ndarray, t: float, new_collision: bool = False
    ) -> TrackedDoor | None:
        """Feed one scan taken at odometry ``pose``; returns the recognised door, if any."""
        if new_collision:
            self.forget()
        # One compiled call: the sightings (nearest first) and their posts in the odometry frame.
        rows = _sightings(ranges, angles, self.width, self.tol, DOOR_JUMP, DOOR_MARGIN, self.bias_k, pose)
        seen = rows.tolist()
        self.last_sighting = _sighting(seen[0]) if seen else None
        if self.passed:
            seen = [
                row
                for row in seen
                if all(math.hypot(row[10] - p.cx, row[11] - p.cy) > self.agree_m for p in self.passed)
            ]
        if seen:
            ref = self.door or self._candidate
            match = None
            if ref is not None:
                dist = [math.hypot(row[10] - ref.cx, row[11] - ref.cy) for row in seen]
                k = dist.index(min(dist))  # the first of the nearest
                match = self._to_odom(seen[k], pose, t) if dist[k] <= self.agree_m else None
            if match is None and self.door is None:
                self._candidate, self._streak = self._to_odom(seen[0], pose, t), 1
            elif match is not None:
                if self.door is not None:
                    self.door = _blend(self.door, match)
                elif self._candidate is not None:
                    self._candidate = _blend(self._candidate, match)
                    self._streak += 1
        elif self.door is None:
            self._candidate, self._streak = None, 0
        if self.door is None and self._candidate is not None and self._streak >= self.confirm:
            self.door = self._candidate
        if self.door is not None:
            along, _ = self.door.local(pose)
            if along > self.passed_m:
                self.passed.append(self.door)
                self.forget()
            elif t - self.door.last_seen > self.forget_s:
                self.forget()
        return self.door

    @staticmethod
    def _to_odom(row: list[float], pose, t: float) -> TrackedDoor:
        """A sighting's row (posts already in the odometry frame) as a door: centre, unit normal away from
        ``pose``, width."""
        cx, cy, tx, ty = row[10], row[11], row[12], row[13]
        norm = max(math.hypot(tx, ty), 1e-9)
        nx, ny = ty / norm, -tx / norm
        if nx * (cx - pose[0]) + ny * (cy - pose[1]) < 0:
            nx, ny = -nx, -ny
        return TrackedDoor(cx, cy, nx, ny, row[0], t)


def _blend(old: TrackedDoor, new: TrackedDoor, alpha: float = 0.5) -> TrackedDoor:
    """Average a new sighting into a held estimate (exponential smoothing against sensor noise)."""
    sign = 1.0 if new.nx * old.nx + new.ny * old.ny >= 0 else -1.0  # seen from the doorway it can flip
    nx = (1 - alpha) * old.nx + alpha * sign * new.nx
    ny = (1 - alpha) * old.ny + alpha * sign * new.ny
    norm = max(math.hypot(nx, ny), 1e-9)
    return TrackedDoor(
        (1 - alpha) * old.cx + alpha * new.cx,
        (1 - alpha) * old.cy + alpha * new.cy,
        nx / norm,
        ny / norm,
        (1 - alpha) * old.width + alpha * new.width,
        new.last_seen,
    )


class DoorTrackers:
    """The door trackers of ``n`` robots, each fed its scan in one compiled call per step
    (:func:`~immunav.framework.sim.kernels.track_doors`); robot i's estimate is exactly the one a
    :class:`DoorTracker` fed robot i's scans would hold (tested bit for bit). The simulation's own."""

    def __init__(
        self,
        n: int,
        width: float = 0.22,
        tol: float = DOOR_TOL,
        confirm: int = 3,
        agree_m: float = 0.06,
        forget_s: float = 4.0,
        passed_m: float = 0.1,
        bias_k: float = DOOR_BIAS_K,
    ) -> None:
        self.params = np.array([width, tol, DOOR_JUMP, DOOR_MARGIN, bias_k, confirm, agree_m, forget_s, passed_m])
        self.state = np.zeros((n, 5), dtype=np.int64)  # has door, has candidate, streak, passed, has sighting
        self.door = np.zeros((n, 6))  # cx, cy, nx, ny, width, last seen
        self.cand = np.zeros((n, 6))
        self.passed = np.zeros((n, 2, 6))
        self.sight = np.zeros((n, 10))

    def update(self, idx: np.ndarray, lasers: np.ndarray, angles: np.ndarray, odoms: np.ndarray, t: float,
               new_collision: np.ndarray) -> None:  # fmt: skip
        """Feed robot ``i = idx[a]`` the scan ``lasers[a]`` taken at odometry ``odoms[i]``, for every a."""
        self.passed = _k.track_doors(idx, lasers, angles, odoms, t, new_collision, self.params, self.state,
                                     self.door, self.cand, self.passed, self.sight)  # fmt: skip

    def door_of(self, i: int) -> TrackedDoor | None:
        """Robot i's recognised door, if any."""
        return TrackedDoor(*self.door[i].tolist()) if self.state[i, 0] else None

    def sighting(self, i: int) -> DoorSighting | None:
        """The nearest door robot i saw in its last scan, if any (:attr:`DoorTracker.last_sighting`)."""
        return _sighting(self.sight[i].tolist()) if self.state[i, 4] else None

    @staticmethod
    def door_and_sighting(state: list[int], door: list[float], sight: list[float]) -> tuple:
        """:meth:`door_of` and :meth:`sighting` of a robot whose rows of :attr:`state`, :attr:`door` and
        :attr:`sight` are these lists (for many robots' rows read at once)."""
        return (TrackedDoor(*door) if state[0] else None), (_sighting(sight) if state[4] else None)

    def passed_doors(self, i: int) -> list[TrackedDoor]:
        """The doors robot i has gone through, in order (:attr:`DoorTracker.passed`)."""
        return [TrackedDoor(*row) for row in self.passed[i, : self.state[i, 3]].tolist()]
