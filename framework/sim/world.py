"""The simulated world: one PyBullet client, an arena, N robots, sensing, collisions and goals.

A :class:`World` advances one *control period* per :meth:`World.step`: it applies each robot's wheel-speed
command (with the seeded wheel noise), advances physics, detects collisions, updates odometry, path length and
goal progress. :meth:`World.sense` casts laser and sonar for every active robot in one batch. Connecting and
building the bodies is :class:`~.physics.PhysicsClient`'s; :meth:`World.reset` rebuilds them from the arena
description (bit-identical replays, unlike PyBullet's ``saveState``/``restoreState``), keeping the static bodies
when the arena's geometry is unchanged (``reuse_bodies``; replays stay bit-identical). A world is a context
manager; :meth:`World.close` disconnects and is safe to call twice.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from types import TracebackType

import numpy as np
import pybullet as p

from .geometry import Arena
from .lazy_kernels import kernels as _k
from .physics import Bodies, DisplayError, PhysicsClient
from .sensors import Readings, SensorLayout
from .world_config import WorldConfig

__all__ = ["WorldConfig", "World", "Collision", "RobotState", "DisplayError"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Collision:
    """A new contact between a robot and something solid."""

    time: float
    x: float
    y: float
    other: str  # the arena element's name, or "robot_<i>"


@dataclass
class RobotState:
    """What the world knows of one robot. ``pose`` is the truth; ``odom`` what the robot's own odometry says."""

    pose: np.ndarray  # (x, y, yaw)
    odom: np.ndarray  # (x, y, yaw) from wheel encoders and gyro
    wheel_cmd: np.ndarray = field(default_factory=lambda: np.zeros(2))
    path_m: float = 0.0
    collisions: list[Collision] = field(default_factory=list)
    goal_index: int = 0
    passed_time: float | None = None
    active: bool = True
    in_contact: bool = False
    last_contact_time: float = -math.inf
    _touching: dict[str, float] = field(default_factory=dict)


class World:
    """N robots in one arena, in one PyBullet client of their own."""

    def __init__(self, config: WorldConfig | None = None, n_robots: int = 1, reuse_bodies: bool = True) -> None:
        if n_robots < 1:
            raise ValueError(f"n_robots must be >= 1, got {n_robots}")
        self.config = config or WorldConfig()
        self.n_robots = n_robots
        self.layout = SensorLayout(self.config.laser, self.config.sonar)
        self.physics = PhysicsClient(self.config, reuse_bodies)
        self.arena: Arena | None = None
        self.rng = np.random.default_rng(0)
        self.time = 0.0
        #: The last :meth:`sense`'s readings, one row per robot then in the world (in index order): laser beams,
        #: then sonars. Each robot's :class:`~.sensors.Readings` are views of its row.
        self.sensed = np.empty((0, 0))
        self.robots: list[RobotState] = []
        self._built = Bodies()
        self._bodies: list[int] = []
        self._active: list[int] = []
        self.active_ids = np.zeros(0, dtype=np.int64)
        self.collision_counts = np.zeros(n_robots, dtype=np.int64)
        self.in_contact = np.zeros(n_robots, dtype=bool)
        self._poses = np.zeros((n_robots, 3))
        self._odoms = np.zeros((n_robots, 3))
        self._all_true = np.ones(n_robots, dtype=bool)
        self._clear = np.zeros(n_robots)
        self._stale: set[int] = set()
        self._boxes = np.zeros((0, 4))
        self._circles = np.zeros((0, 3))
        self._active_mask = np.ones(n_robots, dtype=bool)
        self._element_names: tuple[list[str], ...] = ([], [], [f"robot_{j}" for j in range(n_robots)])
        self._steps = 0
        self._force = [self.config.robot.motor_force] * 2  # both wheels' motors, for every command
        self._reach_m = self._reach()

    # ----------------------------------------------------------------- lifecycle
    @property
    def client(self) -> int:
        if not self.physics.connected:
            raise RuntimeError("the world has no physics client: call reset() first (or it was closed)")
        return self.physics.id

    def reset(self, arena: Arena, poses: np.ndarray, rng: np.random.Generator) -> None:
        """Rebuild every body of ``arena``, place the robots at ``poses`` (N, 3); ``rng`` drives all noise."""
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        if len(poses) != self.n_robots:
            raise ValueError(f"reset needs {self.n_robots} poses, got {len(poses)}")
        self.rng = rng
        if arena is not self.arena:
            self.arena = arena
            self._boxes = arena.box_arrays()
            self._circles = arena.circle_arrays()
            robot_names = self._element_names[2]
            self._element_names = ([b.name for b in arena.boxes], [c.name for c in arena.cylinders], robot_names)
        self._built = self.physics.rebuild(arena, poses)
        self._bodies = self._built.robots
        # Poses live in two (N, 3) arrays; each RobotState's pose and odom are views of one row.
        self._poses = poses.copy()
        self._odoms = poses.copy()
        self.robots = [RobotState(pose=self._poses[i], odom=self._odoms[i]) for i in range(self.n_robots)]
        self._active = list(range(self.n_robots))
        self.active_ids = np.arange(self.n_robots, dtype=np.int64)  # the same, as an array (for the kernels)
        self.collision_counts = np.zeros(self.n_robots, dtype=np.int64)  # len(robots[i].collisions), kept here too
        self.in_contact = np.zeros(self.n_robots, dtype=bool)  # robots[i].in_contact, kept here too
        self._active_mask[:] = True
        self._goals = np.array([[g.xmin, g.ymin, g.xmax, g.ymax] for g in arena.goals], dtype=float).reshape(-1, 4)
        self._goal_index = np.zeros(self.n_robots, dtype=np.int64)  # each RobotState's goal_index, for the kernel
        self._clear = np.zeros(self.n_robots)  # unknown until the first sensing: assume contact is possible
        self._stale = set()
        self.time = 0.0
        self._steps = 0

    def close(self) -> None:
        """Disconnect the physics client; safe to call twice."""
        self.physics.close()

    def __enter__(self) -> World:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def body(self, i: int) -> int:
        """Robot i's PyBullet body id (for direct PyBullet calls on :attr:`client`)."""
        return self._bodies[i]

    # ----------------------------------------------------------------- sensing
    def active_indices(self) -> list[int]:
        """Indices of the robots still in the world (a copy)."""
        return list(self._active)

    def sense(self) -> list[Readings | None]:
        """Laser and sonar readings for every robot (None for robots that have left the world)."""
        idx = self._active
        out: list[Readings | None] = [None] * self.n_robots
        if not idx:
            return out
        everyone = len(idx) == self.n_robots
        poses = self._poses if everyone else self._poses[idx]
        rs = self.config.robot.radius
        lay = self.layout
        if self.config.sensing == "planar":
            clear = self._clear if everyone else np.empty(len(idx))
            block = lay.sense_planar(poses, self._boxes, self._circles, rs, self.rng, clear)
            if not everyone:
                self._clear[idx] = clear
        else:
            clear = _k.clearances(poses, self._boxes, self._circles, rs, self._all_true[: len(idx)])
            if everyone:
                self._clear[:] = clear
            else:
                self._clear[idx] = clear
            self.sync_bodies()
            ranges = lay.cast_pybullet(self.client, poses, self.config.robot.sensor_height, rs + 1e-3)
            block = lay.split(ranges, self.rng)
        self.sensed = block
        for i, r in zip(idx, lay.readings(block, clear)):
            out[i] = r
        return out

    def sync_bodies(self) -> None:
        """Move kinematic bodies to their robots' poses (they are moved lazily, only when a query needs it)."""
        if not self._stale:
            return
        z, cid = self.config.robot.base_z, self.client
        for i in self._stale:
            x, y, yaw = self.robots[i].pose
            p.resetBasePositionAndOrientation(
                self._bodies[i], [x, y, z], p.getQuaternionFromEuler([0, 0, yaw]), physicsClientId=cid
            )
        self._stale.clear()

    # ----------------------------------------------------------------- stepping
    def step(self, wheel_speeds: np.ndarray, copy: bool = True) -> None:
        """Advance one control period with target wheel speeds (N, 2) in rad/s, (left, right).

        ``copy=False`` lets the world clip and perturb a float (N, 2) array of the caller's in place (the
        simulation's own, made for the step) instead of a copy."""
        cfg = self.config
        if copy or not isinstance(wheel_speeds, np.ndarray) or wheel_speeds.dtype != np.float64:
            cmd = np.array(wheel_speeds, dtype=float).reshape(self.n_robots, 2)
        else:
            cmd = wheel_speeds.reshape(self.n_robots, 2)
        # clipped to the top speed, then the wheel noise: one compiled call (an np.clip and two products cost
        # more in call overhead than the arithmetic on (N, 2))
        z = self.rng.standard_normal(cmd.shape) if cfg.wheel_noise > 0 else cmd
        _k.wheel_commands(cmd, cfg.robot.max_wheel_speed, cfg.wheel_noise, z)
        idx = self._active
        for i in idx:
            self.robots[i].wheel_cmd = cmd[i]
        if cfg.motion == "dynamic":
            self._step_dynamic(idx, cmd)
        else:
            self._step_kinematic(idx, cmd)
        self._steps += 1
        self.time = self._steps * cfg.control_dt  # exact multiples, no drift from repeated addition
        assert self.arena is not None, "step() before reset()"
        reached = _k.goals_reached(self.active_ids, self._poses, self._goal_index, self._goals, cfg.robot.radius)
        for i in reached.tolist():
            st = self.robots[i]
            st.goal_index = int(self._goal_index[i])
            if st.goal_index == len(self._goals):
                st.passed_time = self.time

    def _reach(self) -> float:
        """How close (m) something must be for a contact to be possible within one control period."""
        travel = self.config.robot.max_speed * self.config.control_dt * 1.5  # wheel noise can exceed top speed
        return (2 * travel if self.n_robots > 1 else travel) + 0.005

    def _step_dynamic(self, idx: list[int], cmd: np.ndarray) -> None:
        cfg, cid = self.config, self.client
        force = self._force
        if len(idx) == 1 and self._clear[idx[0]] >= self._reach_m:
            self._step_dynamic_free(idx[0], cmd[idx[0]].tolist())
            return
        for i in idx:
            p.setJointMotorControlArray(
                self._bodies[i],
                _WHEELS,
                p.VELOCITY_CONTROL,
                targetVelocities=cmd[i].tolist(),
                forces=force,
                physicsClientId=cid,
            )
        reach = self._reach_m
        clear = self._clear
        near = [i for i in idx if clear[i] < reach]
        # Robots that may touch another robot this step; the others touch only static elements, which the
        # exact planar clearance rules out cheaply before asking PyBullet for contact points.
        crowd = set(near) if len(idx) > 1 else set()
        every, last = cfg.contact_check_every, cfg.substeps - 1
        boxes, circles, rad = self._boxes, self._circles, cfg.robot.radius
        for s in range(cfg.substeps):
            p.stepSimulation(physicsClientId=cid)
            if near and ((s + 1) % every == 0 or s == last):
                t = self.time + (s + 1) * cfg.dt
                for i in near:
                    if i not in crowd:
                        pos = p.getBasePositionAndOrientation(self._bodies[i], physicsClientId=cid)[0]
                        if _k.static_clearance(pos[0], pos[1], boxes, circles, rad) > _CONTACT_SLOP:
                            if self.robots[i]._touching:
                                self._release(i, t)
                            continue
                    self._check_contacts(i, t)
        for i in idx:
            if i not in near and self.robots[i]._touching:
                self._release(i, self.time + cfg.control_dt)
        r = cfg.robot.wheel_radius
        for i in idx:
            bid = self._bodies[i]
            pos, q = p.getBasePositionAndOrientation(bid, physicsClientId=cid)
            js = p.getJointStates(bid, _WHEELS, physicsClientId=cid)
            self._advance(
                self.robots[i], pos[0], pos[1], p.getEulerFromQuaternion(q)[2], r * (js[0][1] + js[1][1]) * 0.5
            )

    def _step_dynamic_free(self, i: int, cmd: list[float]) -> None:
        """:meth:`_step_dynamic` for one robot that no contact can reach this period (its exact planar clearance
        at the last sensing is beyond :meth:`_reach`): the command, the physics steps and the read-back, without
        the contact bookkeeping of the general loop (the same calls in the same order, ~3 µs less a step)."""
        cfg, cid, bid = self.config, self.physics.id, self._bodies[i]
        p.setJointMotorControlArray(
            bid, _WHEELS, p.VELOCITY_CONTROL, targetVelocities=cmd, forces=self._force, physicsClientId=cid
        )
        for _ in range(cfg.substeps):
            p.stepSimulation(physicsClientId=cid)
        st = self.robots[i]
        if st._touching:
            self._release(i, self.time + cfg.control_dt)
        pos, q = p.getBasePositionAndOrientation(bid, physicsClientId=cid)
        js = p.getJointStates(bid, _WHEELS, physicsClientId=cid)
        v_enc = cfg.robot.wheel_radius * (js[0][1] + js[1][1]) * 0.5
        self._advance(st, pos[0], pos[1], p.getEulerFromQuaternion(q)[2], v_enc)

    def _step_kinematic(self, idx: list[int], cmd: np.ndarray) -> None:
        """Unicycle motion, every robot in one compiled call (:func:`~.kernels.kinematic_moves`). A move is
        checked only when the exact planar clearance at the last sensing says a contact is possible; then the
        largest free fraction of it (1, 1/2, 1/4) is taken. Contacts are found in the plane
        (:func:`~.kernels.disc_overlaps`: the robot's disc against the arena's boxes, cylinders and the other
        robots' discs at their current poses), exactly the geometry PyBullet holds, without asking it; the
        robots' PyBullet bodies are moved only when something reads them (:meth:`sync_bodies`)."""
        cfg = self.config
        T = cfg.control_dt
        paths = np.zeros(self.n_robots)  # each robot's distance moved, added to its path_m below
        hits = _k.kinematic_moves(
            self.active_ids,
            self._poses,
            self._odoms,
            paths,
            cmd,
            self._clear,
            self._reach_m,
            cfg.robot.wheel_radius,
            cfg.robot.track,
            T,
            cfg.robot.radius,
            self._boxes,
            self._circles,
            self._active_mask,
        )
        names, robots, moved = self._element_names, self.robots, paths.tolist()
        for i in idx:
            robots[i].path_m += moved[i]
        for i, frac, kind, j, x, y in hits.tolist():  # each robot's contacts, in the order met, per fraction tried
            self._touch(int(i), [(names[int(kind)][int(j)], x, y)], self.time + T * frac)
        t_end = self.time + T
        for i in idx:  # (a robot's contacts and release touch only its own state: robot by robot as before)
            if robots[i]._touching:
                self._release(i, t_end)
        self._stale.update(idx)

    def _advance(self, st: RobotState, x: float, y: float, yaw: float, v_enc: float) -> None:
        """Record the new true pose and integrate odometry (encoder speed along the gyro heading)."""
        T = self.config.control_dt
        pose, odom = st.pose, st.odom
        px, py, _ = pose.tolist()  # Python floats: the same arithmetic, without numpy's per-scalar overhead
        ox, oy, oyaw = odom.tolist()
        st.path_m += math.hypot(x - px, y - py)
        yaw = math.atan2(math.sin(yaw), math.cos(yaw))
        mid = (oyaw + yaw) / 2 if abs(yaw - oyaw) < math.pi else yaw
        odom[0] = ox + v_enc * T * math.cos(mid)
        odom[1] = oy + v_enc * T * math.sin(mid)
        odom[2] = yaw
        pose[0], pose[1], pose[2] = x, y, yaw

    # ----------------------------------------------------------------- contacts
    def _check_contacts(self, i: int, t: float) -> None:
        cid, bid = self.client, self._bodies[i]
        hits = []
        seen = set()
        for pt in p.getContactPoints(bodyA=bid, physicsClientId=cid):
            other = pt[2]
            if other == self._built.floor or other == bid or other in seen or pt[8] > 1e-4:
                continue
            seen.add(other)
            hits.append((self._built.names.get(other, str(other)), pt[6][0], pt[6][1]))
        self._touch(i, hits, t)
        self._release(i, t)

    def _touch(self, i: int, hits: list[tuple[str, float, float]], t: float) -> None:
        st = self.robots[i]
        for name, x, y in hits:
            if name not in st._touching:
                st.collisions.append(Collision(t, float(x), float(y), name))
                self.collision_counts[i] += 1
                log.debug("robot %d collided with %s at t=%.2f s", i, name, t)
            st._touching[name] = t
            st.last_contact_time = t

    def _release(self, i: int, t: float) -> None:
        st = self.robots[i]
        rel = self.config.contact_release_s
        for name in [n for n, last in st._touching.items() if t - last > rel]:
            del st._touching[name]
        st.in_contact = bool(st._touching) and t - st.last_contact_time <= self.config.control_dt + 1e-9
        self.in_contact[i] = st.in_contact

    # ----------------------------------------------------------------- goals
    def deactivate(self, i: int) -> None:
        """Take robot i out of the world (it has finished): its body is removed and no longer sensed."""
        st = self.robots[i]
        if st.active:
            st.active = False
            self._active.remove(i)
            self.active_ids = np.asarray(self._active, dtype=np.int64)
            self._active_mask[i] = False
            self._stale.discard(i)
            self.physics.remove_robot(i)


_WHEELS = [0, 1]  # the wheels' joint indices (left, right)
_CONTACT_SLOP = 0.002  # m: planar gaps above this cannot be a contact (PyBullet's margins are smaller)
