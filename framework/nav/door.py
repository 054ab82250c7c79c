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
from dataclasses import dataclass

import numpy as np

from ..sim.kernels import door_candidates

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


@dataclass(frozen=True)
class DoorSighting:
    """One door seen in one scan, in the robot's frame (x ahead, y to the left)."""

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


def detect_doors(
    ranges: np.ndarray,
    angles: np.ndarray,
    width: float = 0.22,
    tol: float = DOOR_TOL,
    jump: float = 0.12,
    margin: float = 0.05,
    bias_k: float = DOOR_BIAS_K,
) -> list[DoorSighting]:
    """All gaps in one laser scan whose width (eq. 3) is within ``tol`` of ``width`` plus the expected
    overshoot ``bias_k · h · Δθ`` (see the module docstring), nearest first.

    ``ranges`` and ``angles`` run right to left; ``jump`` is the least change between adjacent beams that marks
    a post; ``margin`` how far beyond both posts the beams between them must reach.
    """
    r = np.asarray(ranges, dtype=float)
    step = abs(float(angles[1] - angles[0])) if len(angles) > 1 else 0.0
    out: list[DoorSighting] = []
    # Each rising jump paired with the first falling jump after it, beams between reaching beyond both posts.
    for i, j in door_candidates(r, jump, margin).tolist():
        y, x = float(r[i]), float(r[j])
        theta = float(angles[j] - angles[i])
        if x <= 0 or y <= 0:
            continue
        d = door_width(x, y, theta)
        h = door_distance(x, y, d)
        if h <= 1e-6 or abs(d - width - bias_k * h * step) > tol:
            continue
        om = angle_omega(x, h, d)
        aj, ai = float(angles[j]), float(angles[i])
        left = (x * math.cos(aj), x * math.sin(aj))
        right = (y * math.cos(ai), y * math.sin(ai))
        out.append(DoorSighting(d, h, om, heading_deviation(aj, om), left, right, j, i))
    out.sort(key=lambda s: s.h)
    return out


@dataclass(frozen=True)
class TrackedDoor:
    """A recognised door in the odometry frame: its centre, the unit normal pointing through it, its width."""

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
        sightings = detect_doors(ranges, angles, self.width, self.tol, bias_k=self.bias_k)
        self.last_sighting = sightings[0] if sightings else None
        ref = self.door or self._candidate
        match = None
        seen = [self._to_odom(s, pose, t) for s in sightings]
        if self.passed:
            seen = [d for d in seen if all(math.hypot(d.cx - p.cx, d.cy - p.cy) > self.agree_m for p in self.passed)]
        if seen:
            if ref is not None:
                dist = [math.hypot(d.cx - ref.cx, d.cy - ref.cy) for d in seen]
                k = min(range(len(dist)), key=dist.__getitem__)
                match = seen[k] if dist[k] <= self.agree_m else None
            if match is None and self.door is None:
                self._candidate, self._streak = seen[0], 1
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
    def _to_odom(s: DoorSighting, pose, t: float) -> TrackedDoor:
        c, sn = math.cos(pose[2]), math.sin(pose[2])
        lx, ly = pose[0] + c * s.left[0] - sn * s.left[1], pose[1] + sn * s.left[0] + c * s.left[1]
        rx, ry = pose[0] + c * s.right[0] - sn * s.right[1], pose[1] + sn * s.right[0] + c * s.right[1]
        cx, cy = (lx + rx) / 2, (ly + ry) / 2
        tx, ty = lx - rx, ly - ry
        norm = max(math.hypot(tx, ty), 1e-9)
        nx, ny = ty / norm, -tx / norm
        if nx * (cx - pose[0]) + ny * (cy - pose[1]) < 0:
            nx, ny = -nx, -ny
        return TrackedDoor(cx, cy, nx, ny, s.d, t)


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
