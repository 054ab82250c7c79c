"""The scenario plugin interface: an arena, where robots start, and how long they have.

Required hook: :meth:`Scenario.make_arena` (the arena for one episode; ``rng`` is the episode's seeded generator
for scenarios with random layouts). Optional: :meth:`Scenario.sample_starts` (default: uniform over the arena's
start regions, clear of walls and of each other, any heading), ``time_limit``, ``max_robots``, ``door_width``.
Set ``Config`` to a frozen dataclass to take options (``immunav run --scenario-opt key=value``).
:meth:`Scenario.starts` is owned by the framework: do not override it.

A walled room's fields (size, door width, wall height and thickness), their checks and the pieces every room
is built from (walls with doors cut in them, the record of a door, a door's place checked against its wall)
live in :class:`RoomConfig`, which the built-ins share. The door width the robots are told
(:attr:`Scenario.door_width`) is read from that description: a :class:`RoomConfig`'s ``door_width``, a
scenario file's ``told_door_width``; a scenario without either says it with a class attribute.

An impassable scenario is an error, not a 1000 s struggle: a ``RoomConfig`` refuses a door narrower than the
robot's diameter plus :data:`DOOR_MARGIN_M`, and :func:`impassable` (run by the simulation on every new
arena) names a door too narrow for the robot actually simulated or a start region that cannot reach a goal.
"""

from __future__ import annotations

import functools
import itertools
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import numpy as np

from ..errors import InputError
from ..sim.geometry import Arena, Box, enclosure_walls, unreachable_stages
from ..sim.robot import RobotSpec
from .arbiter import NoConfig

__all__ = [
    "Scenario",
    "ScenarioError",
    "RoomConfig",
    "DOOR_MARGIN_M",
    "DOOR_END_M",
    "DOOR_GAP_M",
    "min_door_width",
    "door_problems",
    "door_record",
    "impassable",
    "Side",
]

DOOR_MARGIN_M = 0.02  # a door must be at least the robot's diameter plus this wide to count as passable
DOOR_END_M = 0.02  # wall left between a door's edge and the end of its wall (the inside corner)
DOOR_GAP_M = 0.05  # wall left between two doors in one wall
Side = Literal["north", "south", "east", "west"]
_THROUGH = {"north": np.pi / 2, "south": -np.pi / 2, "east": 0.0, "west": np.pi}  # a door's through-yaw


def min_door_width(radius: float | None = None) -> float:
    """The narrowest door a robot of ``radius`` (default: the built-in robot's) can pass: its diameter plus
    :data:`DOOR_MARGIN_M`."""
    return 2 * (RobotSpec().radius if radius is None else radius) + DOOR_MARGIN_M


def door_problems(
    length: float, doors: dict[str, tuple[float, float]], *, wall: str = ""
) -> list[tuple[str, str, str]]:
    """What is wrong with the ``doors`` (name -> (offset of its centre from the wall's middle, width)) of one wall
    whose inside is ``length`` long, as (door name, field: ``"width"``, ``"offset"`` or ``""``, why) triples; empty:
    they are all allowed. The one door-placement rule, followed by the built-in rooms
    (:meth:`RoomConfig.check_doors`) and scenario files alike: a door is at least :func:`min_door_width` wide,
    leaves :data:`DOOR_END_M` of wall at both ends of its wall, and :data:`DOOR_GAP_M` of wall between it and the
    next door. ``wall`` names the wall in the messages (default: "a <length> m wall")."""
    wall = wall or f"a {length:g} m wall"
    out: list[tuple[str, str, str]] = []
    for name, (off, width) in doors.items():
        room = (length - width) / 2 - DOOR_END_M
        if width < min_door_width() - 1e-12:
            out.append(
                (
                    name,
                    "width",
                    f"{width:g} m is narrower than the robot's diameter ({2 * RobotSpec().radius:g} m) plus "
                    f"{DOOR_MARGIN_M} m: no robot can pass; allowed: >= {min_door_width():g} m",
                )
            )
        elif room < -1e-12:
            out.append(
                (
                    name,
                    "width",
                    f"a {width:g} m door at offset {off:g} does not fit in {wall} (allowed: at most "
                    f"{length - 2 * DOOR_END_M:g} m, leaving {DOOR_END_M} m of wall at both ends)",
                )
            )
        elif abs(off) > room + 1e-12:
            out.append(
                (
                    name,
                    "offset",
                    f"must be within ±{room:.3f} m for a {width:g} m door in {wall} (leaving {DOOR_END_M} m of "
                    f"wall at both ends), got {off:g}",
                )
            )
    order = list(doors)
    ranked = sorted(doors.items(), key=lambda kv: kv[1][0])
    for (a, (x, wa)), (b, (y, wb)) in itertools.pairwise(ranked):
        if (y - x) - (wa + wb) / 2 < DOOR_GAP_M - 1e-12:
            first, second = sorted((a, b), key=order.index)
            out.append(
                (
                    second,
                    "",
                    f"overlaps or touches {first}: {first}={doors[first][0]:g} and {second}={doors[second][0]:g} "
                    f"({wa:g} m and {wb:g} m wide) need at least {DOOR_GAP_M} m of wall between them "
                    f"(centres at least {(wa + wb) / 2 + DOOR_GAP_M:g} m apart)",
                )
            )
    return out


def door_record(
    side: Side,
    offset: float,
    width: float,
    *,
    inside: tuple[float, float],
    thickness: float,
    centre: tuple[float, float] = (0.0, 0.0),
) -> tuple[float, float, float, float]:
    """The record (:attr:`~.geometry.Arena.doors`) of a door at ``offset`` in the ``side`` wall of a room whose
    inside is ``inside`` (width, depth), centred at ``centre``: its centre in the middle of the wall's thickness,
    its width, its through-yaw."""
    mid = (inside[1] if side in ("north", "south") else inside[0]) / 2 + thickness / 2
    x, y = {"north": (offset, mid), "south": (offset, -mid), "east": (mid, offset), "west": (-mid, offset)}[side]
    return (centre[0] + x, centre[1] + y, width, _THROUGH[side])


def impassable(arena: Arena, radius: float, *, start_clearance: float = 0.0) -> list[str]:
    """Why no robot of ``radius`` can do the task in ``arena``, as messages (empty: it can): every recorded door
    narrower than :func:`min_door_width`, else what :func:`~.geometry.unreachable_stages` finds. Remembered for
    the last 256 (arena, radius, clearance): a seeded family that checks its layout and the simulation that
    checks it again at reset pay once."""
    return list(_impassable(arena, float(radius), float(start_clearance)))


@functools.lru_cache(maxsize=256)
def _impassable(arena: Arena, radius: float, start_clearance: float) -> tuple[str, ...]:
    narrow = [
        f"door {k} at ({x:.2f}, {y:.2f}) is {w:g} m wide, narrower than the robot's diameter ({2 * radius:g} m) "
        f"plus {DOOR_MARGIN_M} m"
        for k, (x, y, w, _yaw) in enumerate(arena.doors)
        if w < min_door_width(radius) - 1e-12
    ]
    return tuple(narrow or unreachable_stages(arena, radius, start_clearance=start_clearance))


class ScenarioError(InputError):
    """A scenario cannot do what was asked (e.g. more robots than it holds)."""


@dataclass(frozen=True)
class RoomConfig:
    """The fields every walled-room scenario has, checked once: the room's inside ``width`` × ``depth``, the door
    width the robots are told and that the room is built with, the walls' height and thickness (metres).
    A scenario's ``Config`` subclasses it (redeclare a field to change its default; ``min_side`` and
    ``max_side`` bound a side) and adds its own fields and checks after calling ``super().__post_init__()``;
    :meth:`check_doors` checks doors' places along a wall, :meth:`walls` and :meth:`door` build the room. The
    upper bounds keep a typo from asking for a room that takes hours to build or to explore."""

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
        if not min_door_width() <= self.door_width < self.width - 0.05:
            raise ValueError(
                f"door_width must be between {min_door_width():g} m (the robot's diameter plus {DOOR_MARGIN_M} m: "
                f"narrower, no robot can pass) and the wall's length less 0.05 m, got {self.door_width}"
            )
        if not (0 < self.wall_height <= self.max_wall_height and 0 < self.wall_thickness <= 0.5):
            raise ValueError(
                f"wall_height must be > 0 and <= {self.max_wall_height} m and wall_thickness > 0 and <= 0.5 m, "
                f"got {self.wall_height}, {self.wall_thickness}"
            )

    def check_doors(self, offsets: dict[str, float], side: Side = "north") -> None:
        """Each named door offset (from the middle of the ``side`` wall) follows :func:`door_problems` (0.02 m of
        wall at both ends, 0.05 m between two doors); a ``ValueError`` names the offending option."""
        length = self.width if side in ("north", "south") else self.depth
        problems = door_problems(length, {k: (v, self.door_width) for k, v in offsets.items()})
        if problems:
            name, _field, why = problems[0]
            raise ValueError(f"{name} {why}")

    def walls(
        self,
        doors: dict[str, list[float]] | None = None,
        *,
        cy: float = 0.0,
        prefix: str = "",
        omit: tuple[str, ...] = (),
        depth: float | None = None,
    ) -> tuple[Box, ...]:
        """The room's walls (:func:`~.geometry.enclosure_walls`) with doors of ``door_width`` at the given offsets
        per side, centred at (0, ``cy``); ``depth`` for a second enclosure of another depth (a corridor)."""
        return enclosure_walls(
            self.width,
            self.depth if depth is None else depth,
            thickness=self.wall_thickness,
            height=self.wall_height,
            doors={side: [(o, self.door_width) for o in offs] for side, offs in (doors or {}).items()},
            cy=cy,
            prefix=prefix,
            omit=omit,
        )

    def door(self, offset: float, side: Side = "north", cy: float = 0.0) -> tuple[float, float, float, float]:
        """The record (:func:`door_record`) of a door at ``offset`` in the ``side`` wall of the room centred at
        (0, ``cy``)."""
        return door_record(
            side,
            offset,
            self.door_width,
            inside=(self.width, self.depth),
            thickness=self.wall_thickness,
            centre=(0.0, cy),
        )


class Scenario(ABC):
    Config: ClassVar[type] = NoConfig
    description: ClassVar[str] = ""
    version: ClassVar[int] = 0
    time_limit: float = 1000.0
    max_robots: int = 1
    told_door_width: float = 0.22  # what robots are told when the config is no RoomConfig (see door_width)
    start_clearance: float = 0.03  # metres between a starting body and the nearest wall or robot

    def __init__(self, config: Any = None) -> None:
        self.config = config if config is not None else self.Config()
        if not isinstance(self.config, self.Config):
            raise TypeError(f"{type(self).__name__} takes a {self.Config.__name__}, got {type(config).__name__}")

    @property
    def door_width(self) -> float:
        """The door width the robots are told (their door tracker looks for it): from the scenario's description,
        a :class:`RoomConfig`'s ``door_width``, else ``told_door_width``."""
        if "told_door_width" in vars(self):  # set on the instance (``self.door_width = w``)
            return float(vars(self)["told_door_width"])
        if isinstance(self.config, RoomConfig):
            return self.config.door_width
        return self.told_door_width

    @door_width.setter
    def door_width(self, value: float) -> None:
        self.told_door_width = value

    @abstractmethod
    def make_arena(self, rng: np.random.Generator) -> Arena:
        """The arena of one episode."""

    def sample_starts(self, arena: Arena, rng: np.random.Generator, n: int, radius: float) -> np.ndarray:
        """(n, 3) start poses: uniform in the start regions (by area), clear of everything, any heading."""
        regions = arena.start_regions
        areas = np.array([(r.xmax - r.xmin) * (r.ymax - r.ymin) for r in regions])
        if not areas.sum() > 0:
            raise ScenarioError(f"{type(self).__name__}: its start regions have no area")
        # A region by area: Generator.choice(len, p=areas/sum)'s own algorithm (one uniform draw against the
        # cumulative distribution), without its per-call argument checks; the same draws, bit for bit.
        cdf = (areas / areas.sum()).cumsum()
        cdf /= cdf[-1]
        poses: list[tuple[float, float, float]] = []
        gap = radius + self.start_clearance
        for _ in range(n):
            for _attempt in range(10_000):
                reg = regions[int(cdf.searchsorted(rng.random(), side="right"))]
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
