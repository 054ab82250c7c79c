"""``swarm-v0``: a 3 m × 3 m enclosure for up to 64 robots (larger ones hold up to 256), doors in its north wall.

Inside 3 m × 3 m by default, walls 0.5 m high and 0.02 m thick; ``doors`` openings of 0.22 m spread evenly along
the north wall (three by default, at x = −1, 0, +1 m) and an outer wall 0.5 m beyond it, so beams through a
door hit something. Robots start anywhere in the southern two thirds (at least 0.03 m apart and from the walls);
each has passed when its whole body is beyond the wall's outer face, through any door. It is the scenario of the
swarm figures of ``benchmarks/throughput.py --robots 1,16,64,256``: with many doors the robots spread out
instead of queueing at one.

How many robots it holds follows from the start region's area: 64 in the default 6 m² (3 m × its southern
2 m), the same density (64 per 6 m², one robot per ~0.09 m², about eight body areas, so starts are drawn
quickly) in a larger enclosure, at most :data:`MAX_ROBOTS` (256, e.g. ``width=6, depth=6``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from immunav.framework import Arena, Box, Rect, RoomConfig, Scenario

__all__ = ["Swarm", "SwarmConfig", "MAX_ROBOTS"]

MAX_ROBOTS = 256
_PER_M2 = 64 / 6.0  # the default enclosure: 64 robots in its 3 m x 2 m start region


@dataclass(frozen=True)
class SwarmConfig(RoomConfig):
    """Enclosure size, door width and count, and the distance from the north wall to the outer wall (metres)."""

    min_side: ClassVar[float] = 1.99
    width: float = 3.0
    depth: float = 3.0
    doors: int = 3
    outer_wall_m: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        if isinstance(self.doors, bool) or not isinstance(self.doors, int) or not 1 <= self.doors <= 8:
            raise ValueError(f"doors must be a whole number in 1..8, got {self.doors!r}")
        if self.doors * (self.door_width + 0.1) > self.width:
            raise ValueError(
                f"{self.doors} doors of {self.door_width} m need a wall of at least "
                f"{self.doors * (self.door_width + 0.1):.2f} m (0.1 m of wall beside each), got width={self.width}"
            )
        if self.outer_wall_m < 0.2:
            raise ValueError(f"outer_wall_m must be >= 0.2 m (room for the body), got {self.outer_wall_m}")


class Swarm(Scenario):
    """A 3 m × 3 m enclosure for up to 64 robots, several doors in the north wall, an outer wall beyond."""

    Config = SwarmConfig
    description = "A 3 m x 3 m enclosure for up to 64 robots, three doors north, an outer wall beyond them."
    version = 0
    time_limit = 1000.0

    @property
    def max_robots(self) -> int:
        """64 in the default enclosure; the same density in another (start region's area), at most 256."""
        c = self.config
        return max(1, min(MAX_ROBOTS, round(c.width * (c.depth * 2 / 3) * _PER_M2 + 1e-9)))

    def door_offsets(self) -> list[float]:
        """The doors' centres along the north wall (x, metres): evenly spread, the wall cut in ``doors + 1``."""
        c = self.config
        return [(-c.width / 2 + c.width * (k + 1) / (c.doors + 1)) for k in range(c.doors)]

    def make_arena(self, rng: np.random.Generator) -> Arena:
        c = self.config
        hw, hd, t = c.width / 2, c.depth / 2, c.wall_thickness
        offsets = self.door_offsets()
        walls = c.walls({"north": offsets})
        outer_y = hd + t + c.outer_wall_m + t / 2
        outer = Box("outer_wall", 0.0, outer_y, hw + t, t / 2, c.wall_height, "wall")
        return Arena(
            boxes=(*walls, outer),
            start_regions=(Rect(-hw, -hd, hw, hd - c.depth / 3),),
            goals=(Rect(-hw - 10.0, hd + t, hw + 10.0, hd + t + c.outer_wall_m),),
            doors=tuple(c.door(x) for x in offsets),
            bounds=Rect(-hw - t - 0.5, -hd - t, hw + t + 0.5, outer_y + t / 2),
        )
