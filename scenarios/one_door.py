"""``one-door-v0``: the paper's enclosure (SPEC §1).

1 m × 1 m inside, walls 0.5 m high and 0.02 m thick, one 0.22 m door centred in the north wall; nothing
beyond the door. The robot starts anywhere in region B, the half of the room away from the door (y < 0),
clear of the walls, with any heading. It has passed when its whole body is beyond the wall's outer face.
The time limit is the paper's 1000 s cycle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from immunav.framework import Arena, Rect, Scenario, enclosure_walls

__all__ = ["OneDoor", "OneDoorConfig"]


@dataclass(frozen=True)
class OneDoorConfig:
    """Defaults are the paper's; ``door_offset`` moves the door along the north wall from its middle."""

    width: float = 1.0
    depth: float = 1.0
    door_width: float = 0.22
    door_offset: float = 0.0
    wall_height: float = 0.5
    wall_thickness: float = 0.02

    def __post_init__(self) -> None:
        if self.width <= 0.3 or self.depth <= 0.3:
            raise ValueError(f"enclosure must be larger than 0.3 m a side, got {self.width} × {self.depth}")
        if not 0.05 < self.door_width < self.width - 0.05:
            raise ValueError(f"door_width must be between 0.05 m and the wall's length less 0.05 m, "
                             f"got {self.door_width}")
        room = (self.width - self.door_width) / 2 - 0.02
        if abs(self.door_offset) > room:
            raise ValueError(f"door_offset must be within ±{room:.3f} m for a {self.door_width} m door in a "
                             f"{self.width} m wall, got {self.door_offset}")


class OneDoor(Scenario):
    """The paper's 1 m × 1 m enclosure with one 0.22 m door."""

    Config = OneDoorConfig
    description = "The paper's 1 m x 1 m enclosure with one 0.22 m door; start in the half away from it."
    version = 0
    time_limit = 1000.0
    max_robots = 4

    def __init__(self, config: OneDoorConfig | None = None) -> None:
        super().__init__(config)
        self.door_width = self.config.door_width

    def make_arena(self, rng: np.random.Generator) -> Arena:
        c = self.config
        hw, hd, t = c.width / 2, c.depth / 2, c.wall_thickness
        walls = enclosure_walls(c.width, c.depth, thickness=t, height=c.wall_height,
                                doors={"north": [(c.door_offset, c.door_width)]})
        region_b = Rect(-hw, -hd, hw, 0.0)
        goal = Rect(-hw - 10.0, hd + t, hw + 10.0, hd + t + 10.0)
        return Arena(boxes=walls, start_regions=(region_b,), goals=(goal,),
                     doors=((c.door_offset, hd + t / 2, c.door_width, np.pi / 2),),
                     bounds=Rect(-hw - t, -hd - t, hw + t, hd + t + 0.5))
