"""Start options for a curriculum: where the robots of an episode start, instead of the scenario's own starts.

``start`` (a constructor keyword, or ``reset(options={"start": ...})`` for one episode):

- ``None`` or ``"scenario"``: the scenario's starts (region B for the paper's enclosure), as ``immunav run``;
- ``"anywhere"``: uniform over the free floor of the arena, outside every goal region;
- ``(d_min, d_max)``: as ``"anywhere"`` with the true distance from the robot's centre to the nearest door's
  centre within ``[d_min, d_max]`` metres (a curriculum starts near the door and widens the range).

Poses are drawn from the episode's seed (a stream of its own, so the arena and the noise are those of the same
seed with the scenario's starts), clear of walls and of each other by the scenario's ``start_clearance``, with
any heading. A range that no free point satisfies is an error after a bounded number of draws.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..sim.geometry import Arena

__all__ = ["START_OPTIONS", "check_start", "checked_poses", "draw_starts"]

START_OPTIONS = ("scenario", "anywhere")
_DRAWS = 20_000  # per robot, before a start option is declared impossible


def check_start(start: Any) -> str | tuple[float, float] | None:
    """``start`` normalised: None (the scenario's), ``"anywhere"``, or a ``(d_min, d_max)`` pair of floats."""
    if start is None or start == "scenario":
        return None
    if isinstance(start, str):
        if start not in START_OPTIONS:
            raise ValueError(f"start must be 'scenario', 'anywhere' or (d_min, d_max) in metres, got {start!r}")
        return start
    if not isinstance(start, Sequence) or len(start) != 2:
        raise ValueError(f"start must be 'scenario', 'anywhere' or (d_min, d_max) in metres, got {start!r}")
    try:
        lo, hi = float(start[0]), float(start[1])
    except (TypeError, ValueError):
        raise ValueError(f"start distances must be numbers, got {start!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi <= 100):
        raise ValueError(f"start distances must satisfy 0 <= d_min <= d_max <= 100 m, got {start!r}")
    return (lo, hi)


def door_distance(arena: Arena, x: float, y: float) -> float:
    """True distance from (x, y) to the nearest door's centre (inf for an arena without doors)."""
    return min((math.hypot(x - cx, y - cy) for cx, cy, *_ in arena.doors), default=math.inf)


def draw_starts(
    arena: Arena, start: str | tuple[float, float], rng: np.random.Generator, n: int, radius: float, gap: float
) -> np.ndarray:
    """``n`` start poses (x, y, yaw) for a normalised ``start`` option other than the scenario's."""
    b = arena.bounds
    poses: list[tuple[float, float, float]] = []
    for k in range(n):
        for _ in range(_DRAWS):
            x, y = float(rng.uniform(b.xmin, b.xmax)), float(rng.uniform(b.ymin, b.ymax))
            if arena.clearance(x, y) < radius + gap or any(g.contains(x, y) for g in arena.goals):
                continue
            if isinstance(start, tuple) and not start[0] <= door_distance(arena, x, y) <= start[1]:
                continue
            if any(math.hypot(x - px, y - py) < 2 * radius + gap for px, py, _ in poses):
                continue
            poses.append((x, y, float(rng.uniform(-math.pi, math.pi))))
            break
        else:
            raise ValueError(f"no free start for robot {k} with start={start!r} after {_DRAWS} draws")
    return np.array(poses, dtype=float)


def checked_poses(poses: Any, agents: Sequence[str], arena: Arena, radius: float) -> np.ndarray:
    """``start_poses`` (one ``(x, y, yaw)`` per agent of ``agents``, in order, or a dict by agent) as an (N, 3)
    array, each robot inside the arena, clear of walls and of each other; anything else is a ``ValueError``."""
    n = len(agents)
    if isinstance(poses, Mapping):
        extra = sorted(set(poses) - set(agents))
        missing = [a for a in agents if a not in poses]
        if extra or missing:
            raise ValueError(f"start_poses needs one pose per agent of {list(agents)}; got {sorted(poses)}")
        poses = [poses[a] for a in agents]
    try:
        arr = np.asarray(poses, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"start_poses must be {n} poses (x, y, yaw), got {poses!r}") from None
    if n == 1 and arr.shape == (3,):
        arr = arr[None]
    if arr.shape != (n, 3) or not np.isfinite(arr).all():
        raise ValueError(f"start_poses must be {n} finite poses (x, y, yaw), got {arr.tolist()!r}")
    b = arena.bounds
    for k, (x, y, _yaw) in enumerate(arr):
        if not (b.xmin <= x <= b.xmax and b.ymin <= y <= b.ymax):
            raise ValueError(f"start_poses[{k}] = ({x}, {y}) is outside the arena's bounds {b}")
        if arena.clearance(x, y) < radius:
            raise ValueError(f"start_poses[{k}] = ({x}, {y}) overlaps a wall (the robot's radius is {radius} m)")
        for j in range(k):
            if math.hypot(x - arr[j, 0], y - arr[j, 1]) < 2 * radius:
                raise ValueError(f"start_poses[{k}] and start_poses[{j}] overlap (robots are {2 * radius} m wide)")
    return arr
