"""The simulated world: one PyBullet client, an arena, N robots, sensing, collisions and goals.

A :class:`World` advances one *control period* per :meth:`World.step`: it applies each robot's wheel-speed
command (with the seeded wheel noise), advances physics, detects collisions, updates odometry, path length and
goal progress. :meth:`World.sense` casts laser and sonar for every active robot in one batch.

Reset rebuilds every body from the arena description (``resetSimulation``): ``saveState``/``restoreState``
is not bit-identical in PyBullet (``../shared/PERF-NOTES.md``), rebuilding is, so one seed replays exactly.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pybullet as p

from .geometry import Arena
from .raycast import PlanarCaster
from .robot import RobotSpec, build_kinematic_body, build_wheeled_body
from .sensors import LaserSpec, Readings, SensorLayout, SonarSpec

__all__ = ["WorldConfig", "World", "Collision", "RobotState"]

log = logging.getLogger(__name__)

Motion = Literal["dynamic", "kinematic"]
Sensing = Literal["planar", "pybullet"]


@dataclass(frozen=True)
class WorldConfig:
    """Simulation settings shared by every scenario.

    - ``dt``: physics time step (s); ``control_hz``: decisions per second. ``1/dt`` must be a whole multiple
      of ``control_hz``. dt = 1/60 drives within 3 % of the ideal distance and costs a quarter of 1/240 per
      simulated second (PERF-NOTES).
    - ``solver_iterations``: PyBullet's constraint solver iterations (its default is 50; 10 is 2–3× faster and
      indistinguishable for a two-wheeled robot on a flat floor).
    - ``motion``: ``"dynamic"`` drives the wheel joints under PyBullet dynamics; ``"kinematic"`` integrates
      the unicycle model and moves the body by pose resets, rejecting moves that would overlap a body
      (found with PyBullet's ``getOverlappingObjects`` and ``getClosestPoints``).
    - ``sensing``: ``"planar"`` (numpy caster, default) or ``"pybullet"`` (``rayTestBatch``).
    - ``wheel_noise``: each wheel's speed is multiplied by (1 + N(0, wheel_noise)) at every control step.
    - ``contact_release_s``: a contact counts as over only after this long without touching, so a robot
      grinding along a wall makes one collision, not one per physics step.
    - ``contact_check_every``: contacts are read every this many physics steps (2: at 30 Hz with dt = 1/60),
      and only for robots that were within reach of something at the last sensing; a touch shorter than
      that (33 ms) can go unseen.
    """

    dt: float = 1.0 / 60.0
    control_hz: float = 10.0
    solver_iterations: int = 10
    motion: Motion = "dynamic"
    sensing: Sensing = "planar"
    wheel_noise: float = 0.02
    contact_release_s: float = 0.2
    contact_check_every: int = 2
    gui: bool = False
    robot: RobotSpec = field(default_factory=RobotSpec)
    laser: LaserSpec = field(default_factory=LaserSpec)
    sonar: SonarSpec = field(default_factory=SonarSpec)

    def __post_init__(self) -> None:
        if self.dt <= 0 or self.control_hz <= 0:
            raise ValueError(f"dt and control_hz must be > 0, got dt={self.dt}, control_hz={self.control_hz}")
        ratio = 1.0 / (self.dt * self.control_hz)
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise ValueError(f"physics rate 1/dt = {1 / self.dt:g} Hz must be a whole multiple of control_hz = "
                             f"{self.control_hz:g} Hz (e.g. dt = 1/60 with 10, 12, 15, 20, 30 or 60 Hz)")
        if self.motion not in ("dynamic", "kinematic"):
            raise ValueError(f"motion must be 'dynamic' or 'kinematic', got {self.motion!r}")
        if self.sensing not in ("planar", "pybullet"):
            raise ValueError(f"sensing must be 'planar' or 'pybullet', got {self.sensing!r}")
        if self.contact_check_every < 1:
            raise ValueError(f"contact_check_every must be >= 1, got {self.contact_check_every}")
        if self.solver_iterations < 1:
            raise ValueError(f"solver_iterations must be >= 1, got {self.solver_iterations}")
        if not 0 <= self.wheel_noise < 1:
            raise ValueError(f"wheel_noise must be in [0, 1), got {self.wheel_noise}")

    @property
    def substeps(self) -> int:
        return int(round(1.0 / (self.dt * self.control_hz)))

    @property
    def control_dt(self) -> float:
        return 1.0 / self.control_hz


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

    def __init__(self, config: WorldConfig | None = None, n_robots: int = 1) -> None:
        if n_robots < 1:
            raise ValueError(f"n_robots must be >= 1, got {n_robots}")
        self.config = config or WorldConfig()
        self.n_robots = n_robots
        self.layout = SensorLayout(self.config.laser, self.config.sonar)
        self.arena: Arena | None = None
        self.caster: PlanarCaster | None = None
        self.rng = np.random.default_rng(0)
        self.time = 0.0
        self.robots: list[RobotState] = []
        self._client: int | None = None
        self._bodies: list[int] = []
        self._names: dict[int, str] = {}
        self._floor = -1
        self._boxes = np.zeros((0, 4))
        self._circles = np.zeros((0, 3))

    # ----------------------------------------------------------------- lifecycle
    @property
    def client(self) -> int:
        if self._client is None:
            raise RuntimeError("the world has no physics client: call reset() first (or it was closed)")
        return self._client

    def reset(self, arena: Arena, poses: np.ndarray, rng: np.random.Generator) -> None:
        """Rebuild every body of ``arena``, place the robots at ``poses`` (N, 3); ``rng`` drives all noise."""
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        if len(poses) != self.n_robots:
            raise ValueError(f"reset needs {self.n_robots} poses, got {len(poses)}")
        self.rng = rng
        if arena is not self.arena:
            self.arena = arena
            self.caster = PlanarCaster(arena)
            self._boxes = arena.box_arrays()
            self._circles = arena.circle_arrays()
        cfg = self.config
        if self._client is None:
            self._client = p.connect(p.GUI if cfg.gui else p.DIRECT)
        cid = self._client
        p.resetSimulation(physicsClientId=cid)
        p.setGravity(0, 0, -9.81, physicsClientId=cid)
        p.setPhysicsEngineParameter(fixedTimeStep=cfg.dt, numSolverIterations=cfg.solver_iterations,
                                    physicsClientId=cid)
        self._names = {}
        self._floor = p.createMultiBody(0, p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid),
                                        physicsClientId=cid)
        for b in arena.boxes:
            he = [b.hx, b.hy, b.height / 2]
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=he, physicsClientId=cid)
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=he, rgbaColor=_COLOURS[b.kind], physicsClientId=cid)
            bid = p.createMultiBody(0, col, vis, basePosition=[b.cx, b.cy, b.height / 2], physicsClientId=cid)
            self._names[bid] = b.name
        for c in arena.cylinders:
            col = p.createCollisionShape(p.GEOM_CYLINDER, radius=c.radius, height=c.height, physicsClientId=cid)
            vis = p.createVisualShape(p.GEOM_CYLINDER, radius=c.radius, length=c.height,
                                      rgbaColor=_COLOURS[c.kind], physicsClientId=cid)
            bid = p.createMultiBody(0, col, vis, basePosition=[c.cx, c.cy, c.height / 2], physicsClientId=cid)
            self._names[bid] = c.name
        build = build_wheeled_body if cfg.motion == "dynamic" else build_kinematic_body
        self._bodies = []
        self.robots = []
        for i, (x, y, yaw) in enumerate(poses):
            bid = build(cid, cfg.robot, float(x), float(y), float(yaw))
            self._bodies.append(bid)
            self._names[bid] = f"robot_{i}"
            self.robots.append(RobotState(pose=np.array([x, y, yaw]), odom=np.array([x, y, yaw])))
        self._body_index = {b: i for i, b in enumerate(self._bodies)}
        if cfg.motion == "dynamic":
            for bid in self._bodies:
                p.setJointMotorControlArray(bid, [0, 1], p.VELOCITY_CONTROL, targetVelocities=[0, 0],
                                            forces=[cfg.robot.motor_force] * 2, physicsClientId=cid)
        self.time = 0.0

    def close(self) -> None:
        """Disconnect the physics client; safe to call twice."""
        if self._client is not None:
            try:
                p.disconnect(physicsClientId=self._client)
            except p.error:  # already gone (e.g. the GUI window was closed)
                pass
            self._client = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # interpreter shutdown: pybullet may be gone already
            pass

    # ----------------------------------------------------------------- sensing
    def active_indices(self) -> list[int]:
        return [i for i, r in enumerate(self.robots) if r.active]

    def sense(self) -> list[Readings | None]:
        """Laser and sonar readings for every robot (None for robots that have left the world)."""
        idx = self.active_indices()
        out: list[Readings | None] = [None] * self.n_robots
        if not idx:
            return out
        poses = np.array([self.robots[i].pose for i in idx])
        rs = self.config.robot.radius
        if self.config.sensing == "planar":
            radii = np.full(len(idx), rs) if len(idx) > 1 else None
            ranges = self.caster.cast(poses[:, :2], poses[:, 2], self.layout.cos_off, self.layout.sin_off,
                                      self.layout.cast_range, radii)
        else:
            ranges = self.layout.cast_pybullet(self.client, poses, self.config.robot.sensor_height, rs + 1e-3)
        for i, r in zip(idx, self.layout.split(ranges, self.rng, rs)):
            out[i] = r
        return out

    def clearance(self, i: int) -> float:
        """Exact distance from robot i's body edge to the nearest arena element or other active robot."""
        x, y = self.robots[i].pose[:2]
        best = math.inf
        if self._boxes.size:
            b = self._boxes
            dx = np.maximum(np.maximum(b[:, 0] - x, x - b[:, 2]), 0.0)
            dy = np.maximum(np.maximum(b[:, 1] - y, y - b[:, 3]), 0.0)
            best = math.sqrt(float((dx * dx + dy * dy).min()))
        if self._circles.size:
            c = self._circles
            best = min(best, float((np.hypot(c[:, 0] - x, c[:, 1] - y) - c[:, 2]).min()))
        if self.n_robots > 1:
            rad = self.config.robot.radius
            for j, other in enumerate(self.robots):
                if j != i and other.active:
                    best = min(best, math.hypot(other.pose[0] - x, other.pose[1] - y) - rad)
        return best - self.config.robot.radius

    # ----------------------------------------------------------------- stepping
    def step(self, wheel_speeds: np.ndarray) -> None:
        """Advance one control period with target wheel speeds (N, 2) in rad/s, (left, right)."""
        cfg = self.config
        cmd = np.asarray(wheel_speeds, dtype=float).reshape(self.n_robots, 2)
        vmax = cfg.robot.max_wheel_speed
        cmd = np.clip(cmd, -vmax, vmax)
        if cfg.wheel_noise > 0:
            cmd = cmd * (1.0 + self.rng.normal(0.0, cfg.wheel_noise, cmd.shape))
        idx = self.active_indices()
        for i in idx:
            self.robots[i].wheel_cmd = cmd[i]
        if cfg.motion == "dynamic":
            self._step_dynamic(idx, cmd)
        else:
            self._step_kinematic(idx, cmd)
        self.time += cfg.control_dt
        for i in idx:
            self._update_goal(i)

    def _step_dynamic(self, idx: list[int], cmd: np.ndarray) -> None:
        cfg, cid = self.config, self.client
        force = [cfg.robot.motor_force] * 2
        for i in idx:
            p.setJointMotorControlArray(self._bodies[i], [0, 1], p.VELOCITY_CONTROL,
                                        targetVelocities=cmd[i].tolist(), forces=force, physicsClientId=cid)
        reach = cfg.robot.max_speed * cfg.control_dt * 1.5 + 0.01
        near = [i for i in idx if self.clearance(i) < reach]
        every, last = cfg.contact_check_every, cfg.substeps - 1
        for s in range(cfg.substeps):
            p.stepSimulation(physicsClientId=cid)
            if near and ((s + 1) % every == 0 or s == last):
                t = self.time + (s + 1) * cfg.dt
                for i in near:
                    self._check_contacts(i, t)
        r = cfg.robot.wheel_radius
        for i in idx:
            st = self.robots[i]
            pos, q = p.getBasePositionAndOrientation(self._bodies[i], physicsClientId=cid)
            yaw = p.getEulerFromQuaternion(q)[2]
            wl, wr = (js[1] for js in p.getJointStates(self._bodies[i], [0, 1], physicsClientId=cid))
            self._advance(st, pos[0], pos[1], yaw, r * (wl + wr) / 2)

    def _step_kinematic(self, idx: list[int], cmd: np.ndarray) -> None:
        cfg, cid = self.config, self.client
        r, track, T = cfg.robot.wheel_radius, cfg.robot.track, cfg.control_dt
        z = cfg.robot.base_z
        for i in idx:
            st = self.robots[i]
            v = r * (cmd[i, 0] + cmd[i, 1]) / 2
            w = r * (cmd[i, 1] - cmd[i, 0]) / track
            x, y, yaw = st.pose
            moved = False
            for frac in (1.0, 0.5, 0.25):
                nx, ny, nyaw = _unicycle(x, y, yaw, v, w, T * frac)
                p.resetBasePositionAndOrientation(self._bodies[i], [nx, ny, z],
                                                  p.getQuaternionFromEuler([0, 0, nyaw]), physicsClientId=cid)
                hits = self._overlaps(i)
                if not hits:
                    moved = True
                    break
                self._touch(i, hits, self.time + T * frac)
            if not moved:  # not even a quarter of the move is free: turn only if that is free, else stay
                nyaw = yaw + w * T
                p.resetBasePositionAndOrientation(self._bodies[i], [x, y, z],
                                                  p.getQuaternionFromEuler([0, 0, nyaw]), physicsClientId=cid)
                nx, ny = x, y
            self._release(i, self.time + T)
            self._advance(st, nx, ny, nyaw, v)

    def _advance(self, st: RobotState, x: float, y: float, yaw: float, v_enc: float) -> None:
        """Record the new true pose and integrate odometry (encoder speed along the gyro heading)."""
        T = self.config.control_dt
        st.path_m += float(math.hypot(x - st.pose[0], y - st.pose[1]))
        mid = (st.odom[2] + yaw) / 2 if abs(yaw - st.odom[2]) < math.pi else yaw
        st.odom = np.array([st.odom[0] + v_enc * T * math.cos(mid), st.odom[1] + v_enc * T * math.sin(mid), yaw])
        st.pose = np.array([x, y, math.atan2(math.sin(yaw), math.cos(yaw))])

    # ----------------------------------------------------------------- contacts
    def _overlaps(self, i: int) -> list[tuple[str, float, float]]:
        """Elements robot i's body penetrates at its current (reset) pose, with a contact point each."""
        cid, bid = self.client, self._bodies[i]
        lo, hi = p.getAABB(bid, physicsClientId=cid)
        hits: list[tuple[str, float, float]] = []
        seen: set[int] = set()
        for other, _link in p.getOverlappingObjects(lo, hi, physicsClientId=cid) or ():
            if other in (bid, self._floor) or other in seen:
                continue
            seen.add(other)
            j = self._body_index.get(other)
            if j is not None and not self.robots[j].active:
                continue
            pts = p.getClosestPoints(bid, other, 0.0, physicsClientId=cid)
            for pt in pts:
                if pt[8] < 0.0:
                    hits.append((self._names.get(other, str(other)), pt[5][0], pt[5][1]))
                    break
        return hits

    def _check_contacts(self, i: int, t: float) -> None:
        cid, bid = self.client, self._bodies[i]
        hits = []
        seen = set()
        for pt in p.getContactPoints(bodyA=bid, physicsClientId=cid):
            other = pt[2]
            if other == self._floor or other == bid or other in seen or pt[8] > 1e-4:
                continue
            seen.add(other)
            hits.append((self._names.get(other, str(other)), pt[5][0], pt[5][1]))
        self._touch(i, hits, t)
        self._release(i, t)

    def _touch(self, i: int, hits: list[tuple[str, float, float]], t: float) -> None:
        st = self.robots[i]
        for name, x, y in hits:
            if name not in st._touching:
                st.collisions.append(Collision(t, float(x), float(y), name))
                log.debug("robot %d collided with %s at t=%.2f s", i, name, t)
            st._touching[name] = t
            st.last_contact_time = t

    def _release(self, i: int, t: float) -> None:
        st = self.robots[i]
        rel = self.config.contact_release_s
        for name in [n for n, last in st._touching.items() if t - last > rel]:
            del st._touching[name]
        st.in_contact = bool(st._touching) and t - st.last_contact_time <= self.config.control_dt + 1e-9

    # ----------------------------------------------------------------- goals
    def _update_goal(self, i: int) -> None:
        st = self.robots[i]
        goals = self.arena.goals
        if st.goal_index < len(goals) and goals[st.goal_index].contains_disc(
                st.pose[0], st.pose[1], self.config.robot.radius):
            st.goal_index += 1
            if st.goal_index == len(goals):
                st.passed_time = self.time

    def deactivate(self, i: int) -> None:
        """Take robot i out of the world (it has finished): its body is removed and no longer sensed."""
        st = self.robots[i]
        if st.active:
            st.active = False
            p.removeBody(self._bodies[i], physicsClientId=self.client)

    def bare_step(self) -> None:
        """Advance physics one control period with no sensing, control or bookkeeping (for benchmarks)."""
        for _ in range(self.config.substeps):
            p.stepSimulation(physicsClientId=self.client)


def _unicycle(x: float, y: float, yaw: float, v: float, w: float, t: float) -> tuple[float, float, float]:
    """Exact unicycle motion for time t at forward speed v and turn rate w."""
    if abs(w) < 1e-9:
        return x + v * t * math.cos(yaw), y + v * t * math.sin(yaw), yaw
    nyaw = yaw + w * t
    rad = v / w
    return x + rad * (math.sin(nyaw) - math.sin(yaw)), y - rad * (math.cos(nyaw) - math.cos(yaw)), nyaw


_COLOURS = {"wall": [0.75, 0.75, 0.72, 1], "door_frame": [0.55, 0.35, 0.2, 1], "obstacle": [0.3, 0.6, 0.3, 1]}
