"""``arena-v0``: a larger enclosure with room for many robots (up to 16).

3 m × 3 m inside by default, walls 0.5 m high and 0.02 m thick, one 0.22 m door centred in the north wall and
an outer wall 0.5 m beyond it, so beams through the door hit something. The robots start anywhere in the half
away from the door (at least 0.03 m apart and from the walls); each has passed when its whole body is beyond
the wall's outer face. From the far half the door is beyond the laser's 2 m range: robots must explore.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from immunav.framework import Arena, Box, Rect, RoomConfig, Scenario

__all__ = ["BigArena", "BigArenaConfig"]


@dataclass(frozen=True)
class BigArenaConfig(RoomConfig):
    """Enclosure size, door width, and the distance from the wall's outer face to the outer wall (metres)."""

    min_side: ClassVar[float] = 0.99
    width: float = 3.0
    depth: float = 3.0
    outer_wall_m: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0.2 <= self.outer_wall_m <= self.max_side:
            raise ValueError(
                f"outer_wall_m must be >= 0.2 m (room for the body) and <= {self.max_side} m, got {self.outer_wall_m}"
            )


class BigArena(Scenario):
    """A 3 m × 3 m enclosure for up to 16 robots, with a wall beyond its door."""

    Config = BigArenaConfig
    description = "A 3 m x 3 m enclosure for up to 16 robots, one door, an outer wall beyond it."
    version = 0
    time_limit = 1000.0
    max_robots = 16

    def make_arena(self, rng: np.random.Generator) -> Arena:
        c = self.config
        hw, hd, t = c.width / 2, c.depth / 2, c.wall_thickness
        walls = c.walls({"north": [0.0]})
        # The outer wall spans the enclosure's width and leaves the strip beyond the door open at both ends.
        outer_y = hd + t + c.outer_wall_m + t / 2
        outer = Box("outer_wall", 0.0, outer_y, hw + t, t / 2, c.wall_height, "wall")
        goal = Rect(-hw - 10.0, hd + t, hw + 10.0, hd + t + c.outer_wall_m)
        return Arena(
            boxes=(*walls, outer),
            start_regions=(Rect(-hw, -hd, hw, 0.0),),
            goals=(goal,),
            doors=(c.door(0.0),),
            bounds=Rect(-hw - t - 0.5, -hd - t, hw + t + 0.5, outer_y + t / 2),
        )
