"""Compiled inner loops of the per-step hot path (numba), each a plain loop over robots × rays × elements.

The control loop runs these once per robot per 0.1 simulated second; written as numpy array expressions they
cost ~30 numpy calls per step whose fixed overhead (not arithmetic) dominated the loop (see
``benchmarks/throughput.py``). Compiled once per machine (``cache=True`` keeps the machine code on disk).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .nav_kernels import (  # the navigation pipeline's kernels, called through this module's names
    antigen_flags,
    antigen_flags_many,
    door_candidates,
    door_sightings,
    hypot_py,
    mean_abs_diff,
    observe_robots,
    push_speeds,
    stuck_flags,
    track_doors,
)

__all__ = [
    "cast_rays",
    "robots_block_rays",
    "clearances",
    "postprocess",
    "sense_planar",
    "door_candidates",
    "door_sightings",
    "wheel_commands",
    "static_clearance",
    "disc_overlaps",
    "kinematic_moves",
    "antigen_flags",
    "mean_abs_diff",
    "hypot_py",
    "track_doors",
    "antigen_flags_many",
    "goals_reached",
    "push_speeds",
    "stuck_flags",
    "observe_robots",
]


@njit(cache=True, nogil=True)
def cast_rays(poses, cos_off, sin_off, ray_max, boxes, circles, robot_radius, robots_block):
    """Ranges (n, K): rays from each robot's centre against boxes (B, 4: xmin, ymin, xmax, ymax), circles
    (C, 3: cx, cy, r) and, when ``robots_block``, the other robots' discs. No hit reads ``ray_max[k]``.

    Elements in the outer loop and rays in the inner one, so the compiler vectorises over rays; every ray still
    meets the elements in the same order, with the same operations, as ray-by-ray (tested bit-identical). An
    element farther from the robot than the longest ray is skipped: no ray can reach it, so the ranges are the
    same bit for bit (in a large arena most walls are out of reach)."""
    n, K, B, C = poses.shape[0], cos_off.shape[0], boxes.shape[0], circles.shape[0]
    out = np.empty((n, K))
    r2 = robot_radius * robot_radius
    reach = 0.0
    for k in range(K):
        reach = max(reach, ray_max[k])
    reach2 = (reach + 1e-9) * (reach + 1e-9)  # a hit's distance along a unit ray is at least the element's
    dxs, dys, ixs, iys = np.empty(K), np.empty(K), np.empty(K), np.empty(K)
    for i in range(n):
        ox, oy, yaw = poses[i, 0], poses[i, 1], poses[i, 2]
        ch, sh = math.cos(yaw), math.sin(yaw)
        best = out[i]
        for k in range(K):
            dx = ch * cos_off[k] - sh * sin_off[k]
            dy = sh * cos_off[k] + ch * sin_off[k]
            dxs[k], dys[k] = dx, dy
            ixs[k] = 1.0 / dx if dx != 0.0 else 1e300
            iys[k] = 1.0 / dy if dy != 0.0 else 1e300
            best[k] = ray_max[k]
        for b in range(B):  # slab test
            x0, x1, y0, y1 = boxes[b, 0] - ox, boxes[b, 2] - ox, boxes[b, 1] - oy, boxes[b, 3] - oy
            gx, gy = max(x0, 0.0, -x1), max(y0, 0.0, -y1)
            if gx * gx + gy * gy > reach2:
                continue
            for k in range(K):
                t1 = x0 * ixs[k]
                t2 = x1 * ixs[k]
                t3 = y0 * iys[k]
                t4 = y1 * iys[k]
                tnear = max(min(t1, t2), min(t3, t4))
                tfar = min(max(t1, t2), max(t3, t4))
                bk = best[k]
                if tnear <= tfar and 0.0 < tnear < bk:
                    bk = tnear
                best[k] = bk
        for c in range(C):
            fx, fy = ox - circles[c, 0], oy - circles[c, 1]
            if math.sqrt(fx * fx + fy * fy) - circles[c, 2] > reach + 1e-9:
                continue
            _disc_hits(best, dxs, dys, fx, fy, circles[c, 2] * circles[c, 2])
        if robots_block:
            for j in range(n):
                if j != i:
                    _disc_hits(best, dxs, dys, ox - poses[j, 0], oy - poses[j, 1], r2)
    return out


@njit(cache=True, nogil=True, inline="always")
def _disc_hits(best, dxs, dys, fx, fy, r2):
    """Shorten each ray (direction ``dxs, dys``; origin offset ``fx, fy`` from a disc's centre) to where it first
    enters the disc of squared radius ``r2``."""
    q = fx * fx + fy * fy - r2
    for k in range(best.shape[0]):
        bb = dxs[k] * fx + dys[k] * fy
        disc = bb * bb - q
        if disc >= 0.0:
            t = -bb - math.sqrt(disc)
            if 0.0 < t < best[k]:
                best[k] = t


@njit(cache=True, nogil=True, inline="always")
def _bucket(x, lo0, scale, nb):
    """The bucket of ``x`` in :func:`_bucket_starts`' table: monotone in x, clipped to [0, nb]."""
    v = (x - lo0) * scale
    if not v > 0.0:
        return 0
    if v >= nb:
        return nb
    return int(v)


@njit(cache=True, nogil=True)
def _bucket_starts(a, nb):
    """For sorted ``a``, a table of nb + 1 buckets over [a[0], a[-1]]: ``starts[b]`` is the first index whose
    bucket is >= b. Every element before ``starts[_bucket(x)]`` is < x (the bucket is monotone), so a search
    for x starts there and steps forward over the few elements of its own bucket: ``np.searchsorted``'s result
    in a constant number of steps instead of a binary search's unpredictable branches."""
    K = a.shape[0]
    lo0 = a[0]
    span = a[K - 1] - lo0
    scale = nb / span if span > 0.0 else 0.0
    starts = np.empty(nb + 1, dtype=np.int64)
    m = 0
    for b in range(nb + 1):
        while m < K and _bucket(a[m], lo0, scale, nb) < b:
            m += 1
        starts[b] = m
    return starts, lo0, scale


@njit(cache=True, nogil=True, inline="always")
def _atan2_approx(y, x):
    """atan2(y, x) within 2e-6 rad (measured over the circle: 1.7e-6), about a third of libm's cost: octant
    reduction and an odd polynomial for atan on [0, 1]. For ray windows only, whose margin (1 mrad) is far wider."""
    ax, ay = abs(x), abs(y)
    if ax == 0.0 and ay == 0.0:
        return 0.0
    swap = ay > ax
    z = ax / ay if swap else ay / ax
    z2 = z * z
    a = z * (
        0.99997726 + z2 * (-0.33262347 + z2 * (0.19354346 + z2 * (-0.11643287 + z2 * (0.05265332 - z2 * 0.01172120))))
    )
    if swap:
        a = 0.5 * math.pi - a
    if x < 0.0:
        a = math.pi - a
    return -a if y < 0.0 else a


@njit(cache=True, nogil=True, inline="always")
def _window_hits(out, i, bearing, half, fx, fy, ch, sh, cos_off, sin_off, sorted_off, order, q, near, every,
                 starts, lo0, scale):  # fmt: skip
    """Shorten robot i's rays (heading cos ``ch``, sin ``sh``; each ray's direction made as :func:`cast_rays` makes
    it) that enter the disc at offset (fx, fy) from its centre (``q`` = |f|² − r²), testing the rays within
    ``half`` of ``bearing`` (relative to the heading; all of them if ``every``). A ray already shorter than ``near`` (the disc's nearest point, less a margin far beyond
    rounding) cannot be shortened by it and is passed over untested."""
    K = sorted_off.shape[0]
    two_pi = 2.0 * math.pi
    first, last = sorted_off[0], sorted_off[K - 1]
    if every:
        lo, hi = first - 1.0, last + 1.0
    else:
        bearing -= two_pi * math.floor((bearing + math.pi) / two_pi)  # into [-pi, pi)
        lo, hi = bearing - half, bearing + half
    for shift in (0.0, two_pi, -two_pi):  # the window may wrap across ±pi
        if (shift > 0.0 and lo + two_pi > last) or (shift < 0.0 and hi - two_pi < first):
            continue  # no ray that far round
        x = lo + shift  # a = np.searchsorted(sorted_off, x), from the bucket table
        nb = starts.shape[0] - 1
        a = starts[_bucket(x, lo0, scale, nb)]
        while a < K and sorted_off[a] < x:
            a += 1
        x = hi + shift  # b = np.searchsorted(sorted_off, x, side="right")
        b = starts[_bucket(x, lo0, scale, nb)]
        while b < K and sorted_off[b] <= x:
            b += 1
        for m in range(a, b):
            k = order[m]
            best = out[i, k]
            if best <= near:
                continue
            dx = ch * cos_off[k] - sh * sin_off[k]
            dy = sh * cos_off[k] + ch * sin_off[k]
            bb = dx * fx + dy * fy
            disc = bb * bb - q
            if disc >= 0.0:
                t = -bb - math.sqrt(disc)
                if 0.0 < t < best:
                    out[i, k] = t


@njit(cache=True, nogil=True)
def robots_block_rays(out, poses, cos_off, sin_off, sorted_off, order, robot_radius, reach):
    """Shorten ``out`` (n, K), rays cast against the static elements only, where another robot's disc is hit
    first: the same ranges as :func:`cast_rays` with ``robots_block`` (bit for bit), without its n² × K loop.

    For each pair (i, j) within ``reach`` (the longest ray) of each other, only the rays whose angle lies within
    the disc's angular radius of the bearing (bounded above by r/√(d² − r²) = tan(asin(r/d)), plus 1 mrad, far
    beyond rounding and the bearing's approximation, :func:`_atan2_approx`) can touch it; they are found in
    ``sorted_off`` (the ray offsets in increasing order, ``order`` their indices) from a table of buckets
    (:func:`_bucket_starts`). Every ray
    tested meets the disc with the same operations as in :func:`cast_rays`, so a wider window tests more rays
    but changes no range. Each pair is set up once for both robots (j's offset from i is exactly minus i's from
    j, its bearing the opposite one). The cost is n²/2 squared-distance tests plus the rays that can hit.
    """
    n, K = poses.shape[0], cos_off.shape[0]
    r2 = robot_radius * robot_radius
    far = reach + 1e-6 + robot_radius
    far2 = far * far * (1.0 + 1e-9)  # squared: a pair beyond it is beyond the exact test below too
    starts, lo0, scale = _bucket_starts(sorted_off, 2 * K)
    # Each ray's direction is made again where it is tested: (n, rays) tables of them were slower, the partner's
    # rows falling out of the cache at 256 robots.
    ch, sh = np.empty(n), np.empty(n)
    for i in range(n):
        ch[i], sh[i] = math.cos(poses[i, 2]), math.sin(poses[i, 2])
    for i in range(n):
        ox, oy = poses[i, 0], poses[i, 1]
        for j in range(i + 1, n):
            fx, fy = ox - poses[j, 0], oy - poses[j, 1]
            q = fx * fx + fy * fy
            if q > far2:
                continue
            d = math.sqrt(q)
            if d - robot_radius > reach + 1e-6:
                continue  # every hit would be beyond the longest ray
            every = d <= robot_radius * 1.001  # touching or overlapping: every ray
            theta, half = 0.0, 0.0
            if not every:
                theta = _atan2_approx(-fy, -fx)  # i to j, within 2e-6 rad: inside the margin
                half = robot_radius / math.sqrt(q - r2) + 1e-3
            qr = fx * fx + fy * fy - r2
            near = d - robot_radius - 1e-9  # a hit is never nearer than the disc's nearest point
            _window_hits(out, i, theta - poses[i, 2], half, fx, fy, ch[i], sh[i], cos_off, sin_off, sorted_off, order,
                         qr, near, every, starts, lo0, scale)  # fmt: skip
            _window_hits(out, j, theta + math.pi - poses[j, 2], half, -fx, -fy, ch[j], sh[j], cos_off, sin_off,
                         sorted_off, order, qr, near, every, starts, lo0, scale)  # fmt: skip
    return out


@njit(cache=True, nogil=True)
def static_clearance(x, y, boxes, circles, robot_radius):
    """Distance from a body of ``robot_radius`` at (x, y) to the nearest box or circle (negative: overlap; a
    centre inside a box is as deep as its distance to the box's nearest side). The one point-to-element distance
    of the project: the arena's clearance maps and the control loop both use it."""
    best = 1e300
    for b in range(boxes.shape[0]):
        dx = max(boxes[b, 0] - x, 0.0, x - boxes[b, 2])
        dy = max(boxes[b, 1] - y, 0.0, y - boxes[b, 3])
        if dx == 0.0 and dy == 0.0:
            d = -min(x - boxes[b, 0], boxes[b, 2] - x, y - boxes[b, 1], boxes[b, 3] - y)
        else:
            d = math.sqrt(dx * dx + dy * dy)
        if d < best:
            best = d
    for c in range(circles.shape[0]):
        d = math.hypot(x - circles[c, 0], y - circles[c, 1]) - circles[c, 2]
        if d < best:
            best = d
    return best - robot_radius


@njit(cache=True, nogil=True)
def disc_overlaps(x, y, radius, boxes, circles, poses, active, skip, out):
    """The elements a disc of ``radius`` at (x, y) penetrates: boxes (B, 4), circles (C, 3) and the discs of the
    same radius at ``poses[j]`` for every ``active[j]``, ``j != skip``. Writes one row per element into ``out``
    ((B + C + N, 4) or more): kind (0 box, 1 circle, 2 robot), its index, and the point of the element nearest
    the disc's centre (a contact point on the other element); returns the number of rows. Touching is not
    penetrating: a gap of exactly zero is no overlap."""
    k = 0
    for b in range(boxes.shape[0]):
        x0, y0, x1, y1 = boxes[b, 0], boxes[b, 1], boxes[b, 2], boxes[b, 3]
        px, py = min(max(x, x0), x1), min(max(y, y0), y1)
        dx, dy = x - px, y - py
        if dx == 0.0 and dy == 0.0:  # the centre is inside: the nearest side's point
            sides = (x - x0, x1 - x, y - y0, y1 - y)
            m = min(sides)
            if m == sides[0]:
                px = x0
            elif m == sides[1]:
                px = x1
            elif m == sides[2]:
                py = y0
            else:
                py = y1
        elif dx * dx + dy * dy >= radius * radius:
            continue
        out[k, 0], out[k, 1], out[k, 2], out[k, 3] = 0.0, b, px, py
        k += 1
    for c in range(circles.shape[0]):
        cx, cy, cr = circles[c, 0], circles[c, 1], circles[c, 2]
        d = math.hypot(x - cx, y - cy)
        if d - cr < radius:
            ux, uy = ((x - cx) / d, (y - cy) / d) if d > 0.0 else (1.0, 0.0)
            out[k, 0], out[k, 1], out[k, 2], out[k, 3] = 1.0, c, cx + cr * ux, cy + cr * uy
            k += 1
    far2 = 4.0 * radius * radius * (1.0 + 1e-9)  # squared, with a margin far beyond hypot's rounding
    for j in range(poses.shape[0]):
        if j == skip or not active[j]:
            continue
        jx, jy = poses[j, 0], poses[j, 1]
        if (x - jx) * (x - jx) + (y - jy) * (y - jy) >= far2:
            continue  # apart: the exact test below would say so too
        d = math.hypot(x - jx, y - jy)
        if d < 2.0 * radius:
            ux, uy = ((x - jx) / d, (y - jy) / d) if d > 0.0 else (1.0, 0.0)
            out[k, 0], out[k, 1], out[k, 2], out[k, 3] = 2.0, j, jx + radius * ux, jy + radius * uy
            k += 1
    return k


@njit(cache=True, nogil=True, inline="always")
def _unicycle(x, y, yaw, v, w, t):
    """Exact unicycle motion for time t at forward speed v and turn rate w."""
    if abs(w) < 1e-9:
        return x + v * t * math.cos(yaw), y + v * t * math.sin(yaw), yaw
    nyaw = yaw + w * t
    rad = v / w
    return x + rad * (math.sin(nyaw) - math.sin(yaw)), y - rad * (math.cos(nyaw) - math.cos(yaw)), nyaw


@njit(cache=True, nogil=True)
def kinematic_moves(idx, poses, odoms, path, cmd, clear, reach, wheel_radius, track, T, radius, boxes, circles, active):
    """One control period of kinematic motion for the robots ``idx``, in order, in place: the unicycle move of
    each robot's wheel command (N, 2); where its clearance ``clear[i]`` at the last sensing is below ``reach``,
    the largest free fraction of it (1, 1/2, 1/4; free: :func:`disc_overlaps` finds nothing, the robots before
    it in ``idx`` already at their new poses), else a turn on the spot. Then the pose (yaw wrapped), the
    odometry (encoder speed along the mean gyro heading) and ``path[i]`` (the distance moved).

    Returns the contacts met on the way, one row each: (robot, fraction tried, kind, element, x, y), in order
    (:func:`disc_overlaps`' kinds and points)."""
    B, C, n = boxes.shape[0], circles.shape[0], poses.shape[0]
    buf = np.empty((B + C + n, 4))
    hits = np.empty((16, 6))
    nh = 0
    for ii in range(idx.shape[0]):
        i = idx[ii]
        v = wheel_radius * (cmd[i, 0] + cmd[i, 1]) * 0.5
        w = wheel_radius * (cmd[i, 1] - cmd[i, 0]) / track
        x, y, yaw = poses[i, 0], poses[i, 1], poses[i, 2]
        if clear[i] >= reach:
            nx, ny, nyaw = _unicycle(x, y, yaw, v, w, T)
        else:
            free = False
            nx, ny, nyaw = x, y, yaw
            for f in range(3):
                frac = 1.0 if f == 0 else (0.5 if f == 1 else 0.25)
                nx, ny, nyaw = _unicycle(x, y, yaw, v, w, T * frac)
                k = disc_overlaps(nx, ny, radius, boxes, circles, poses, active, i, buf)
                if k == 0:
                    free = True
                    break
                if nh + k > hits.shape[0]:
                    grown = np.empty((2 * (nh + k), 6))
                    grown[:nh] = hits[:nh]
                    hits = grown
                for r in range(k):
                    hits[nh, 0], hits[nh, 1] = i, frac
                    hits[nh, 2], hits[nh, 3], hits[nh, 4], hits[nh, 5] = buf[r, 0], buf[r, 1], buf[r, 2], buf[r, 3]
                    nh += 1
            if not free:  # not even a quarter of the move is free: turn on the spot (a disc always can)
                nx, ny, nyaw = x, y, yaw + w * T
        path[i] += math.hypot(nx - x, ny - y)
        nyaw = math.atan2(math.sin(nyaw), math.cos(nyaw))
        oyaw = odoms[i, 2]
        mid = (oyaw + nyaw) / 2 if abs(nyaw - oyaw) < math.pi else nyaw
        odoms[i, 0] += v * T * math.cos(mid)
        odoms[i, 1] += v * T * math.sin(mid)
        odoms[i, 2] = nyaw
        poses[i, 0], poses[i, 1], poses[i, 2] = nx, ny, nyaw
    return hits[:nh]


@njit(cache=True, nogil=True)
def clearance_grid(xs, ys, boxes, circles):
    """:func:`static_clearance` of a point at every (ys[j], xs[i]), shape (len(ys), len(xs))."""
    out = np.empty((ys.shape[0], xs.shape[0]))
    for j in range(ys.shape[0]):
        for i in range(xs.shape[0]):
            out[j, i] = static_clearance(xs[i], ys[j], boxes, circles, 0.0)
    return out


@njit(cache=True, nogil=True)
def clearances(poses, boxes, circles, robot_radius, active):
    """Exact distance (n,) from each robot's body edge to the nearest box, circle or other active robot."""
    n = poses.shape[0]
    out = np.empty(n)
    for i in range(n):
        x, y = poses[i, 0], poses[i, 1]
        best = static_clearance(x, y, boxes, circles, 0.0)
        for j in range(n):
            if j != i and active[j]:
                dx, dy = x - poses[j, 0], y - poses[j, 1]
                bound = best + robot_radius  # a centre farther than this cannot be nearer than best
                if bound <= 0.0 or dx * dx + dy * dy > bound * bound * (1.0 + 1e-9):
                    continue  # (squared, with a margin far beyond rounding: the same result as hypot's)
                d = math.hypot(dx, dy) - robot_radius
                if d < best:
                    best = d
        out[i] = best - robot_radius
    return out


@njit(cache=True, nogil=True)
def postprocess(ranges, n_laser, n_sonar, rays_per_cone, z, noise_std, reading_max):
    """Readings (n, n_laser + n_sonar): laser beams as cast, each sonar the nearest ray of its cone, plus
    Gaussian noise ``noise_std * z`` (z standard normal, same shape), clipped to [0, reading_max]."""
    n = ranges.shape[0]
    out = np.empty((n, n_laser + n_sonar))
    for i in range(n):
        for k in range(n_laser):
            out[i, k] = ranges[i, k]
        for s in range(n_sonar):
            m = 1e300
            base = n_laser + s * rays_per_cone
            for r in range(rays_per_cone):
                if ranges[i, base + r] < m:
                    m = ranges[i, base + r]
            out[i, n_laser + s] = m
        for k in range(n_laser + n_sonar):
            v = min(out[i, k], reading_max[k]) + noise_std[k] * z[i, k]
            out[i, k] = min(max(v, 0.0), reading_max[k])
    return out


@njit(cache=True, nogil=True)
def sense_planar(
    poses,
    cos_off,
    sin_off,
    ray_max,
    boxes,
    circles,
    robot_radius,
    sorted_off,
    order,
    cast_range,
    n_laser,
    n_sonar,
    rays_per_cone,
    z,
    noise_std,
    reading_max,
    clear_out,
):
    """One robot group's planar sensing in one call: :func:`clearances` into ``clear_out`` (n,), the rays
    (:func:`cast_rays`, then :func:`robots_block_rays` when there are several robots) and :func:`postprocess`.
    Returns the readings (n, n_laser + n_sonar), freshly allocated (readings outlive the step)."""
    n = poses.shape[0]
    active = np.ones(n, dtype=np.bool_)
    clear_out[:] = clearances(poses, boxes, circles, robot_radius, active)
    ranges = cast_rays(poses, cos_off, sin_off, ray_max, boxes, circles, robot_radius, False)
    if n > 1:
        robots_block_rays(ranges, poses, cos_off, sin_off, sorted_off, order, robot_radius, cast_range)
    return postprocess(ranges, n_laser, n_sonar, rays_per_cone, z, noise_std, reading_max)


@njit(cache=True, nogil=True)
def wheel_commands(cmd, vmax, noise, z):
    """In place: every command clipped to ±vmax (NaN stays NaN, as with ``np.minimum``/``np.maximum``), then
    scaled by ``1 + noise · z`` (z standard normal, same shape) when ``noise`` > 0."""
    for i in range(cmd.shape[0]):
        for k in range(cmd.shape[1]):
            c = cmd[i, k]
            if c > vmax:
                c = vmax
            elif c < -vmax:
                c = -vmax
            if noise > 0:
                c = c * (1.0 + noise * z[i, k])
            cmd[i, k] = c


@njit(cache=True, nogil=True)
def goals_reached(idx, poses, goal_index, goals, radius):
    """Advance ``goal_index[i]`` of each robot ``i`` in ``idx`` whose disc now lies wholly inside its next goal
    (``goals`` (G, 4): xmin, ymin, xmax, ymax, in order; :meth:`~immunav.framework.sim.geometry.Rect.contains_disc`);
    returns the robots that advanced."""
    out = np.empty(idx.shape[0], dtype=np.int64)
    m = 0
    for i in idx:
        g = goal_index[i]
        if g < goals.shape[0]:
            x, y = poses[i, 0], poses[i, 1]
            if goals[g, 0] + radius <= x <= goals[g, 2] - radius and goals[g, 1] + radius <= y <= goals[g, 3] - radius:
                goal_index[i] = g + 1
                out[m] = i
                m += 1
    return out[:m]


@njit(cache=True, nogil=True)
def encode_flat(robots, sensed_ids, block, flags, door_state, door, odoms, in_contact, n_laser, n_sonar, laser_div,
                sonar_div, door_div, door_max):  # fmt: skip
    """The envs' flat observations of ``robots`` (float32, one row each; :mod:`~immunav.framework.envs.spaces`), as
    :meth:`~immunav.framework.envs.spaces.ObservationEncoder.encode` makes each, value for value. Robot i's
    readings and antigen flags are the rows of ``block`` and ``flags`` where ``sensed_ids`` holds i (a robot that
    is not there has left: the zero row); the laser is divided by ``laser_div`` and the sonar by ``sonar_div`` in
    float64 (1.0: as read); its recognised door (``door_state[i, 0]``, ``door[i]``) is seen from its odometry
    ``odoms[i]`` (bearing / π, and the distance clipped at ``door_max`` over ``door_div``); then its contact flag."""
    m = robots.shape[0]
    na = flags.shape[1]
    d0 = n_laser + n_sonar + na
    out = np.zeros((m, d0 + 4), dtype=np.float32)
    row = np.full(door_state.shape[0], -1, dtype=np.int64)
    for r in range(sensed_ids.shape[0]):
        row[sensed_ids[r]] = r
    for a in range(m):
        i = robots[a]
        r = row[i]
        if r < 0:
            continue
        for k in range(n_laser):
            out[a, k] = block[r, k] / laser_div
        for k in range(n_sonar):
            out[a, n_laser + k] = block[r, n_laser + k] / sonar_div
        for k in range(na):
            out[a, n_laser + n_sonar + k] = 1.0 if flags[r, k] else 0.0
        if door_state[i, 0] == 1:  # TrackedDoor.bearing_distance, the same operations
            rx, ry = door[i, 0] - odoms[i, 0], door[i, 1] - odoms[i, 1]
            b = math.atan2(ry, rx) - odoms[i, 2]
            bearing = math.atan2(math.sin(b), math.cos(b))
            out[a, d0] = 1.0
            out[a, d0 + 1] = bearing / math.pi
            out[a, d0 + 2] = min(hypot_py(rx, ry), door_max) / door_div
        if in_contact[i]:
            out[a, d0 + 3] = 1.0
    return out


__all__ += ["encode_flat"]
