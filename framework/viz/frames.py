"""Top-down frames of a running simulation, drawn with Pillow from the arena description (no renderer, no display).

A frame shows the arena (walls, door frames, obstacles, the goal regions lightly shaded, the start regions
outlined), every robot still in the world as a disc with its heading, its path so far in this cycle, its laser
fan (optional), the door it has recognised (the tracker's estimate, held in odometry, drawn where the robot
believes it is: the estimate's error is what odometry drift makes of it), its collisions in this cycle, and a
time stamp. Drawing a frame takes well under a millisecond, so recording costs little beside the simulation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ..runner.simulation import Simulation
from ..sim.geometry import Arena

__all__ = ["FrameDrawer", "draw_frame", "door_ends", "ROBOT_COLOURS"]

ROBOT_COLOURS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75)]
_KIND = {"wall": (120, 120, 115), "door_frame": (140, 90, 50), "obstacle": (77, 153, 77)}
_BACKGROUND = (250, 250, 247)
_GOAL = (222, 240, 222)
_START = (236, 236, 248)
_LASER = (240, 150, 150)
_LASER_FILL = (253, 228, 228)
_DOOR_ESTIMATE = (200, 0, 160)
_COLLISION = (220, 0, 0)
_HEADER_PX = 22


@dataclass(frozen=True)
class _View:
    """World metres to image pixels: y up in the world, down in the image."""

    scale: float
    x0: float
    y0: float
    top: int

    def px(self, x: float, y: float) -> tuple[float, float]:
        return ((x - self.x0) * self.scale, self.top - (y - self.y0) * self.scale)


class FrameDrawer:
    """Frames of one arena at ``size`` (width, height) pixels; the static part is drawn once.

    ``laser``: draw the laser fan (the area its beams sweep, outlined by their ends). Call :meth:`draw` with the simulation after each step you want a
    frame of; paths are kept per robot and restart with each cycle.
    """

    def __init__(self, arena: Arena, size: tuple[int, int] = (480, 480), *, laser: bool = True) -> None:
        w, h = int(size[0]), int(size[1])
        if w < 64 or h < 64:
            raise ValueError(f"frames must be at least 64 x 64 pixels, got {w} x {h}")
        self.arena, self.size, self.laser = arena, (w, h), laser
        b = arena.bounds
        margin = 6
        scale = min((w - 2 * margin) / (b.xmax - b.xmin), (h - _HEADER_PX - 2 * margin) / (b.ymax - b.ymin))
        cx, cy = (b.xmin + b.xmax) / 2, (b.ymin + b.ymax) / 2
        x0 = cx - w / 2 / scale
        top = _HEADER_PX + (h - _HEADER_PX) // 2
        self._view = _View(scale, x0, cy, top)
        self._font = _font(13)
        self._background = self._draw_static()
        self._paths: dict[int, list[tuple[float, float]]] = {}
        self._cycle: tuple[int | None, int] | None = None
        self._last_t = -1.0

    def _draw_static(self) -> Image.Image:
        # A palette image: every colour a frame uses is in its palette from the start (a GIF needs no
        # quantising, and every frame shares one palette); ImageDraw takes RGB colours on it.
        img = Image.new("P", self.size, 0)
        img.putpalette([c for colour in _palette() for c in colour])
        d = ImageDraw.Draw(img)
        v = self._view
        for g in self.arena.goals:
            d.rectangle(_box(v, g.xmin, g.ymin, g.xmax, g.ymax), fill=_GOAL)
        for s in self.arena.start_regions:
            d.rectangle(_box(v, s.xmin, s.ymin, s.xmax, s.ymax), fill=_START)
        for bx in self.arena.boxes:
            d.rectangle(
                _box(v, bx.cx - bx.hx, bx.cy - bx.hy, bx.cx + bx.hx, bx.cy + bx.hy),
                fill=_KIND.get(bx.kind, (90, 90, 90)),
            )
        for c in self.arena.cylinders:
            d.ellipse(_box(v, c.cx - c.radius, c.cy - c.radius, c.cx + c.radius, c.cy + c.radius), fill=_KIND[c.kind])
        return img

    def draw(self, sim: Simulation, label: str = "") -> np.ndarray:
        """An (height, width, 3) uint8 frame of ``sim`` now; ``label`` is added to the time stamp."""
        return np.asarray(self.draw_image(sim, label).convert("RGB"), dtype=np.uint8)

    def draw_image(self, sim: Simulation, label: str = "") -> Image.Image:
        """The frame as a Pillow palette ("P") image, every frame with the same palette."""
        if sim.arena is not self.arena:
            raise ValueError("this FrameDrawer was made for another arena")
        key = (sim.seed, sim.cycle)
        if key != self._cycle or sim.time < self._last_t:  # a new cycle (or a reset): paths start again
            self._paths = {}
            self._cycle = key
        self._last_t = sim.time
        img = self._background.copy()
        d = ImageDraw.Draw(img)
        v = self._view
        radius = sim.config.world.robot.radius
        for i, st in enumerate(sim.world.robots):
            path = self._paths.setdefault(i, [])
            if st.active:
                path.append(v.px(st.pose[0], st.pose[1]))
            colour = ROBOT_COLOURS[i % len(ROBOT_COLOURS)]
            if len(path) > 1:
                d.line(path, fill=_pale(colour), width=2)
            for c in st.collisions:
                _cross(d, v.px(c.x, c.y), 4, _COLLISION)
            obs = sim.observations[i] if i < len(sim.observations) else None
            if not st.active or obs is None:
                continue
            x, y, yaw = (float(a) for a in st.pose)
            if self.laser:  # the fan as one polygon: the robot, then every beam's end, rightmost first
                ang = yaw + obs.readings.laser_angles
                ends_x = x + obs.readings.laser * np.cos(ang)
                ends_y = y + obs.readings.laser * np.sin(ang)
                fan = [v.px(x, y), *(v.px(ex, ey) for ex, ey in zip(ends_x.tolist(), ends_y.tolist()))]
                d.polygon(fan, fill=_LASER_FILL, outline=_LASER)
            if obs.door is not None:
                self._door(d, obs.door, st.pose, obs.odom)
            r = radius * v.scale
            px, py = v.px(x, y)
            d.ellipse([px - r, py - r, px + r, py + r], fill=colour, outline=(20, 20, 20))
            d.line(
                [(px, py), v.px(x + radius * math.cos(yaw), y + radius * math.sin(yaw))], fill=(255, 255, 255), width=2
            )
        stamp = f"t = {sim.time:6.1f} s   cycle {sim.cycle + 1}" + (f"   {label}" if label else "")
        d.text((6, 4), stamp, fill=(0, 0, 0), font=self._font)
        return img

    def _door(self, d: ImageDraw.ImageDraw, door, pose: np.ndarray, odom: np.ndarray) -> None:
        a, b = door_ends(door, pose, odom)
        (ax, ay), (bx, by) = a, b
        length = math.hypot(bx - ax, by - ay) or 1.0
        mx, my = (ax + bx) / 2, (ay + by) / 2
        nx, ny = -(by - ay) / length, (bx - ax) / length  # the way through, as the tracker holds it
        v = self._view
        d.line([v.px(ax, ay), v.px(bx, by)], fill=_DOOR_ESTIMATE, width=3)
        d.line([v.px(mx, my), v.px(mx + 0.08 * nx, my + 0.08 * ny)], fill=_DOOR_ESTIMATE, width=2)


def door_ends(door: Any, pose: Any, odom: Any) -> tuple[tuple[float, float], tuple[float, float]]:
    """The two jambs of a door estimate (a :class:`~immunav.framework.TrackedDoor`, held in the odometry frame)
    in the world: moved by the transform that maps the robot's odometry onto its true pose, so the estimate is
    drawn where the robot believes the door is relative to itself."""
    dyaw = float(pose[2] - odom[2])
    c, s = math.cos(dyaw), math.sin(dyaw)
    half = door.width / 2

    def world(px: float, py: float) -> tuple[float, float]:
        rx, ry = px - float(odom[0]), py - float(odom[1])
        return float(pose[0]) + c * rx - s * ry, float(pose[1]) + s * rx + c * ry

    return (
        world(door.cx - half * door.ny, door.cy + half * door.nx),
        world(door.cx + half * door.ny, door.cy - half * door.nx),
    )


def draw_frame(sim: Simulation, size: tuple[int, int] = (480, 480), *, laser: bool = True) -> np.ndarray:
    """One frame of ``sim`` (a fresh :class:`FrameDrawer`; keep one to draw many, and to get the paths)."""
    if sim.arena is None:
        raise RuntimeError("nothing to draw: the simulation has not been reset")
    return FrameDrawer(sim.arena, size, laser=laser).draw(sim)


def _box(v: _View, xmin: float, ymin: float, xmax: float, ymax: float) -> list[float]:
    (x0, y1), (x1, y0) = v.px(xmin, ymin), v.px(xmax, ymax)
    return [x0, y0, max(x0, x1), max(y0, y1)]


def _palette() -> list[tuple[int, int, int]]:
    """Every colour a frame is drawn in, the background first (index 0)."""
    fixed = [_BACKGROUND, _GOAL, _START, *_KIND.values(), (90, 90, 90), _LASER, _LASER_FILL, _DOOR_ESTIMATE]
    fixed += [_COLLISION, (0, 0, 0), (20, 20, 20), (255, 255, 255)]
    fixed += [*ROBOT_COLOURS, *(_pale(c) for c in ROBOT_COLOURS)]
    return list(dict.fromkeys(fixed))


def _pale(colour: tuple[int, int, int]) -> tuple[int, int, int]:
    return tuple(int(c + (255 - c) * 0.45) for c in colour)  # type: ignore[return-value]


def _cross(d: ImageDraw.ImageDraw, at: tuple[float, float], r: float, colour: tuple[int, int, int]) -> None:
    x, y = at
    d.line([(x - r, y - r), (x + r, y + r)], fill=colour, width=2)
    d.line([(x - r, y + r), (x + r, y - r)], fill=colour, width=2)


def _font(size: int) -> ImageFont.ImageFont | ImageFont.FreeTypeFont:
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: one bitmap size only
        return ImageFont.load_default()
