"""Headless pictures of a world: a top-down view rendered by PyBullet's TinyRenderer (no display needed)."""

from __future__ import annotations

import numpy as np
import pybullet as p

from .world import World

__all__ = ["top_down"]


def top_down(world: World, width: int = 320, height: int = 240, margin: float = 0.15) -> np.ndarray:
    """An (height, width, 3) uint8 image of the whole arena seen from above (y up in the image)."""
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
