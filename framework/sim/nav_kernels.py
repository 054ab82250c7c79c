"""Compiled kernels of each robot's navigation pipeline (numba): door sightings in a scan (paper eqs. 3–8) and the
door trackers, the antigens, the stuck detector's windows, and the whole per-step pipeline of a world's robots in
one call (:func:`observe_robots`). Re-exported by :mod:`.kernels`, whose names the simulation calls.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "door_candidates",
    "door_sightings",
    "antigen_flags",
    "mean_abs_diff",
    "hypot_py",
    "track_doors",
    "antigen_flags_many",
    "push_speeds",
    "stuck_flags",
    "observe_robots",
]


@njit(cache=True, nogil=True)
def door_candidates(r, jump, margin):
    """(right, left) beam index pairs of near → far → near patterns: beam ``right`` near and ``right + 1``
    far, beam ``left - 1`` far and ``left`` near (the first such after ``right``), every beam strictly between
    reaching ``margin`` beyond both."""
    n = r.shape[0]
    out = np.empty((n, 2), dtype=np.int64)
    m = 0
    i = 0
    while i < n - 1:
        if r[i + 1] - r[i] > jump:
            j = i + 1
            while j < n - 1 and not (r[j] - r[j + 1] > jump):
                j += 1
            if j >= n - 1:
                break
            left = j + 1
            lim = max(r[i], r[left]) + margin
            ok = True
            for k in range(i + 1, left):
                if r[k] < lim:
                    ok = False
                    break
            if ok:
                out[m, 0] = i
                out[m, 1] = left
                m += 1
        i += 1
    return out[:m]


@njit(cache=True, nogil=True)
def door_sightings(r, angles, width, tol, jump, margin, bias_k, ox, oy, oyaw):
    """Every door in one scan (paper eqs. 3, 6, 7, 8; :func:`~immunav.framework.detect_doors` documents the rules),
    nearest first (a stable sort on h), one row each:

    ``d, h, x, left_bearing, left_x, left_y, right_x, right_y`` (robot frame; ``x`` the left post's range),
    ``left_index, right_index``, then the posts in the odometry frame of pose ``(ox, oy, oyaw)``:
    ``centre_x, centre_y, left - right (x, y)``.

    The same floating-point operations in the same order as the pure-Python formulas of ``nav/door.py``, so
    results are bit-identical to them (tested). Eq. 8's angle is left to the caller: its ``(d / 2) ** 2`` is
    libm's ``pow`` in Python, which LLVM would turn into a product that differs in the last bit.
    """
    pairs = door_candidates(r, jump, margin)
    n = angles.shape[0]
    step = abs(angles[1] - angles[0]) if n > 1 else 0.0
    out = np.empty((pairs.shape[0], 14))
    m = 0
    c, sn = math.cos(oyaw), math.sin(oyaw)
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        y, x = r[i], r[j]
        theta = angles[j] - angles[i]
        if x <= 0 or y <= 0:
            continue
        v = x * x + y * y - 2.0 * x * y * math.cos(theta)  # eq. 3
        d = math.sqrt(v if not v < 0.0 else 0.0)
        v = x * x / 2.0 + y * y / 2.0 - d * d / 4.0  # eq. 6
        h = math.sqrt(v if not v < 0.0 else 0.0)
        if h <= 1e-6 or abs(d - width - bias_k * h * step) > tol:
            continue
        aj, ai = angles[j], angles[i]
        l0, l1 = x * math.cos(aj), x * math.sin(aj)
        r0, r1 = y * math.cos(ai), y * math.sin(ai)
        lx, ly = ox + c * l0 - sn * l1, oy + sn * l0 + c * l1
        rx, ry = ox + c * r0 - sn * r1, oy + sn * r0 + c * r1
        row = out[m]
        row[0], row[1], row[2], row[3] = d, h, x, aj
        row[4], row[5], row[6], row[7] = l0, l1, r0, r1
        row[8], row[9] = j, i
        row[10], row[11], row[12], row[13] = (lx + rx) / 2, (ly + ry) / 2, lx - rx, ly - ry
        # insertion into place by h: stable, and m is rarely above 2
        q = m
        while q > 0 and out[q - 1, 1] > h:
            q -= 1
        if q < m:
            tmp = out[m].copy()
            for z in range(m, q, -1):
                out[z] = out[z - 1]
            out[q] = tmp
        m += 1
    return out[:m]


@njit(cache=True, nogil=True)
def antigen_flags(laser, sonar, left0, left1, centre0, centre1, right0, right1, rear, lim, avtol, door_known, stuck):
    """The 9 antigen flags of :mod:`.antigens` (see its table) from one robot's readings."""
    a = np.zeros(9, dtype=np.bool_)
    mean = laser.sum() / laser.shape[0]
    a[0] = mean > avtol
    a[6] = not a[0]
    a[1] = door_known
    a[2] = not door_known
    a[3] = laser[left0:left1].min() < lim
    a[4] = laser[centre0:centre1].min() < lim
    a[5] = laser[right0:right1].min() < lim
    a[7] = stuck
    m = 1e300
    for k in rear:
        if sonar[k] < m:
            m = sonar[k]
    a[8] = m < lim
    return a


@njit(cache=True, nogil=True)
def mean_abs_diff(a, b):
    """Mean of |a - b| over two equal-length arrays."""
    s = 0.0
    for k in range(a.shape[0]):
        s += abs(a[k] - b[k])
    return s / a.shape[0]


_DBL_MIN = 2.2250738585072014e-308


@njit(cache=True, nogil=True, inline="always")
def _two_square(x):
    """x² as an exact double-length (hi, lo) pair (Dekker's product with Veltkamp's split)."""
    t = x * 134217729.0  # 2**27 + 1
    hi = t - (t - x)
    lo = x - hi
    p = hi * hi
    q = hi * lo + lo * hi
    z = p + q
    return z, p - z + q + lo * lo


@njit(cache=True, nogil=True)
def hypot_py(x, y):
    """CPython's ``math.hypot(x, y)``, bit for bit: its algorithm (a power-of-two scaling, the squares and their
    sum in double length, one differential correction after the square root). numba's ``math.hypot`` is libm's,
    which differs from CPython's in the last bit about once in 200 pairs; compiled code that must equal a Python
    reference exactly (the door trackers) uses this one. Tested against ``math.hypot`` over normal magnitudes
    (a subnormal result may differ in its last bit: scaled up and back, not as CPython rounds it)."""
    ax, ay = abs(x), abs(y)
    if math.isinf(ax) or math.isinf(ay):
        return math.inf
    if math.isnan(ax) or math.isnan(ay):
        return math.nan
    mx = max(ax, ay)
    if mx == 0.0:
        return mx
    unit = 1.0
    if mx < _DBL_MIN:  # subnormal: scaled up to normal first
        ax, ay, mx, unit = ax / _DBL_MIN, ay / _DBL_MIN, mx / _DBL_MIN, _DBL_MIN
    scale = math.ldexp(1.0, -math.frexp(mx)[1])
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    for v in (ax * scale, ay * scale):
        hi, lo = _two_square(v)
        s = csum + hi
        frac2 += hi - (s - csum)
        frac1 += lo
        csum = s
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _two_square(h)
    s = csum - hi
    frac2 += -hi - (s - csum)
    frac1 -= lo
    csum = s
    h += (csum - 1.0 + (frac1 + frac2)) / (2.0 * h)
    return unit * (h / scale)


@njit(cache=True, nogil=True, inline="always")
def _door_from_row(row, ox, oy, t, out):
    """A sighting's row (posts already in the odometry frame) as a door into ``out`` (6,): centre, the unit normal
    away from the pose (ox, oy), width, time seen (:meth:`~immunav.framework.nav.door.DoorTracker._to_odom`)."""
    cx, cy, tx, ty = row[10], row[11], row[12], row[13]
    norm = max(hypot_py(tx, ty), 1e-9)
    nx, ny = ty / norm, -tx / norm
    if nx * (cx - ox) + ny * (cy - oy) < 0:
        nx, ny = -nx, -ny
    out[0], out[1], out[2], out[3], out[4], out[5] = cx, cy, nx, ny, row[0], t


@njit(cache=True, nogil=True, inline="always")
def _blend_door(old, new):
    """Average ``new`` (6,) into the held estimate ``old`` (6,) in place, half and half (``door._blend``)."""
    alpha = 0.5
    sign = 1.0 if new[2] * old[2] + new[3] * old[3] >= 0 else -1.0  # seen from the doorway it can flip
    nx = (1 - alpha) * old[2] + alpha * sign * new[2]
    ny = (1 - alpha) * old[3] + alpha * sign * new[3]
    norm = max(hypot_py(nx, ny), 1e-9)
    old[0] = (1 - alpha) * old[0] + alpha * new[0]
    old[1] = (1 - alpha) * old[1] + alpha * new[1]
    old[2], old[3] = nx / norm, ny / norm
    old[4] = (1 - alpha) * old[4] + alpha * new[4]
    old[5] = new[5]


@njit(cache=True, nogil=True, inline="always")
def _not_passed(rows, passed, agree):
    """The indices of the sighting ``rows`` whose centre is farther than ``agree`` from every door in ``passed``."""
    keep = np.empty(rows.shape[0], dtype=np.int64)
    nk = 0
    for r in range(rows.shape[0]):
        ok = True
        for p in range(passed.shape[0]):
            if not hypot_py(rows[r, 10] - passed[p, 0], rows[r, 11] - passed[p, 1]) > agree:
                ok = False
                break
        if ok:
            keep[nk] = r
            nk += 1
    return keep[:nk]


@njit(cache=True, nogil=True, inline="always")
def _room_for_one_more(idx, state, passed):
    """``passed`` (n, room, 6), or a copy twice as deep when a robot of ``idx`` has passed ``room`` doors."""
    room = passed.shape[1]
    for i in idx:
        if state[i, 3] >= room:
            grown = np.zeros((passed.shape[0], 2 * room, passed.shape[2]))
            grown[:, :room] = passed
            return grown
    return passed


@njit(cache=True, nogil=True)
def track_doors(idx, lasers, angles, odoms, t, new_collision, params, state, door, cand, passed, sight):
    """One scan for each robot ``i = idx[a]`` (its laser row ``lasers[a]``, odometry ``odoms[i]``, ``new_collision[a]``)
    through its door tracker, every rule of :meth:`~immunav.framework.nav.door.DoorTracker.update` in the same
    order with the same arithmetic (its tests compare them bit for bit).

    ``params``: width, tol, jump, margin, bias_k, confirm, agree_m, forget_s, passed_m. Per robot i, updated in
    place: ``state[i]`` = (has door, has candidate, streak, doors passed, has sighting); ``door[i]``, ``cand[i]``
    (6,: cx, cy, nx, ny, width, last seen); ``passed[i, :state[i, 3]]`` the doors gone through; ``sight[i]`` (10,)
    the nearest sighting's row of :func:`door_sightings`. Returns ``passed``, grown when full (:func:`_room_for_one_more`)."""
    passed = _room_for_one_more(idx, state, passed)
    width, tol, jump, margin, bias_k = params[0], params[1], params[2], params[3], params[4]
    confirm, agree, forget_s, passed_m = params[5], params[6], params[7], params[8]
    match = np.empty(6)
    for a in range(idx.shape[0]):
        i = idx[a]
        ox, oy, oyaw = odoms[i, 0], odoms[i, 1], odoms[i, 2]
        st = state[i]
        if new_collision[a]:
            st[0], st[1], st[2] = 0, 0, 0
        rows = door_sightings(lasers[a], angles, width, tol, jump, margin, bias_k, ox, oy, oyaw)
        st[4] = 1 if rows.shape[0] > 0 else 0
        if st[4]:
            sight[i, :] = rows[0, :10]
        keep = _not_passed(rows, passed[i, : st[3]], agree)  # the sightings not of a door already gone through
        if keep.shape[0] > 0:
            found = False
            if st[0] or st[1]:
                ref = door[i] if st[0] else cand[i]
                k, best = keep[0], hypot_py(rows[keep[0], 10] - ref[0], rows[keep[0], 11] - ref[1])
                for q in keep[1:]:
                    dq = hypot_py(rows[q, 10] - ref[0], rows[q, 11] - ref[1])
                    if dq < best:  # the first of the nearest
                        k, best = q, dq
                if best <= agree:
                    _door_from_row(rows[k], ox, oy, t, match)
                    found = True
            if not found and not st[0]:
                _door_from_row(rows[keep[0]], ox, oy, t, cand[i])
                st[1], st[2] = 1, 1
            elif found:
                if st[0]:
                    _blend_door(door[i], match)
                elif st[1]:
                    _blend_door(cand[i], match)
                    st[2] += 1
        elif not st[0]:
            st[1], st[2] = 0, 0
        if not st[0] and st[1] and st[2] >= confirm:
            door[i, :] = cand[i]
            st[0] = 1
        if st[0]:
            d = door[i]
            along = (ox - d[0]) * d[2] + (oy - d[1]) * d[3]
            if along > passed_m:
                passed[i, st[3], :] = d
                st[3] += 1
                st[0], st[1], st[2] = 0, 0, 0
            elif t - d[5] > forget_s:
                st[0], st[1], st[2] = 0, 0, 0
    return passed


@njit(cache=True, nogil=True)
def antigen_flags_many(lasers, sonars, sectors, rear, dist, radius, dmro, avtol, door_known, stuck):
    """:func:`antigen_flags` of m robots at once (m, 9): robot a's readings ``lasers[a]``, ``sonars[a]``, its
    distance to its recognised door ``dist[a]`` (NaN: none), ``door_known[a]``, ``stuck[a]``. ``sectors``: the left,
    centre and right laser sectors' (start, stop) pairs (6,); ``dmro``: d_mro_search, d_mro_min, shrink_from_m,
    shrink_to_m; the limit is :func:`~immunav.framework.nav.antigens.d_mro` plus ``radius``."""
    m = lasers.shape[0]
    out = np.empty((m, 9), dtype=np.bool_)
    search, least, shrink_from, shrink_to = dmro[0], dmro[1], dmro[2], dmro[3]
    for a in range(m):
        if math.isnan(dist[a]):
            lim = search + radius
        else:
            f = (dist[a] - shrink_to) / (shrink_from - shrink_to)
            f = min(1.0, max(0.0, f))
            lim = least + f * (search - least) + radius
        out[a] = antigen_flags(lasers[a], sonars[a], sectors[0], sectors[1], sectors[2], sectors[3], sectors[4],
                               sectors[5], rear, lim, avtol, door_known[a], stuck[a])  # fmt: skip
    return out


@njit(cache=True, nogil=True)
def push_speeds(idx, cmd, wheel_radius, ring, count, pos, sums):
    """Append the speed commanded to each robot ``i`` in ``idx``, ``|cmd[i, 0] + cmd[i, 1]| · 0.5 · wheel_radius``, to
    its window ``ring[i]`` (the oldest dropped once it is full) and keep its running sum ``sums[i]``: minus the
    dropped speed, plus the new one, in that order."""
    W = ring.shape[1]
    for i in idx:
        v = abs(cmd[i, 0] + cmd[i, 1]) * 0.5 * wheel_radius
        if count[i] == W:
            sums[i] -= ring[i, pos[i]]
        ring[i, pos[i]] = v
        pos[i] = (pos[i] + 1) % W
        count[i] = min(count[i] + 1, W)
        sums[i] += v


@njit(cache=True, nogil=True)
def stuck_flags(idx, lasers, in_contact, t, since, scans, count, pos, speed_count, speed_sums, contact_s, scan_m):
    """The 'stuck' antigen of robots ``idx`` (:mod:`~immunav.framework.nav.antigens`): in contact for
    ``contact_s`` (``since[i]``, NaN when not in contact, kept here), or driven for the whole window (mean speed
    ``speed_sums[i]`` over a full window of ``speed_count``) with the scan moving less than ``scan_m`` on
    average from the window's first to its last. Each robot's scan ``lasers[a]`` joins its window ``scans[i]``."""
    S = scans.shape[1]
    W = S - 1
    out = np.zeros(idx.shape[0], dtype=np.bool_)
    for a in range(idx.shape[0]):
        i = idx[a]
        if in_contact[a]:
            if math.isnan(since[i]):
                since[i] = t
        else:
            since[i] = math.nan
        scans[i, pos[i]] = lasers[a]
        pos[i] = (pos[i] + 1) % S
        count[i] = min(count[i] + 1, S)
        if not math.isnan(since[i]) and t - since[i] >= contact_s:
            out[a] = True
            continue
        if count[i] < S or speed_count[i] < W or speed_sums[i] / W <= 0.05:  # not driven for the whole window
            continue
        out[a] = mean_abs_diff(scans[i, (pos[i] - 1) % S], scans[i, pos[i]]) < scan_m
    return out


@njit(cache=True, nogil=True)
def observe_robots(idx, block, nl, angles, odoms, t, collisions, seen, in_contact, door_params, door_state, door, cand,
                   passed, sight, stuck_params, since, scans, counts, speed_sums, stuck_s, sectors, rear, dmro, radius,
                   avtol):  # fmt: skip
    """One step of the simulation's per-robot pipeline for the robots ``idx`` (readings ``block[a]``: ``nl`` laser
    beams, then sonars), in one call. A robot has a new collision when its count ``collisions[i]`` is above the
    count it has seen, ``seen[i]`` (then updated); then :func:`track_doors` (with room in ``passed`` for one more door
    each, grown by it when full), :func:`stuck_flags` (``in_contact[i]``; ``stuck_params``: contact s, scan m,
    control period; each stuck robot's ``stuck_s[i]`` counted after t = 0) and :func:`antigen_flags_many` with each
    robot's distance to its recognised door. Returns the antigen flags (m, 9), the stuck and new-collision flags
    (m,), and ``passed`` (a new, larger array when it was grown)."""
    m = idx.shape[0]
    lasers = block[:, :nl]
    new_collision = np.empty(m, dtype=np.bool_)
    contact = np.empty(m, dtype=np.bool_)
    for a in range(m):
        i = idx[a]
        new_collision[a] = collisions[i] > seen[i]
        seen[i] = collisions[i]
        contact[a] = in_contact[i]
    passed = track_doors(idx, lasers, angles, odoms, t, new_collision, door_params, door_state, door, cand, passed,
                         sight)  # fmt: skip
    stuck = stuck_flags(idx, lasers, contact, t, since, scans, counts[0], counts[1], counts[2], speed_sums,
                        stuck_params[0], stuck_params[1])  # fmt: skip
    known = np.empty(m, dtype=np.bool_)
    dist = np.empty(m)
    for a in range(m):
        i = idx[a]
        known[a] = door_state[i, 0] == 1
        dist[a] = hypot_py(door[i, 0] - odoms[i, 0], door[i, 1] - odoms[i, 1]) if known[a] else math.nan
        if stuck[a] and t > 0:
            stuck_s[i] += stuck_params[2]
    flags = antigen_flags_many(lasers, block[:, nl:], sectors, rear, dist, radius, dmro, avtol, known, stuck)
    return flags, stuck, new_collision, passed
