"""``two-door-v0``: the paper's enclosure with two doors in the north wall, opening into a closed corridor.

1 m × 1 m inside, walls 0.5 m high and 0.02 m thick (as ``one-door-v0``); two 0.22 m doors in the north wall,
0.25 m either side of its middle; beyond them a corridor 0.4 m deep, as wide as the room and closed at both
ends, so that beams through a door hit the corridor's far wall instead of nothing (``docs/design.md``). The robot starts
in the half of the room away from the doors and has passed when its whole body is in the corridor, through
either door.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from immunav.framework import Arena, Rect, RoomConfig, Scenario

__all__ = ["TwoDoor", "TwoDoorConfig"]


@dataclass(frozen=True)
class TwoDoorConfig(RoomConfig):
    """Room size, the doors' width and offsets along the north wall, the corridor's depth (metres)."""

    left_door_offset: float = -0.25
    right_door_offset: float = 0.25
    corridor_depth: float = 0.4

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.door_width < self.width / 2:
            raise ValueError(f"door_width must be in (0.05, width / 2), got {self.door_width}")
        self.check_doors({"left_door_offset": self.left_door_offset, "right_door_offset": self.right_door_offset})
        if not 0.2 <= self.corridor_depth <= self.max_side:
            raise ValueError(
                f"corridor_depth must be >= 0.2 m (room for the body) and <= {self.max_side} m, got {self.corridor_depth}"
            )


class TwoDoor(Scenario):
    """Two doors into a closed corridor: either one will do."""

    Config = TwoDoorConfig
    description = "The paper's enclosure with two 0.22 m doors opening into a closed corridor."
    version = 0
    time_limit = 1000.0
    max_robots = 4

    def make_arena(self, rng: np.random.Generator) -> Arena:
        c = self.config
        hw, hd, t = c.width / 2, c.depth / 2, c.wall_thickness
        offsets = (c.left_door_offset, c.right_door_offset)
        room = c.walls({"north": list(offsets)})
        corridor_y = hd + t + c.corridor_depth / 2  # centre of the corridor's inside
        corridor = c.walls(cy=corridor_y, prefix="corridor_", omit=("south",), depth=c.corridor_depth)
        goal = Rect(-hw, hd + t, hw, hd + t + c.corridor_depth)
        return Arena(
            boxes=room + corridor,
            start_regions=(Rect(-hw, -hd, hw, 0.0),),
            goals=(goal,),
            doors=tuple(c.door(o) for o in offsets),
            bounds=Rect(-hw - t, -hd - t, hw + t, hd + 2 * t + c.corridor_depth),
        )
