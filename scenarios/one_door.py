"""``one-door-v0``: the paper's enclosure (paper §1.1).

1 m × 1 m inside, walls 0.5 m high and 0.02 m thick, one 0.22 m door centred in the north wall; nothing
beyond the door. The robot starts anywhere in region B, the half of the room away from the door (y < 0),
clear of the walls, with any heading. It has passed when its whole body is beyond the wall's outer face.
The time limit is the paper's 1000 s cycle.

Options beyond the paper's, used by the stall-prone variants (:mod:`.stall`): ``door_offset`` moves the door
along the wall, ``jamb_depth`` stands two jambs that deep into the room either side of the door, ``dead_end``
puts a U-shaped alcove (open to the south) in region B, ``start_region="anywhere"`` starts robots anywhere in
the room.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from immunav.framework import Arena, Box, Rect, RoomConfig, Scenario

__all__ = ["OneDoor", "OneDoorConfig"]


@dataclass(frozen=True)
class OneDoorConfig(RoomConfig):
    """Defaults are the paper's; ``door_offset`` moves the door along the north wall from its middle."""

    door_offset: float = 0.0
    jamb_depth: float = 0.0
    dead_end: bool = False
    dead_end_width: float = 0.3
    dead_end_depth: float = 0.25
    dead_end_x: float = -0.18
    start_region: Literal["b", "anywhere"] = "b"

    def __post_init__(self) -> None:
        super().__post_init__()  # room size (0.3 m .. 20 m a side), door width, walls
        if not 0 <= self.jamb_depth <= self.depth / 2:
            raise ValueError(
                f"jamb_depth must be between 0 and half the depth ({self.depth / 2} m), got {self.jamb_depth}"
            )
        if self.start_region not in ("b", "anywhere"):
            raise ValueError(f"start_region must be 'b' or 'anywhere', got {self.start_region!r}")
        if self.dead_end:
            half = self.dead_end_width / 2 + self.wall_thickness
            if not (
                self.dead_end_width >= 0.14
                and abs(self.dead_end_x) + half <= self.width / 2 - 0.14
                and 0.1 <= self.dead_end_depth <= self.depth / 2 - 0.16
            ):
                raise ValueError(
                    f"the dead end ({self.dead_end_width} m wide, {self.dead_end_depth} m deep at "
                    f"x = {self.dead_end_x}) must be >= 0.14 m wide, >= 0.1 m deep and leave 0.14 m "
                    f"of floor round it in region B"
                )
        self.check_doors({"door_offset": self.door_offset})


class OneDoor(Scenario):
    """The paper's 1 m × 1 m enclosure with one 0.22 m door."""

    Config = OneDoorConfig
    description = "The paper's 1 m x 1 m enclosure with one 0.22 m door; start in the half away from it."
    version = 0
    time_limit = 1000.0
    max_robots = 4

    def make_arena(self, rng: np.random.Generator) -> Arena:
        c = self.config
        hw, hd, t = c.width / 2, c.depth / 2, c.wall_thickness
        walls = c.walls({"north": [c.door_offset]})
        extra: list[Box] = []
        if c.jamb_depth > 0:  # along the door's edges, from the wall's inner face into the room
            for side, x in (
                ("left", c.door_offset - c.door_width / 2 - t / 2),
                ("right", c.door_offset + c.door_width / 2 + t / 2),
            ):
                extra.append(
                    Box(f"jamb_{side}", x, hd - c.jamb_depth / 2, t / 2, c.jamb_depth / 2, c.wall_height, "door_frame")
                )
        if c.dead_end:  # a U: closed towards the door (its top at y = -0.05), open to the south
            top, w, d, x0 = -0.05, c.dead_end_width, c.dead_end_depth, c.dead_end_x
            extra += [
                Box("dead_end_top", x0, top + t / 2, w / 2 + t, t / 2, c.wall_height, "obstacle"),
                Box("dead_end_left", x0 - w / 2 - t / 2, top - d / 2, t / 2, d / 2, c.wall_height, "obstacle"),
                Box("dead_end_right", x0 + w / 2 + t / 2, top - d / 2, t / 2, d / 2, c.wall_height, "obstacle"),
            ]
        start = Rect(-hw, -hd, hw, 0.0) if c.start_region == "b" else Rect(-hw, -hd, hw, hd)
        goal = Rect(-hw - 10.0, hd + t, hw + 10.0, hd + t + 10.0)
        return Arena(
            boxes=walls + tuple(extra),
            start_regions=(start,),
            goals=(goal,),
            doors=(c.door(c.door_offset),),
            bounds=Rect(-hw - t, -hd - t, hw + t, hd + t + 0.5),
        )
