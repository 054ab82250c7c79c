"""A planar ray caster in numpy, vectorised over robots and rays.

Rays start at each robot's centre and are intersected with the arena's axis-aligned boxes (slab method), its
cylinders and the other robots' bodies (ray-circle). Every solid element in our arenas is taller than the
sensors are mounted, so a planar cast equals PyBullet's 3-D ``rayTestBatch`` on the same bodies (a test checks
that to < 1 mm) at a fraction of the cost (``../shared/PERF-NOTES.md``: PyBullet rays cost 3–30 µs each).
"""

from __future__ import annotations

import numpy as np

from .geometry import Arena

__all__ = ["PlanarCaster"]

_TINY = 1e-12


class PlanarCaster:
    """Casts fans of rays from robot centres against a fixed arena and a set of moving robot discs."""

    def __init__(self, arena: Arena) -> None:
        boxes = arena.box_arrays()
        self._xmin, self._ymin, self._xmax, self._ymax = (boxes[:, k] for k in range(4))
        circles = arena.circle_arrays()
        self._cx, self._cy, self._cr = (circles[:, k] for k in range(3))

    def cast(self, origins: np.ndarray, yaws: np.ndarray, cos_off: np.ndarray, sin_off: np.ndarray,
             max_range: float, robot_radii: np.ndarray | None = None) -> np.ndarray:
        """Ranges (N, K) of K rays from each of N robots.

        ``origins`` (N, 2) and ``yaws`` (N,) are the robots' poses; ray k of robot i points at
        ``yaws[i] + offset[k]``, given as the cosines and sines of the offsets (precomputed by the sensor).
        When ``robot_radii`` (N,) is given, each robot's disc blocks the other robots' rays (never its own).
        A ray that hits nothing within ``max_range`` reads ``max_range``.
        """
        ch, sh = np.cos(yaws)[:, None], np.sin(yaws)[:, None]
        dx = ch * cos_off - sh * sin_off  # (N, K)
        dy = sh * cos_off + ch * sin_off
        ox, oy = origins[:, 0:1, None], origins[:, 1:2, None]  # (N, 1, 1)
        best = np.full(dx.shape, float(max_range))
        if self._xmin.size:
            # Slab method on (N, K, B); nudging zero components keeps the products finite.
            dxs = np.where(np.abs(dx) < _TINY, _TINY, dx)[..., None]
            dys = np.where(np.abs(dy) < _TINY, _TINY, dy)[..., None]
            tx1 = (self._xmin - ox) / dxs
            tx2 = (self._xmax - ox) / dxs
            ty1 = (self._ymin - oy) / dys
            ty2 = (self._ymax - oy) / dys
            tnear = np.maximum(np.minimum(tx1, tx2), np.minimum(ty1, ty2))
            tfar = np.minimum(np.maximum(tx1, tx2), np.maximum(ty1, ty2))
            hit = (tfar >= tnear) & (tfar > 0.0)
            t = np.where(hit, np.maximum(tnear, 0.0), np.inf).min(axis=-1)
            np.minimum(best, t, out=best)
        if self._cr.size:
            best = np.minimum(best, _ray_circles(ox, oy, dx, dy, self._cx, self._cy, self._cr, None))
        if robot_radii is not None and len(robot_radii) > 1:
            n = len(robot_radii)
            rc = _ray_circles(ox, oy, dx, dy, origins[:, 0], origins[:, 1], np.asarray(robot_radii),
                              np.eye(n, dtype=bool)[:, None, :])
            best = np.minimum(best, rc)
        return best


def _ray_circles(ox, oy, dx, dy, cx, cy, r, exclude):
    """Distance along unit rays (N, K) to the nearest of C circles; ``exclude`` (N, 1, C) masks circles out."""
    fx = ox - cx  # (N, 1, C)
    fy = oy - cy
    b = dx[..., None] * fx + dy[..., None] * fy  # (N, K, C)
    c = fx * fx + fy * fy - r * r
    disc = b * b - c
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    ok = (disc >= 0.0) & (t > 0.0)
    if exclude is not None:
        ok &= ~exclude
    return np.where(ok, t, np.inf).min(axis=-1)
