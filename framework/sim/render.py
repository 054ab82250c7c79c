"""Headless pictures of a world: a top-down view rendered by PyBullet's TinyRenderer (no display needed)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pybullet as p

from .world import World

__all__ = ["top_down", "check_render_size", "MAX_RENDER_SIDE"]

MAX_RENDER_SIDE = 4096  # pixels: a frame of 4096 x 4096 is 50 MB


def check_render_size(size: Any) -> tuple[int, int]:
    """``(width, height)``: two whole numbers 1 .. 4096 (a zero side would divide by zero when rendering)."""
    if not isinstance(size, (tuple, list)) or len(size) != 2:
        raise ValueError(f"render_size must be (width, height), got {size!r}")
    w, h = size[0], size[1]
    for v in (w, h):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 1 <= v <= MAX_RENDER_SIDE:
            raise ValueError(f"render_size must be two whole numbers 1 .. {MAX_RENDER_SIDE} pixels, got {size!r}")
    return int(w), int(h)


def top_down(world: World, width: int = 320, height: int = 240, margin: float = 0.15) -> np.ndarray:
    """An (height, width, 3) uint8 image of the whole arena seen from above (y up in the image)."""
    width, height = check_render_size((width, height))
    if not (np.isfinite(margin) and margin >= 0):
        raise ValueError(f"margin must be a finite number >= 0, got {margin!r}")
    if world.arena is None:
        raise RuntimeError("nothing to render: the world has not been reset")
    world.sync_bodies()
    b = world.arena.bounds
    cx, cy = (b.xmin + b.xmax) / 2, (b.ymin + b.ymax) / 2
    span = max(b.xmax - b.xmin, (b.ymax - b.ymin) * width / height) / 2 + margin
    view = p.computeViewMatrix([cx, cy, 5.0], [cx, cy, 0.0], [0, 1, 0], physicsClientId=world.client)
    proj = p.computeProjectionMatrix(
        -span, span, -span * height / width, span * height / width, 4.0, 6.0, physicsClientId=world.client
    )
    _, _, rgba, _, _ = p.getCameraImage(
        width, height, view, proj, renderer=p.ER_TINY_RENDERER, physicsClientId=world.client
    )
    return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()
