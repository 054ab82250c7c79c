"""Procedural families: rooms whose layout is drawn from the episode's seed, for generalisation and training.

- ``random-room-v0``: a room ``min_side``–``max_side`` m a side (0.7–1.5 m by default, width and depth drawn
  apart), walls 0.5 m high and 0.02 m thick, one door of ``door_width`` (0.22 m) in a random wall at a random
  offset (at least 0.02 m of wall beside it), ``min_obstacles``–``max_obstacles`` (0–8) upright boxes and
  cylinders 0.06–0.12 m across, none within ``door_clear_m`` (0.3 m) of the door. The robots start in the half of
  the room away from the door; a robot has passed when its whole body is beyond the door's wall.
- ``maze-v0``: a grid of ``rows`` × ``cols`` cells (3 × 3) of ``cell_m`` (0.5 m), its passages a spanning tree
  drawn from the seed (a randomised depth-first search, so every cell is reachable), the robots starting in the
  south-west cell, the exit a ``door_width`` opening in the north wall of a top-row cell drawn from the seed.
  Passages between cells are a whole cell wide, so the only door-sized gap is the exit.

A layout is kept only if a robot can do the task in it (:func:`immunav.framework.impassable`: no door narrower
than the body plus 0.02 m, every start connected to the goal through free space wide enough for the body);
otherwise the family redraws from the same generator, and after ``max_tries`` it raises rather than hand out an
impassable room. So one seed always gives one layout, and every layout is solvable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from immunav.framework import Arena, Box, Cylinder, Rect, RobotSpec, Scenario, ScenarioError, enclosure_walls
from immunav.framework.plugins.scenario import impassable, min_door_width
from immunav.framework.validation import bounded_int

__all__ = ["RandomRoom", "RandomRoomConfig", "Maze", "MazeConfig"]

_SIDES = ("north", "south", "east", "west")
_THROUGH = {"north": math.pi / 2, "south": -math.pi / 2, "east": 0.0, "west": math.pi}


def _check_common(door_width: float, wall_height: float, wall_thickness: float, max_tries: int) -> None:
    if not (isinstance(door_width, (int, float)) and math.isfinite(door_width) and door_width >= min_door_width()):
        raise ValueError(
            f"door_width must be at least {min_door_width():g} m (the robot's diameter plus 0.02 m), got {door_width!r}"
        )
    if not (0 < wall_height <= 5 and 0 < wall_thickness <= 0.5):
        raise ValueError(
            f"need 0 < wall_height <= 5 m and 0 < wall_thickness <= 0.5 m, got {wall_height}, {wall_thickness}"
        )
    bounded_int(max_tries, "max_tries", minimum=1, maximum=10_000)


@dataclass(frozen=True)
class RandomRoomConfig:
    """The ranges a room is drawn from (metres; counts)."""

    min_side: float = 0.7
    max_side: float = 1.5
    min_obstacles: int = 0
    max_obstacles: int = 8
    min_size: float = 0.06
    max_size: float = 0.12
    door_width: float = 0.22
    door_clear_m: float = 0.3
    wall_height: float = 0.5
    wall_thickness: float = 0.02
    max_tries: int = 200

    def __post_init__(self) -> None:
        _check_common(self.door_width, self.wall_height, self.wall_thickness, self.max_tries)
        if not (self.door_width + 0.1 <= self.min_side <= self.max_side <= 5.0):
            raise ValueError(
                f"need door_width + 0.1 <= min_side <= max_side <= 5 m, got min_side={self.min_side}, "
                f"max_side={self.max_side} (door_width {self.door_width})"
            )
        for name in ("min_obstacles", "max_obstacles"):
            bounded_int(getattr(self, name), name, minimum=0, maximum=50)
        if self.min_obstacles > self.max_obstacles:
            raise ValueError(f"need min_obstacles <= max_obstacles, got {self.min_obstacles} > {self.max_obstacles}")
        if not 0 < self.min_size <= self.max_size <= 0.5:
            raise ValueError(f"need 0 < min_size <= max_size <= 0.5 m, got {self.min_size}, {self.max_size}")
        if not 0 <= self.door_clear_m <= 5:
            raise ValueError(f"door_clear_m must be in [0, 5] m, got {self.door_clear_m}")


class _Family(Scenario):
    """A seeded layout (:meth:`_draw`), redrawn from the same generator until a robot can do the task in it."""

    plugin_id: str = ""

    def __init__(self, config: object = None) -> None:
        super().__init__(config)
        self.door_width = self.config.door_width

    def make_arena(self, rng: np.random.Generator) -> Arena:
        tries = self.config.max_tries
        last: list[str] = []
        for _ in range(tries):
            arena = self._draw(rng)
            last = impassable(arena, RobotSpec().radius, start_clearance=self.start_clearance)
            if not last:
                return arena
        raise ScenarioError(f"{self.plugin_id}: no solvable layout in {tries} draws ({last[0]}); widen the options")

    def _draw(self, rng: np.random.Generator) -> Arena:
        raise NotImplementedError


def _side_layout(
    side: str, offset: float, hw: float, hd: float, t: float
) -> tuple[tuple[float, float], Rect, Rect, Rect]:
    """For a door at ``offset`` in wall ``side`` of a room of half-sizes ``hw`` × ``hd``: the door's centre, the
    goal beyond it, the start region (the half of the room away from the door) and the arena's bounds."""
    far = 10.0
    return {
        "north": (
            (offset, hd + t / 2),
            Rect(-hw - far, hd + t, hw + far, hd + t + far),
            Rect(-hw, -hd, hw, 0.0),
            Rect(-hw - t, -hd - t, hw + t, hd + t + 0.5),
        ),
        "south": (
            (offset, -hd - t / 2),
            Rect(-hw - far, -hd - t - far, hw + far, -hd - t),
            Rect(-hw, 0.0, hw, hd),
            Rect(-hw - t, -hd - t - 0.5, hw + t, hd + t),
        ),
        "east": (
            (hw + t / 2, offset),
            Rect(hw + t, -hd - far, hw + t + far, hd + far),
            Rect(-hw, -hd, 0.0, hd),
            Rect(-hw - t, -hd - t, hw + t + 0.5, hd + t),
        ),
        "west": (
            (-hw - t / 2, offset),
            Rect(-hw - t - far, -hd - far, -hw - t, hd + far),
            Rect(0.0, -hd, hw, hd),
            Rect(-hw - t - 0.5, -hd - t, hw + t, hd + t),
        ),
    }[side]


class RandomRoom(_Family):
    """A room of random size with one door in a random wall and random obstacles, always solvable."""

    Config = RandomRoomConfig
    description = "A seeded room 0.7-1.5 m a side, one door in a random wall, 0-8 random obstacles, always solvable."
    version = 0
    time_limit = 1000.0
    max_robots = 4
    plugin_id = "random-room-v0"

    def _draw(self, rng: np.random.Generator) -> Arena:
        c = self.config
        t, h = c.wall_thickness, c.wall_height
        w, d = (float(v) for v in rng.uniform(c.min_side, c.max_side, 2))
        side = _SIDES[int(rng.integers(4))]
        length = w if side in ("north", "south") else d
        room = length / 2 - c.door_width / 2 - 0.02
        offset = float(rng.uniform(-room, room))
        walls = enclosure_walls(w, d, thickness=t, height=h, doors={side: [(offset, c.door_width)]})
        hw, hd = w / 2, d / 2
        door_xy, goal, start, bounds = _side_layout(side, offset, hw, hd, t)
        boxes: list[Box] = []
        cylinders: list[Cylinder] = []
        n = int(rng.integers(c.min_obstacles, c.max_obstacles + 1))
        for k in range(n):
            size = float(rng.uniform(c.min_size, c.max_size))
            for _attempt in range(100):
                x = float(rng.uniform(-hw + size / 2, hw - size / 2))
                y = float(rng.uniform(-hd + size / 2, hd - size / 2))
                if math.hypot(x - door_xy[0], y - door_xy[1]) >= c.door_clear_m + size / 2:
                    break
            else:
                continue  # a small room may have no place far enough from the door: one obstacle fewer
            if rng.random() < 0.5:
                cylinders.append(Cylinder(f"obstacle_{k}", x, y, size / 2, h, "obstacle"))
            else:
                depth = float(rng.uniform(c.min_size, c.max_size))
                boxes.append(Box(f"obstacle_{k}", x, y, size / 2, depth / 2, h, "obstacle"))
        return Arena(
            boxes=(*walls, *boxes),
            cylinders=tuple(cylinders),
            start_regions=(start,),
            goals=(goal,),
            doors=((door_xy[0], door_xy[1], c.door_width, _THROUGH[side]),),
            bounds=bounds,
        )


@dataclass(frozen=True)
class MazeConfig:
    """The grid (cells), each cell's side, the exit's width and the walls (metres)."""

    rows: int = 3
    cols: int = 3
    cell_m: float = 0.5
    door_width: float = 0.22
    wall_height: float = 0.5
    wall_thickness: float = 0.02
    max_tries: int = 20

    def __post_init__(self) -> None:
        _check_common(self.door_width, self.wall_height, self.wall_thickness, self.max_tries)
        for name in ("rows", "cols"):
            bounded_int(getattr(self, name), name, minimum=1, maximum=12)
        if self.rows * self.cols < 2:
            raise ValueError(f"a maze needs at least 2 cells, got {self.rows} x {self.cols}")
        if not self.door_width + 0.1 <= self.cell_m <= 3.0:
            raise ValueError(f"cell_m must be in [door_width + 0.1, 3] m, got {self.cell_m}")


class Maze(_Family):
    """A seeded grid maze (3 × 3 cells of 0.5 m): start in the south-west cell, the exit in the north wall."""

    Config = MazeConfig
    description = "A seeded 3 x 3 grid maze of 0.5 m cells; start south-west, the exit a door in the north wall."
    version = 0
    time_limit = 1000.0
    max_robots = 2
    plugin_id = "maze-v0"

    def passages(self, rng: np.random.Generator) -> set[frozenset[tuple[int, int]]]:
        """The open passages between neighbouring cells (row, col): a spanning tree by randomised depth-first
        search from the start cell (0, 0), so every cell is reachable by exactly one route."""
        c = self.config
        seen = {(0, 0)}
        stack = [(0, 0)]
        open_: set[frozenset[tuple[int, int]]] = set()
        while stack:
            r, q = stack[-1]
            nbrs = [
                (r + dr, q + dq)
                for dr, dq in ((1, 0), (-1, 0), (0, 1), (0, -1))
                if 0 <= r + dr < c.rows and 0 <= q + dq < c.cols and (r + dr, q + dq) not in seen
            ]
            if not nbrs:
                stack.pop()
                continue
            nxt = nbrs[int(rng.integers(len(nbrs)))]
            open_.add(frozenset({(r, q), nxt}))
            seen.add(nxt)
            stack.append(nxt)
        return open_

    def _draw(self, rng: np.random.Generator) -> Arena:
        c = self.config
        t, h, s = c.wall_thickness, c.wall_height, c.cell_m
        width, depth = c.cols * s, c.rows * s
        x0, y0 = -width / 2, -depth / 2  # the south-west corner of the inside
        open_ = self.passages(rng)
        exit_col = int(rng.integers(c.cols))
        exit_x = x0 + (exit_col + 0.5) * s
        walls = enclosure_walls(width, depth, thickness=t, height=h, doors={"north": [(exit_x, c.door_width)]})
        inner: list[Box] = []
        half = (s + t) / 2  # each inner wall runs a whole cell side and overlaps its neighbours at the corners
        for r in range(c.rows):
            for q in range(c.cols):
                if q + 1 < c.cols and frozenset({(r, q), (r, q + 1)}) not in open_:  # wall to the east
                    inner.append(Box(f"maze_e_{r}_{q}", x0 + (q + 1) * s, y0 + (r + 0.5) * s, t / 2, half, h, "wall"))
                if r + 1 < c.rows and frozenset({(r, q), (r + 1, q)}) not in open_:  # wall to the north
                    inner.append(Box(f"maze_n_{r}_{q}", x0 + (q + 0.5) * s, y0 + (r + 1) * s, half, t / 2, h, "wall"))
        hw, hd = width / 2, depth / 2
        margin = 0.02
        return Arena(
            boxes=(*walls, *inner),
            start_regions=(Rect(x0 + margin, y0 + margin, x0 + s - margin, y0 + s - margin),),
            goals=(Rect(-hw - 10.0, hd + t, hw + 10.0, hd + t + 10.0),),
            doors=((exit_x, hd + t / 2, c.door_width, math.pi / 2),),
            bounds=Rect(-hw - t, -hd - t, hw + t, hd + t + 0.5),
        )
