"""Compiled steps built on the per-world kernels (numba): many one-robot arenas at once, the native vector env's
engine (:class:`~immunav.framework.runner.lockstep.LockstepArenas`), and one world's per-robot pipeline with the
envs' flat observations made in the same call (:func:`observe_encoded`).

Arena ``k`` holds robot ``k`` and its own elements, rows ``lo[k]:hi[k]`` of the stacked ``boxes``, ``circles`` and
``goals``. Each kernel calls, arena by arena, the very kernels a one-robot world calls (:mod:`.kernels`,
:mod:`.nav_kernels`) on that arena's slices, so every arena's arithmetic is its own world's, bit for bit; what is
saved is the Python around them, paid once per step instead of once per arena.
"""

from __future__ import annotations

import os

import numpy as np
from numba import njit

from . import kernels, nav_kernels
from .kernels import encode_flat, goals_reached, kinematic_moves, sense_planar, wheel_commands
from .nav_kernels import observe_robots, push_speeds

__all__ = ["move_arenas", "observe_arenas", "observe_encoded"]


@njit(cache=True, nogil=True)
def observe_encoded(idx, block, nl, angles, odoms, t, collisions, seen, in_contact, door_params, door_state, door,
                    cand, passed, sight, stuck_params, since, scans, counts, speed_sums, stuck_s, sectors, rear, dmro,
                    radius, avtol, laser_div, sonar_div, door_div, door_max):  # fmt: skip
    """:func:`~.nav_kernels.observe_robots`, then the flat observations of the robots ``idx``
    (:func:`~.kernels.encode_flat`, row a for robot ``idx[a]``) from the same step's readings, antigens, door
    trackers, odometry and contacts: ``(flags, stuck, new_collision, passed, observations)``. For a simulation an env
    drives (:meth:`~immunav.framework.runner.simulation.Simulation.encode_flat_with`): its observations are made
    in the call that makes the antigens, instead of in one more."""
    flags, stuck, new_collision, passed = observe_robots(
        idx, block, nl, angles, odoms, t, collisions, seen, in_contact, door_params, door_state, door, cand, passed,
        sight, stuck_params, since, scans, counts, speed_sums, stuck_s, sectors, rear, dmro, radius, avtol,
    )  # fmt: skip
    obs = encode_flat(idx, idx, block, flags, door_state, door, odoms, in_contact, nl, block.shape[1] - nl,
                      laser_div, sonar_div, door_div, door_max)  # fmt: skip
    return flags, stuck, new_collision, passed, obs


@njit(cache=True, nogil=True)
def move_arenas(live, cmd, z, vmax, noise, wheel_radius, ring, counts, speed_sums, poses, odoms, paths, clear, reach,
                track, T, radius, boxes, box_lo, box_hi, circles, circ_lo, circ_hi, active, goals, goal_lo, goal_hi,
                goal_index):  # fmt: skip
    """One control period of kinematic motion in each arena ``k`` of ``live``, as
    :meth:`~immunav.framework.runner.simulation.Simulation.step` takes it for its one robot: the commanded speed
    into the stuck detector's window (:func:`~.nav_kernels.push_speeds`, before the clip), the clip and wheel noise
    (:func:`~.kernels.wheel_commands`, ``z[k]`` the arena's own draws), the move (:func:`~.kernels.kinematic_moves`)
    and the goal check (:func:`~.kernels.goals_reached`).

    Returns the contacts met (rows of :func:`~.kernels.kinematic_moves` with the arena in column 0 and the element
    index within the arena's own) and, per arena, whether its robot reached its next goal."""
    one = np.zeros(1, dtype=np.int64)
    hits = np.empty((0, 6))
    reached = np.zeros(cmd.shape[0], dtype=np.bool_)
    for k in live:
        c = cmd[k : k + 1]
        push_speeds(one, c, wheel_radius, ring[k : k + 1], counts[k, 2], counts[k, 3],
                    speed_sums[k : k + 1])  # fmt: skip
        wheel_commands(c, vmax, noise, z[k : k + 1])
        h = kinematic_moves(one, poses[k : k + 1], odoms[k : k + 1], paths[k : k + 1], c, clear[k : k + 1], reach,
                            wheel_radius, track, T, radius, boxes[box_lo[k] : box_hi[k]],
                            circles[circ_lo[k] : circ_hi[k]], active[k : k + 1])  # fmt: skip
        if h.shape[0]:
            grown = np.empty((hits.shape[0] + h.shape[0], 6))
            grown[: hits.shape[0]] = hits
            grown[hits.shape[0] :] = h
            grown[hits.shape[0] :, 0] = k
            hits = grown
        got = goals_reached(one, poses[k : k + 1], goal_index[k : k + 1], goals[goal_lo[k] : goal_hi[k]], radius)
        reached[k] = got.shape[0] > 0
    return hits, reached


@njit(cache=True, nogil=True)
def observe_arenas(live, poses, cos_off, sin_off, ray_max, boxes, box_lo, box_hi, circles, circ_lo, circ_hi, radius,
                   sorted_off, order, cast_range, n_laser, n_sonar, rays_per_cone, z, noise_std, reading_max, clear,
                   angles, odoms, times, collisions, seen, in_contact, door_params, door_state, door, cand, passed, sight,
                   stuck_params, since, scans, counts, speed_sums, stuck_s, sectors, rear, dmro, avtol):  # fmt: skip
    """Sensing and the navigation pipeline of the robot of each arena ``k`` of ``live``, as a one-robot world
    gives them: :func:`~.kernels.sense_planar` against the arena's own elements (``z[k]`` its noise draws,
    ``clear[k]`` its clearance), then :func:`~.nav_kernels.observe_robots` at the arena's own time ``times[k]``.

    Returns the readings (N, beams + sonars; rows of arenas not in ``live`` are zeros), the antigen flags (N, 9),
    the stuck and new-collision flags (N,), and ``passed`` (a new, deeper stack when an arena's store grew)."""
    N = poses.shape[0]
    one = np.zeros(1, dtype=np.int64)
    out = np.zeros((N, n_laser + n_sonar))
    flags = np.zeros((N, 9), dtype=np.bool_)
    stuck = np.zeros(N, dtype=np.bool_)
    new_collision = np.zeros(N, dtype=np.bool_)
    for k in live:
        block = sense_planar(poses[k : k + 1], cos_off, sin_off, ray_max, boxes[box_lo[k] : box_hi[k]],
                             circles[circ_lo[k] : circ_hi[k]], radius, sorted_off, order, cast_range, n_laser, n_sonar,
                             rays_per_cone, z[k : k + 1], noise_std, reading_max, clear[k : k + 1])  # fmt: skip
        out[k] = block[0]
        f, s, nc, p = observe_robots(one, out[k : k + 1], n_laser, angles,
                                     odoms[k : k + 1], times[k], collisions[k : k + 1], seen[k : k + 1],
                                     in_contact[k : k + 1], door_params[k], door_state[k : k + 1], door[k : k + 1],
                                     cand[k : k + 1], passed[k : k + 1], sight[k : k + 1], stuck_params,
                                     since[k : k + 1], scans[k : k + 1], counts[k],
                                     speed_sums[k : k + 1], stuck_s[k : k + 1], sectors, rear, dmro, radius,
                                     avtol)  # fmt: skip
        flags[k], stuck[k], new_collision[k] = f[0], s[0], nc[0]
        if p.shape[1] != passed.shape[1]:  # arena k's store of passed doors grew: the whole stack grows
            grown = np.zeros((N, p.shape[1], passed.shape[2]))
            grown[:, : passed.shape[1]] = passed
            grown[k] = p[0]
            passed = grown
    return out, flags, stuck, new_collision, passed


def _drop_stale_machine_code(*dispatchers) -> None:
    """Numba checks a cached kernel against its own source file only, but these kernels carry compiled copies of
    kernels from :mod:`.kernels` and :mod:`.nav_kernels`: their cached machine code is dropped (compiled again on
    first use) when either of those files is newer than it, as after editing one of them in place."""
    try:
        newest = max(os.stat(m.__file__).st_mtime for m in (kernels, nav_kernels) if m.__file__)
        for d in dispatchers:
            index = d._cache._cache_file._index_path
            if os.path.exists(index) and os.stat(index).st_mtime < newest:
                d._cache.flush()
    except (AttributeError, OSError):  # numba's internals moved, or no cache: nothing to guard
        pass


_drop_stale_machine_code(move_arenas, observe_arenas, observe_encoded)
