"""``two-room-v0``: pass two doors in sequence, from a first room into a second and out of it.

Two 1 m × 1 m rooms (walls 0.5 m high, 0.02 m thick) share a wall. The first door (0.22 m) is in the shared
wall, 0.25 m right of its middle; the second in the far wall of the second room, 0.25 m left of its middle, so
the robot cannot see the second door straight through the first and must search again. The robot starts in
the half of the first room away from the first door. The arena's goals are, in order, the whole body inside
the second room, then the whole body beyond its far wall. Beams through the first door hit the second room's
walls: the first door has something beyond it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from immunav.framework import Arena, Rect, RoomConfig, Scenario

__all__ = ["TwoRoom", "TwoRoomConfig"]


@dataclass(frozen=True)
class TwoRoomConfig(RoomConfig):
    """Both rooms' size, the doors' width and their offsets from the middle of their walls (metres)."""

    first_door_offset: float = 0.25
    second_door_offset: float = -0.25

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("first_door_offset", "second_door_offset"):  # in two walls: each checked on its own
            self.check_doors({name: getattr(self, name)})


class TwoRoom(Scenario):
    """Room, door, room, door: the tracker must forget the first door once through it."""

    Config = TwoRoomConfig
    description = "Two rooms in a row: pass the door into the second room, then the second room's door."
    version = 0
    time_limit = 1000.0
    max_robots = 4

    def make_arena(self, rng: np.random.Generator) -> Arena:
        c = self.config
        hw, hd, t = c.width / 2, c.depth / 2, c.wall_thickness
        first = c.walls({"north": [c.first_door_offset]}, prefix="a_")
        cy2 = hd + t + hd  # the second room's centre: its inside starts at the shared wall's far face
        second = c.walls({"north": [c.second_door_offset]}, cy=cy2, prefix="b_", omit=("south",))
        top = cy2 + hd  # inside face of the second room's far wall
        goals = (Rect(-hw, hd + t, hw, top), Rect(-hw - 10.0, top + t, hw + 10.0, top + t + 10.0))
        doors = (c.door(c.first_door_offset), c.door(c.second_door_offset, cy=cy2))
        return Arena(
            boxes=first + second,
            start_regions=(Rect(-hw, -hd, hw, 0.0),),
            goals=goals,
            doors=doors,
            bounds=Rect(-hw - t, -hd - t, hw + t, top + t + 0.5),
        )
