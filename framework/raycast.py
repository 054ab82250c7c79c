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
        # Slab bounds stacked as (2, B, 1, 1): axis 0 is x / y, so both slabs are computed in one operation,
        # and boxes come before robots and rays so the reduction over boxes is a cheap row-wise minimum.
        boxes = arena.box_arrays()
        self._lo = np.stack([boxes[:, 0], boxes[:, 1]])[:, :, None, None].copy()
        self._hi = np.stack([boxes[:, 2], boxes[:, 3]])[:, :, None, None].copy()
        circles = arena.circle_arrays()
        self._cx, self._cy, self._cr = (circles[:, k, None, None].copy() for k in range(3))

    def cast(self, origins: np.ndarray, yaws: np.ndarray, cos_off: np.ndarray, sin_off: np.ndarray,
             max_range: float, robot_radii: np.ndarray | None = None) -> np.ndarray:
        """Ranges (N, K) of K rays from each of N robots.

        ``origins`` (N, 2) and ``yaws`` (N,) are the robots' poses; ray k of robot i points at
        ``yaws[i] + offset[k]``, given as the cosines and sines of the offsets (precomputed by the sensor).
        When ``robot_radii`` (N,) is given, each robot's disc blocks the other robots' rays (never its own).
        A ray that hits nothing within ``max_range`` reads ``max_range``.
        """
        n = len(yaws)
        c, s = np.cos(yaws)[:, None], np.sin(yaws)[:, None]
        d = np.empty((2, n, cos_off.size))
        np.subtract(c * cos_off, s * sin_off, out=d[0])
        np.add(s * cos_off, c * sin_off, out=d[1])
        o = origins.T[:, None, :, None]  # (2, 1, N, 1)
        best = np.full((n, cos_off.size), float(max_range))
        if self._lo.size:
            # Slab method on (2, B, N, K). A ray starts outside every box (a robot cannot be inside a wall), so
            # it hits a box at t_near exactly when t_near <= t_far and t_near > 0.
            inv = 1.0 / np.where(d == 0.0, _TINY, d)[:, None]
            t1 = (self._lo - o) * inv
            t2 = (self._hi - o) * inv
            tmin = np.minimum(t1, t2)
            np.maximum(t1, t2, out=t1)
            tnear = np.maximum(tmin[0], tmin[1])
            tfar = np.minimum(t1[0], t1[1])
            miss = tfar < tnear
            miss |= tnear <= 0.0
            tnear[miss] = np.inf
            np.minimum(best, tnear.min(axis=0), out=best)
        if self._cr.size:
            np.minimum(best, _ray_circles(o[0], o[1], d[0], d[1], self._cx, self._cy, self._cr, None), out=best)
        if robot_radii is not None and n > 1:
            rc = _ray_circles(o[0], o[1], d[0], d[1], origins[:, 0, None, None], origins[:, 1, None, None],
                              np.asarray(robot_radii, dtype=float)[:, None, None],
                              np.eye(n, dtype=bool)[:, :, None])
            np.minimum(best, rc, out=best)
        return best


def _ray_circles(ox, oy, dx, dy, cx, cy, r, exclude):
    """Distance along unit rays (N, K) to the nearest of C circles (C, 1, 1); ``exclude`` (C, N, 1) masks."""
    fx = ox - cx  # (C, N, 1)
    fy = oy - cy
    b = dx * fx + dy * fy  # (C, N, K)
    c = fx * fx + fy * fy - r * r
    disc = b * b - c
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    miss = disc < 0.0
    miss |= t <= 0.0
    if exclude is not None:
        miss |= exclude
    t[miss] = np.inf
    return t.min(axis=0)
