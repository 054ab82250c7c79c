"""Planar description of an arena: the one source from which PyBullet bodies and sensing geometry are built.

Every solid thing in an arena is an axis-aligned box or an upright cylinder standing on the floor. The same
description is turned into PyBullet bodies by :mod:`immunav.framework.sim.world` and into the arrays the numpy ray
caster intersects (:func:`immunav.framework.sim.kernels.cast_rays`), so the two can never disagree about where a wall is.
Coordinates are metres, x to the right, y up (towards the door in the paper's enclosure), yaw anticlockwise.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

import numpy as np

from .lazy_kernels import kernels as _k

__all__ = [
    "Box",
    "Cylinder",
    "Rect",
    "Arena",
    "enclosure_walls",
    "clearance_grid",
    "free_grid",
    "flood",
    "unreachable_stages",
]

Kind = Literal["wall", "door_frame", "obstacle"]


@dataclass(frozen=True)
class Box:
    """An axis-aligned box standing on the floor: centre (cx, cy), half extents (hx, hy), height."""

    name: str
    cx: float
    cy: float
    hx: float
    hy: float
    height: float = 0.5
    kind: Kind = "wall"

    def __post_init__(self) -> None:
        if self.hx <= 0 or self.hy <= 0 or self.height <= 0:
            raise ValueError(
                f"box {self.name!r}: half extents and height must be > 0, got "
                f"hx={self.hx}, hy={self.hy}, height={self.height}"
            )

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax)."""
        return (self.cx - self.hx, self.cy - self.hy, self.cx + self.hx, self.cy + self.hy)


@dataclass(frozen=True)
class Cylinder:
    """An upright cylinder standing on the floor: centre (cx, cy), radius, height."""

    name: str
    cx: float
    cy: float
    radius: float
    height: float = 0.5
    kind: Kind = "obstacle"

    def __post_init__(self) -> None:
        if self.radius <= 0 or self.height <= 0:
            raise ValueError(
                f"cylinder {self.name!r}: radius and height must be > 0, got radius={self.radius}, height={self.height}"
            )


@dataclass(frozen=True)
class Rect:
    """An axis-aligned rectangle (xmin, ymin, xmax, ymax): a start region or a goal region."""

    xmin: float
    ymin: float
    xmax: float
    ymax: float

    def __post_init__(self) -> None:
        if not (self.xmin < self.xmax and self.ymin < self.ymax):
            raise ValueError(f"rectangle needs xmin < xmax and ymin < ymax, got {self}")

    def contains(self, x: float, y: float) -> bool:
        return self.xmin <= x <= self.xmax and self.ymin <= y <= self.ymax

    def contains_disc(self, x: float, y: float, r: float) -> bool:
        """True when a disc of radius r at (x, y) lies wholly inside."""
        return self.xmin + r <= x <= self.xmax - r and self.ymin + r <= y <= self.ymax - r


@dataclass(frozen=True)
class Arena:
    """Everything solid in a scenario, where robots may start, and where they must get to.

    ``goals`` is a sequence of regions to reach in order (one for the paper's task, two for two rooms);
    a robot has passed a goal when its whole body lies inside it. ``doors`` records the centre, width and
    through-direction of each door (for tests and metrics, never for the robot's own sensing).
    """

    boxes: tuple[Box, ...]
    cylinders: tuple[Cylinder, ...] = ()
    start_regions: tuple[Rect, ...] = ()
    goals: tuple[Rect, ...] = ()
    doors: tuple[tuple[float, float, float, float], ...] = ()  # (cx, cy, width, through-yaw)
    bounds: Rect = field(default_factory=lambda: Rect(-1.0, -1.0, 1.0, 1.0))

    def __post_init__(self) -> None:
        names = [b.name for b in self.boxes] + [c.name for c in self.cylinders]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"arena element names must be unique, repeated: {dup}")
        if not self.start_regions:
            raise ValueError("arena needs at least one start region")

    def box_arrays(self) -> np.ndarray:
        """Boxes as an (B, 4) array of (xmin, ymin, xmax, ymax) (a new array: the caller may change it)."""
        return self._box_array.copy()

    def circle_arrays(self) -> np.ndarray:
        """Cylinders as a (C, 3) array of (cx, cy, r) (a new array)."""
        return self._circle_array.copy()

    @cached_property
    def _box_array(self) -> np.ndarray:
        if not self.boxes:
            return np.zeros((0, 4))
        return np.array([b.bounds for b in self.boxes], dtype=float)

    @cached_property
    def _circle_array(self) -> np.ndarray:
        if not self.cylinders:
            return np.zeros((0, 3))
        return np.array([(c.cx, c.cy, c.radius) for c in self.cylinders], dtype=float)

    def clearance(self, x: float, y: float) -> float:
        """Distance from a point to the nearest solid element (negative inside one)."""
        return float(_k.static_clearance(float(x), float(y), self._box_array, self._circle_array, 0.0))


def enclosure_walls(
    width: float,
    depth: float,
    *,
    thickness: float = 0.02,
    height: float = 0.5,
    doors: dict[str, list[tuple[float, float]]] | None = None,
    cx: float = 0.0,
    cy: float = 0.0,
    prefix: str = "",
    omit: tuple[str, ...] = (),
) -> tuple[Box, ...]:
    """The walls of a rectangular room whose *inside* is ``width`` × ``depth``, centred at (cx, cy).

    ``doors`` maps a side (``"north"``, ``"south"``, ``"east"``, ``"west"``) to a list of openings, each
    (offset of the opening's centre along the wall from the wall's middle, opening width). A wall with openings
    is split into pieces; the pieces that border an opening are of kind ``door_frame``. ``omit`` leaves sides
    out (a room that shares a wall with a neighbour built first).
    """
    doors = doors or {}
    unknown = (set(doors) | set(omit)) - {"north", "south", "east", "west"}
    if unknown:
        raise ValueError(f"unknown wall side(s) {sorted(unknown)}; allowed: north, south, east, west")
    t = thickness
    boxes: list[Box] = []
    hw, hd = width / 2.0, depth / 2.0
    # Each side: (axis along the wall, fixed coordinate, half length including the corners).
    sides = {
        "north": ("x", cy + hd + t / 2, hw + t),
        "south": ("x", cy - hd - t / 2, hw + t),
        "east": ("y", cx + hw + t / 2, hd),
        "west": ("y", cx - hw - t / 2, hd),
    }
    for side, (axis, fixed, half) in sides.items():
        if side in omit:
            continue
        solid = _solid_pieces(side, cx if axis == "x" else cy, half, t, sorted(doors.get(side, [])))
        for i, (lo, hi, frame) in enumerate(solid):
            mid, h = (lo + hi) / 2, (hi - lo) / 2
            kind: Kind = "door_frame" if frame else "wall"
            name = f"{prefix}{side}" + (f"_{i}" if len(solid) > 1 else "")
            if axis == "x":
                boxes.append(Box(name, mid, fixed, h, t / 2, height, kind))
            else:
                boxes.append(Box(name, fixed, mid, t / 2, h, height, kind))
    return tuple(boxes)


def _solid_pieces(
    side: str, centre: float, half: float, t: float, openings: list[tuple[float, float]]
) -> list[tuple[float, float, bool]]:
    """The intervals of solid wall along a side (absolute coordinates), each with whether it borders an opening;
    ``openings`` are (offset from the wall's middle, width), sorted."""
    cuts: list[tuple[float, float]] = []
    for off, w in openings:
        if w <= 0:
            raise ValueError(f"door width on {side} wall must be > 0, got {w}")
        lo, hi = centre + off - w / 2, centre + off + w / 2
        if lo < centre - half + t or hi > centre + half - t:
            raise ValueError(f"door at offset {off} (width {w}) does not fit in the {side} wall")
        cuts.append((lo, hi))
    solid: list[tuple[float, float, bool]] = []
    start = centre - half
    for lo, hi in cuts:
        if lo - start > 1e-9:
            solid.append((start, lo, True))
        start = hi
    if centre + half - start > 1e-9:
        solid.append((start, centre + half, bool(cuts)))
    return solid


# ------------------------------------------------------------------------------------------ free space
def clearance_grid(arena: Arena, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """:meth:`Arena.clearance` at every point of the grid ``xs`` × ``ys``, shape (len(ys), len(xs))."""
    return _k.clearance_grid(np.asarray(xs, float), np.asarray(ys, float), arena.box_arrays(), arena.circle_arrays())


def free_grid(arena: Arena, radius: float, resolution: float = 0.01) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(free, xs, ys): the cells of ``arena.bounds`` where a disc of ``radius`` fits (configuration space).

    A cell is free when its centre's clearance is at least ``radius + resolution / 2``: every point of the
    segment between two adjacent free centres is then at least ``radius`` from everything, so a 4-connected
    chain of free cells is a path the whole body can follow.
    """
    b = arena.bounds
    xs = np.arange(b.xmin + resolution / 2, b.xmax, resolution)
    ys = np.arange(b.ymin + resolution / 2, b.ymax, resolution)
    return clearance_grid(arena, xs, ys) >= radius + resolution / 2, xs, ys


def flood(free: np.ndarray, seed: np.ndarray) -> np.ndarray:
    """The free cells 4-connected to ``seed`` (a boolean mask of the same shape) through ``free``."""
    reached = seed & free
    while True:
        grown = reached.copy()
        grown[1:] |= reached[:-1]
        grown[:-1] |= reached[1:]
        grown[:, 1:] |= reached[:, :-1]
        grown[:, :-1] |= reached[:, 1:]
        grown &= free
        if np.array_equal(grown, reached):
            return reached
        reached = grown


def _rect_mask(rect: Rect, xs: np.ndarray, ys: np.ndarray, margin: float) -> np.ndarray:
    X, Y = np.meshgrid(xs, ys)
    return (rect.xmin + margin <= X) & (rect.xmax - margin >= X) & (rect.ymin + margin <= Y) & (rect.ymax - margin >= Y)


def unreachable_stages(
    arena: Arena, radius: float, *, start_clearance: float = 0.0, resolution: float = 0.01
) -> list[str]:
    """Why a robot of ``radius`` could fail to reach the arena's goals in order, as messages (empty: it can).

    Stage 0 starts from every free cell of the start regions where a robot may be placed (clearance
    ``radius + start_clearance``); each stage requires every one of its cells to be connected, through the free
    space, to the cells where the body lies wholly inside the next goal, which then start the next stage.
    Only ``arena.bounds`` is searched, so a goal must overlap the bounds by more than the body's diameter.
    """
    free, xs, ys = free_grid(arena, radius, resolution)
    start_free, _, _ = free_grid(arena, radius + start_clearance, resolution)
    stage = np.zeros_like(free)
    for reg in arena.start_regions:
        stage |= _rect_mask(reg, xs, ys, 0.0)
    stage &= start_free
    if not stage.any():
        return [f"no start region has room for a body of radius {radius} m"]
    problems = []
    for k, goal in enumerate(arena.goals):
        target = _rect_mask(goal, xs, ys, radius) & free
        if not target.any():
            problems.append(f"goal {k} {goal} has no free cell inside the bounds {arena.bounds}")
            break
        reach = flood(free, target)
        cut = stage & ~reach
        if cut.any():
            iy, ix = np.argwhere(cut)[0]
            problems.append(
                f"{int(cut.sum())} of {int(stage.sum())} cells of stage {k} cannot reach goal {k}, "
                f"e.g. ({xs[ix]:.2f}, {ys[iy]:.2f})"
            )
            break
        stage = target
    return problems
