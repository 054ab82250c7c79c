"""``cluttered-v0``: the paper's enclosure and door with seeded random obstacles inside.

1 m × 1 m, one 0.22 m door centred in the north wall, as ``one-door-v0``; inside it ``obstacles`` (3) upright
cylinders and boxes, 0.06–0.12 m across, drawn from the episode's generator (so one seed gives one layout).
No obstacle comes within ``door_clear_m`` of the door's centre, and a layout is kept only if every place a
robot may start is connected to the goal through free space wide enough for its body: a 4-connected flood
fill over a 1 cm grid of the free space, walls and obstacles dilated by the robot's radius
(:func:`immunav.framework.sim.geometry.unreachable_stages`). A rejected layout is redrawn; after ``max_tries``
the scenario raises rather than hand out a blocked room.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from immunav.framework import (
    Arena,
    Box,
    Cylinder,
    Rect,
    RobotSpec,
    RoomConfig,
    Scenario,
    ScenarioError,
)
from immunav.framework.sim.geometry import unreachable_stages

__all__ = ["Cluttered", "ClutteredConfig", "MAX_OBSTACLES"]

MAX_OBSTACLES = 100  # a 1 m room holds a dozen before no route is left; a 20 m one more
MAX_TRIES = 1_000
_PLACEMENTS = 1_000  # draws per obstacle before a layout is given up (the door's clear disc may cover the room)


@dataclass(frozen=True)
class ClutteredConfig(RoomConfig):
    """Room size (at most 5 m a side: each layout is checked by a flood fill over a 1 cm grid), door width, the
    number (at most 100) and size of obstacles, the obstacle-free disc around the door, layouts tried (at most
    1,000) before giving up."""

    max_side: ClassVar[float] = 5.0

    obstacles: int = 3
    min_size: float = 0.06
    max_size: float = 0.12
    door_clear_m: float = 0.3
    robot_radius: float = RobotSpec().radius
    max_tries: int = 200

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0 <= self.obstacles <= MAX_OBSTACLES:
            raise ValueError(f"obstacles must be between 0 and {MAX_OBSTACLES}, got {self.obstacles}")
        if not 0 < self.min_size <= self.max_size <= min(self.width, self.depth) / 2:
            raise ValueError(
                f"need 0 < min_size <= max_size <= half the room's shorter side, got {self.min_size}, {self.max_size}"
            )
        if not (0 < self.robot_radius <= 0.5 and 1 <= self.max_tries <= MAX_TRIES and self.door_clear_m >= 0):
            raise ValueError(
                f"robot_radius must be > 0 and <= 0.5 m, max_tries between 1 and {MAX_TRIES}, door_clear_m >= 0, "
                f"got {self.robot_radius}, {self.max_tries}, {self.door_clear_m}"
            )


class Cluttered(Scenario):
    """The paper's room with a few random obstacles that never cut the start off from the door."""

    Config = ClutteredConfig
    description = "The paper's enclosure with seeded random obstacles that never block every route to the door."
    version = 0
    time_limit = 1000.0
    max_robots = 4

    def _layout(self, rng: np.random.Generator, walls: tuple[Box, ...], **arena: object) -> Arena:
        c = self.config
        hw, hd = c.width / 2, c.depth / 2
        door = np.array([0.0, hd])
        boxes: list[Box] = []
        cylinders: list[Cylinder] = []
        draws = 0
        while len(boxes) + len(cylinders) < c.obstacles:
            draws += 1
            if draws > _PLACEMENTS * c.obstacles:
                raise ScenarioError(
                    f"cluttered-v0: cannot place {c.obstacles} obstacles of {c.min_size}-{c.max_size} m outside "
                    f"the {c.door_clear_m} m clear disc round the door; use fewer, smaller ones or a smaller disc"
                )
            size = float(rng.uniform(c.min_size, c.max_size))
            x = float(rng.uniform(-hw + size / 2, hw - size / 2))
            y = float(rng.uniform(-hd + size / 2, hd - size / 2))
            if np.hypot(x - door[0], y - door[1]) < c.door_clear_m + size / 2:
                continue
            k = len(boxes) + len(cylinders)
            if rng.random() < 0.5:
                cylinders.append(Cylinder(f"obstacle_{k}", x, y, size / 2, c.wall_height, "obstacle"))
            else:
                boxes.append(
                    Box(
                        f"obstacle_{k}",
                        x,
                        y,
                        size / 2,
                        float(rng.uniform(c.min_size, c.max_size)) / 2,
                        c.wall_height,
                        "obstacle",
                    )
                )
        return Arena(boxes=walls + tuple(boxes), cylinders=tuple(cylinders), **arena)

    def make_arena(self, rng: np.random.Generator) -> Arena:
        c = self.config
        hw, hd, t = c.width / 2, c.depth / 2, c.wall_thickness
        walls = c.walls({"north": [0.0]})
        fixed = dict(
            start_regions=(Rect(-hw, -hd, hw, 0.0),),
            goals=(Rect(-hw - 10.0, hd + t, hw + 10.0, hd + t + 10.0),),
            doors=(c.door(0.0),),
            bounds=Rect(-hw - t, -hd - t, hw + t, hd + t + 0.5),
        )
        problems: list[str] = []
        for _ in range(c.max_tries):
            arena = self._layout(rng, walls, **fixed)
            problems = unreachable_stages(arena, c.robot_radius, start_clearance=self.start_clearance)
            if not problems:
                return arena
        raise ScenarioError(
            f"cluttered-v0: no layout of {c.obstacles} obstacles out of {c.max_tries} leaves a "
            f"route to the door ({problems[0]}); use fewer or smaller obstacles"
        )
