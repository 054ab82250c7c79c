"""The scenario plugin interface: an arena, where robots start, and how long they have.

Required hook: :meth:`Scenario.make_arena` (the arena for one episode; ``rng`` is the episode's seeded generator
for scenarios with random layouts). Optional: :meth:`Scenario.sample_starts` (default: uniform over the arena's
start regions, clear of walls and of each other, any heading), ``time_limit``, ``max_robots``, ``door_width``.
Set ``Config`` to a frozen dataclass to take options (``immunav run --scenario-opt key=value``).
:meth:`Scenario.starts` is owned by the framework: do not override it.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..sim.geometry import Arena
from .arbiter import NoConfig

__all__ = ["Scenario", "ScenarioError", "RoomConfig"]


class ScenarioError(ValueError):
    """A scenario cannot do what was asked (e.g. more robots than it holds)."""


@dataclass(frozen=True)
class RoomConfig:
    """The fields every walled-room scenario has, checked once: the room's inside ``width`` × ``depth``, the door
    width the robots are told and that the room is built with, the walls' height and thickness (metres).
    A scenario's ``Config`` subclasses it (redeclare a field to change its default; ``min_side`` and
    ``max_side`` bound a side) and adds its own fields and checks after calling ``super().__post_init__()``.
    The upper bounds keep a typo from asking for a room that takes hours to build or to explore."""

    min_side: ClassVar[float] = 0.3
    max_side: ClassVar[float] = 20.0
    max_wall_height: ClassVar[float] = 5.0
    width: float = 1.0
    depth: float = 1.0
    door_width: float = 0.22
    wall_height: float = 0.5
    wall_thickness: float = 0.02

    def __post_init__(self) -> None:
        if not (self.width > self.min_side and self.depth > self.min_side):
            raise ValueError(f"the room must be larger than {self.min_side} m a side, got {self.width} x {self.depth}")
        if not (self.width <= self.max_side and self.depth <= self.max_side):
            raise ValueError(f"the room must be at most {self.max_side} m a side, got {self.width} x {self.depth}")
        if not 0.05 < self.door_width < self.width - 0.05:
            raise ValueError(
                f"door_width must be between 0.05 m and the wall's length less 0.05 m, got {self.door_width}"
            )
        if not (0 < self.wall_height <= self.max_wall_height and 0 < self.wall_thickness <= 0.5):
            raise ValueError(
                f"wall_height must be > 0 and <= {self.max_wall_height} m and wall_thickness > 0 and <= 0.5 m, "
                f"got {self.wall_height}, {self.wall_thickness}"
            )


class Scenario(ABC):
    Config: ClassVar[type] = NoConfig
    description: ClassVar[str] = ""
    version: ClassVar[int] = 0
    time_limit: float = 1000.0
    max_robots: int = 1
    door_width: float = 0.22
    start_clearance: float = 0.03  # metres between a starting body and the nearest wall or robot

    def __init__(self, config: Any = None) -> None:
        self.config = config if config is not None else self.Config()
        if not isinstance(self.config, self.Config):
            raise TypeError(f"{type(self).__name__} takes a {self.Config.__name__}, got {type(config).__name__}")
        if isinstance(self.config, RoomConfig):
            self.door_width = self.config.door_width

    @abstractmethod
    def make_arena(self, rng: np.random.Generator) -> Arena:
        """The arena of one episode."""

    def sample_starts(self, arena: Arena, rng: np.random.Generator, n: int, radius: float) -> np.ndarray:
        """(n, 3) start poses: uniform in the start regions (by area), clear of everything, any heading."""
        regions = arena.start_regions
        areas = np.array([(r.xmax - r.xmin) * (r.ymax - r.ymin) for r in regions])
        poses: list[tuple[float, float, float]] = []
        gap = radius + self.start_clearance
        for _ in range(n):
            for _attempt in range(10_000):
                reg = regions[int(rng.choice(len(regions), p=areas / areas.sum()))]
                x, y = rng.uniform(reg.xmin, reg.xmax), rng.uniform(reg.ymin, reg.ymax)
                if arena.clearance(x, y) < gap:
                    continue
                if any(np.hypot(x - px, y - py) < 2 * radius + self.start_clearance for px, py, _ in poses):
                    continue
                poses.append((x, y, rng.uniform(-np.pi, np.pi)))
                break
            else:
                raise ScenarioError(f"{type(self).__name__}: no room to start robot {len(poses)} of {n}")
        return np.array(poses)

    def starts(self, arena: Arena, rng: np.random.Generator, n: int, radius: float) -> np.ndarray:
        """Framework-owned: checks ``n`` against ``max_robots`` and calls :meth:`sample_starts`."""
        if n > self.max_robots:
            raise ScenarioError(f"{type(self).__name__} holds at most {self.max_robots} robot(s), asked for {n}")
        return self.sample_starts(arena, rng, n, radius)
