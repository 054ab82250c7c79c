"""Many one-robot simulations stepped together, one compiled call per step for all of them: the engine of the
native vector env (:class:`~immunav.framework.envs.vector.ImmunavVectorEnv`).

Each arena stays a whole :class:`~.simulation.Simulation` of its own: its scenario, seed, noise stream, clock,
behaviour runner, door tracker, collisions and metrics, reset by its own code. What :class:`LockstepArenas` adds
is storage: the arrays the compiled step reads and writes (poses, odometry, clearances, the stuck detector's
windows, the door trackers' state) are rows of arrays over all arenas, and each simulation's own attributes are
bound to its row, so both see the same numbers. :meth:`LockstepArenas.step` then moves, senses and observes every
arena in two compiled calls (:mod:`~immunav.framework.sim.arena_kernels`), each arena against its own elements
only, with its noise drawn from its own stream in its own order: arena k plays exactly as its simulation stepped
alone (tested bit for bit). The Python left per arena is what is per robot anyway: the behaviour's wheel
command, the contacts met, and building the :class:`~.arbiter.Observation`.

Covered: kinematic motion, planar sensing, one robot per simulation, no GUI (:func:`lockstep_unsupported` says
why a set of simulations is not); anything else steps each simulation alone.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..nav.antigens import N_ANTIGENS
from ..nav.door import DoorTrackers
from ..sim.lazy_kernels import kernels as _k
from ..sim.sensors import Readings
from .simulation import Simulation

__all__ = ["LockstepArenas", "lockstep_unsupported"]


def lockstep_unsupported(sims: Sequence[Simulation]) -> str | None:
    """Why ``sims`` cannot be stepped together (None when they can): each must hold one robot, move kinematically,
    sense in the plane and show no GUI, and all must share one config."""
    if not sims:
        return "no simulations"
    cfg = sims[0].config
    for s in sims:
        w = s.config.world
        if s.n_robots != 1:
            return f"a simulation holds {s.n_robots} robots (one each is stepped together)"
        if w.motion != "kinematic":
            return f"motion={w.motion!r} (wheel dynamics steps each PyBullet world alone)"
        if w.sensing != "planar":
            return f"sensing={w.sensing!r} (PyBullet ray casts are each world's own)"
        if w.gui:
            return "a GUI is shown"
        if s.config != cfg:
            return "the simulations' configs differ"
    return None


def _check_reset(sims: Sequence[Simulation]) -> None:
    for k, s in enumerate(sims):
        if s.arena is None:
            raise ValueError(f"simulation {k} has not been reset: reset every simulation before stepping them together")


class LockstepArenas:
    """``sims`` (one robot each, :func:`lockstep_unsupported` None) stepped together; see the module docstring.

    After any simulation is reset (or placed) by its own code, :meth:`bind` it again; :meth:`step` also rebinds
    a simulation it finds reset."""

    def __init__(self, sims: Sequence[Simulation]) -> None:
        why = lockstep_unsupported(sims)
        if why is not None:
            raise ValueError(f"these simulations cannot be stepped together: {why}")
        _check_reset(sims)
        self.sims = list(sims)
        N = len(self.sims)
        s0 = self.sims[0]
        cfg = s0.config
        self._lay = lay = s0.world.layout
        nl = lay.laser.beams
        W = s0._speeds.shape[1]
        self.poses, self.odoms = np.zeros((N, 3)), np.zeros((N, 3))
        self.clear, self.times = np.zeros(N), np.zeros(N)
        self.collisions, self.seen = np.zeros(N, np.int64), np.zeros(N, np.int64)
        self.in_contact, self.active = np.zeros(N, bool), np.zeros(N, bool)
        self.goal_index = np.zeros(N, np.int64)
        # counts as (N, 4, 1): row k is a C-ordered (4, 1), of the very type a one-robot simulation's counts have, so
        # the kernels' machine code compiled for one simulation serves each arena too (no second compile)
        self.ring, self.counts, self.speed_sums = np.zeros((N, W)), np.zeros((N, 4, 1), np.int64), np.zeros(N)
        self.scans, self.since, self.stuck_s = np.zeros((N, W + 1, nl)), np.zeros(N), np.zeros(N)
        d0 = s0._doors
        self.door_params = np.zeros((N, d0.params.size))
        self.door_state = np.zeros((N, d0.state.shape[1]), np.int64)
        self.door, self.cand = np.zeros((N, d0.door.shape[1])), np.zeros((N, d0.cand.shape[1]))
        self.passed = np.zeros((N, d0.passed.shape[1], d0.passed.shape[2]))
        self.sight = np.zeros((N, d0.sight.shape[1]))
        self.block = np.zeros((N, lay._noise_std.size))  # the last step's readings and antigens, by arena
        self.flags = np.zeros((N, N_ANTIGENS), bool)
        self._geometry: list[tuple[Any, ...]] = [()] * N  # each arena's (boxes, circles, goals) arrays
        self._stacked = False
        self._bound: list[Any] = [None] * N  # the poses array each simulation's world held when bound
        w = cfg.world
        r = w.robot
        self._move = (w.robot.max_wheel_speed, w.wheel_noise, r.wheel_radius)
        self._geom = (s0.world._reach_m, r.track, w.control_dt, r.radius)
        self._consts = (s0._stuck_params, s0._sector_bounds, s0._rear, s0._dmro, cfg.antigens.avtol)
        self._wheel_noise = w.wheel_noise > 0
        # each step's noise draws, arena k's into row k from its own stream (rows of arenas not stepped are unread)
        self._wheel_z = self._draws(N, 2)
        self._sense_z = self._draws(N, lay._noise_std.size)
        for k in range(N):
            self.bind(k)

    @staticmethod
    def _draws(n: int, size: int) -> tuple[np.ndarray, list[np.ndarray]]:
        z = np.zeros((n, size))
        return z, [z[k : k + 1] for k in range(n)]

    # ------------------------------------------------------------------ storage
    def bind(self, k: int) -> None:
        """Copy simulation k's state (just reset, or stepped alone) into row k and bind its attributes to it."""
        sim = self.sims[k]
        w, d = sim.world, sim._doors
        self.poses[k], self.odoms[k] = w._poses[0], w._odoms[0]
        self.clear[k], self.collisions[k], self.in_contact[k] = w._clear[0], w.collision_counts[0], w.in_contact[0]
        self.active[k], self.goal_index[k], self.times[k] = w._active_mask[0], w._goal_index[0], w.time
        self.ring[k], self.counts[k], self.speed_sums[k] = sim._speeds[0], sim._counts, sim._speed_sum[0]
        self.scans[k], self.since[k], self.stuck_s[k] = sim._scans[0], sim._contact_since[0], sim._stuck_s[0]
        self.seen[k] = sim._seen_collisions[0]
        self.door_params[k], self.door_state[k], self.door[k] = d.params, d.state[0], d.door[0]
        self.cand[k], self.sight[k] = d.cand[0], d.sight[0]
        if d.passed.shape[1] > self.passed.shape[1]:
            self._grow_passed(d.passed.shape[1])
        self.passed[k] = 0.0
        self.passed[k, : d.passed.shape[1]] = d.passed[0]
        geometry = (w._boxes, w._circles, w._goals)
        if any(a is not b for a, b in zip(geometry, self._geometry[k])) or not self._geometry[k]:
            self._geometry[k] = geometry
            self._stacked = False
        self._views(k)

    def _views(self, k: int) -> None:
        sim = self.sims[k]
        w, d, st = sim.world, sim._doors, sim.world.robots[0]
        r = slice(k, k + 1)  # row k, as a one-row array
        st.pose, st.odom = self.poses[k], self.odoms[k]
        w._poses, w._odoms, w._clear, w._goal_index = self.poses[r], self.odoms[r], self.clear[r], self.goal_index[r]
        w.collision_counts, w.in_contact, w._active_mask = self.collisions[r], self.in_contact[r], self.active[r]
        sim._speeds, sim._counts, sim._speed_sum = self.ring[r], self.counts[k], self.speed_sums[r]
        sim._scans, sim._contact_since, sim._stuck_s = self.scans[r], self.since[r], self.stuck_s[r]
        sim._seen_collisions = self.seen[r]
        d.params, d.state, d.door = self.door_params[k], self.door_state[r], self.door[r]
        d.cand, d.passed, d.sight = self.cand[r], self.passed[r], self.sight[r]
        self._bound[k] = w._poses

    def _grow_passed(self, room: int) -> None:
        grown = np.zeros((self.passed.shape[0], room, self.passed.shape[2]))
        grown[:, : self.passed.shape[1]] = self.passed
        self._set_passed(grown)

    def _set_passed(self, passed: np.ndarray) -> None:
        self.passed = passed
        for k, sim in enumerate(self.sims):
            if self._bound[k] is not None:
                sim._doors.passed = passed[k : k + 1]

    def _stack(self) -> None:
        """The arenas' elements stacked, with each arena's rows (lo, hi)."""
        parts = list(zip(*self._geometry))
        self._elements = []
        for arrays, width in zip(parts, (4, 3, 4)):
            sizes = np.array([len(a) for a in arrays], np.int64)
            hi = np.cumsum(sizes)
            stacked = np.concatenate(arrays).reshape(-1, width) if sizes.sum() else np.zeros((0, width))
            self._elements.append((np.ascontiguousarray(stacked, dtype=float), hi - sizes, hi))
        self._stacked = True

    # ------------------------------------------------------------------ stepping
    def step(self, live: Sequence[int], behaviours: Sequence[int | None] | None = None, wheels: Any = None) -> None:
        """One control period in each arena of ``live`` (whose robot is still in its arena), as
        :meth:`~.simulation.Simulation.step` with robot 0's behaviour ``behaviours[k]`` or wheel speeds
        ``wheels[k]`` (neither: it stands still)."""
        sims = self.sims
        for k in live:
            if sims[k].world._poses is not self._bound[k]:  # reset by its own code since: take its state
                self.bind(k)
        if not self._stacked:
            self._stack()
        N = len(sims)
        cmds = np.zeros((N, 2))  # fresh each step: each robot's wheel_cmd is a view of its row
        z, rows = self._wheel_z
        noisy = self._wheel_noise
        for k in live:
            sim = sims[k]
            c = sim._command(0, None if behaviours is None else behaviours[k], None if wheels is None else wheels[k])
            if c is not None:
                cmds[k] = c
            if noisy:
                sim.world.rng.standard_normal(out=rows[k])
        (boxes, blo, bhi), (circles, clo, chi), (goals, glo, ghi) = self._elements
        vmax, noise, wr = self._move
        reach, track, T, radius = self._geom
        paths = np.zeros(N)
        hits, reached = _k.move_arenas(np.asarray(live, np.int64), cmds, z, vmax, noise, wr, self.ring, self.counts,
                                       self.speed_sums, self.poses, self.odoms, paths, self.clear, reach, track, T,
                                       radius, boxes, blo, bhi, circles, clo, chi, self.active, goals, glo, ghi,
                                       self.goal_index)  # fmt: skip
        for k, frac, kind, j, x, y in hits.tolist():  # contacts, in the order met, arena by arena
            w = sims[int(k)].world
            w._touch(0, [(w._element_names[int(kind)][int(j)], x, y)], w.time + T * frac)
        moved, got, times = paths.tolist(), reached.tolist(), self.times.tolist()
        cmd_rows = list(cmds)  # row views, made at once
        seeing = []
        for k in live:  # World.step's and Simulation.step's bookkeeping after the move, in their order
            sim = sims[k]
            w = sim.world
            st = w.robots[0]
            st.wheel_cmd = cmd_rows[k]
            st.path_m += moved[k]
            if st._touching:
                w._release(0, w.time + T)
            w._stale.add(0)
            w._steps += 1
            w.time = times[k] = w._steps * T
            if got[k]:
                st.goal_index = int(self.goal_index[k])
                if st.goal_index == len(w._goals):
                    st.passed_time = w.time
            if st.passed_time is not None:
                w.deactivate(0)
                sim.observations = [None]
            else:
                seeing.append(k)
        self.times[:] = times
        if seeing:
            self._observe(seeing)

    def _observe(self, seeing: list[int]) -> None:
        sims, lay = self.sims, self._lay
        nl = lay.laser.beams
        z, rows = self._sense_z
        if lay._noisy:
            for k in seeing:
                sims[k].world.rng.standard_normal(out=rows[k])
        (boxes, blo, bhi), (circles, clo, chi), _ = self._elements
        stuck_params, sectors, rear, dmro, avtol = self._consts
        radius = self._geom[3]
        block, flags, stuck, new_collision, passed = _k.observe_arenas(
            np.asarray(seeing, np.int64), self.poses, lay.cos_off, lay.sin_off, lay.max_ranges, boxes, blo, bhi,
            circles, clo, chi, radius, lay.sorted_off, lay.order, lay.cast_range, nl, lay.sonar.count,
            lay.sonar.rays_per_cone, z, lay._noise_std, lay._reading_max, self.clear, lay.laser_angles, self.odoms,
            self.times, self.collisions, self.seen, self.in_contact, self.door_params, self.door_state, self.door,
            self.cand, self.passed, self.sight, stuck_params, self.since, self.scans, self.counts, self.speed_sums,
            self.stuck_s, sectors, rear, dmro, avtol,
        )  # fmt: skip
        if passed is not self.passed:
            self._set_passed(passed)
        self.block, self.flags = block, flags  # the last readings and antigens, by arena (rows not sensed: zeros)
        clear, angles = self.clear.tolist(), lay.laser_angles
        stuck_l, new_l = stuck.tolist(), new_collision.tolist()
        # row views made at once (a slice each costs more): readings, their laser and sonar parts, antigens; the
        # door trackers' rows and the odometry (each observation's own copy: rows of one fresh array) at once too
        sensed, lasers, sonars = list(block[:, None]), list(block[:, :nl]), list(block[:, nl:])
        one_flags, flag_rows = list(flags[:, None]), list(flags)
        state, door_rows, sight_rows = self.door_state.tolist(), self.door.tolist(), self.sight.tolist()
        odoms = list(self.odoms.copy())
        for k in seeing:
            sim = sims[k]
            w = sim.world
            w.sensed, sim._flags = sensed[k], one_flags[k]
            rd = Readings(lasers[k], sonars[k], angles, clear[k])
            door, seen = DoorTrackers.door_and_sighting(state[k], door_rows[k], sight_rows[k])
            obs = sim._observation_of(0, rd, flag_rows[k], door, seen, odoms[k], stuck_l[k], new_l[k], w.time)
            sim.observations = [obs]
