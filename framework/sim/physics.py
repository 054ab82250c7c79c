"""One PyBullet client and the bodies built in it from an arena description.

:class:`PhysicsClient` connects (DIRECT, or the GUI when asked and a display exists), configures the engine
(gravity, time step, solver iterations), builds an arena's floor, boxes and cylinders and the robots' bodies, and
disconnects. Every call passes ``physicsClientId``. It is a context manager and :meth:`~PhysicsClient.close` is
safe to call twice; nothing relies on garbage collection to disconnect.

Rebuilding from the description (``resetSimulation`` and every body again) is how a world is reset:
``saveState``/``restoreState`` is not bit-identical in PyBullet, rebuilding is, so one seed replays exactly.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from types import TracebackType

import numpy as np
import pybullet as p

from ..errors import ImmunavError
from .geometry import Arena
from .robot import build_kinematic_body, build_wheeled_body
from .world_config import WorldConfig

__all__ = ["PhysicsClient", "Bodies", "DisplayError"]

_PARK = 1.0e4  # m: where kinematic robots that have left the world wait, far from any arena
_COLOURS = {"wall": [0.75, 0.75, 0.72, 1], "door_frame": [0.55, 0.35, 0.2, 1], "obstacle": [0.3, 0.6, 0.3, 1]}


class DisplayError(ImmunavError, RuntimeError):
    """A GUI was asked for where there is no display."""


@dataclass
class Bodies:
    """The body ids of one build: the floor, each robot's (by robot index), and every body's name."""

    floor: int = -1
    robots: list[int] = field(default_factory=list)
    names: dict[int, str] = field(default_factory=dict)
    robot_index: dict[int, int] = field(default_factory=dict)  # body id -> robot index


class PhysicsClient:
    """A PyBullet client of its own, configured by a :class:`~.world_config.WorldConfig`; connects on first use."""

    #: Wheeled bodies removed (and built again) after which the client is cleared and built anew all the same.
    #: PyBullet keeps ~3.4 kB per removed multibody until ``resetSimulation`` (measured: +17 MB over 5,000
    #: respawns of one robot, +0.1 MB over 5,000 full builds, which also hand the memory back); clearing every
    #: 256 removed bodies bounds that at ~1 MB, for ~4 ms per 256 one-robot episodes. Replays are bit-identical
    #: either way.
    clear_every = 256

    def __init__(self, config: WorldConfig, reuse_bodies: bool = True) -> None:
        self.config = config
        self.reuse_bodies = reuse_bodies
        self._id: int | None = None
        self._bodies: Bodies | None = None
        self._static: tuple | None = None  # what the static bodies were built from: (boxes, cylinders, robots)
        self._present: set[int] = set()  # indices of the robots whose bodies exist
        self._shapes: dict[str, int] = {}  # the robots' shape ids, shared by every robot body of this client
        self._parked: set[int] = set()  # kinematic robots moved out of the arena
        self._respawns = 0  # wheeled bodies removed and built again since the client was last cleared

    @property
    def id(self) -> int:
        """The client id (connecting first if need be)."""
        if self._id is None:
            self._id = self._connect()
        return self._id

    @property
    def connected(self) -> bool:
        return self._id is not None

    def _connect(self) -> int:
        if self.config.gui and sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
            # PyBullet would end the whole process ("cannot connect to X server"): refuse instead.
            raise DisplayError(
                "the PyBullet GUI needs a display and DISPLAY is not set; run headless "
                "(gui=False, render_mode='rgb_array') or under xvfb-run"
            )
        return p.connect(p.GUI if self.config.gui else p.DIRECT)

    def remove_robot(self, i: int) -> None:
        """Take robot i's body out of the arena (it has left the world). A wheeled body is removed (a later
        :meth:`rebuild` builds it again); a kinematic body, which is never stepped, is parked far outside the
        arena, to be put back in place by the next :meth:`rebuild`."""
        if self._bodies is None or i not in self._present:
            return
        self._present.discard(i)
        bid = self._bodies.robots[i]
        if self.config.motion == "kinematic":
            p.resetBasePositionAndOrientation(
                bid, [_PARK + 10.0 * i, _PARK, 0.0], [0, 0, 0, 1], physicsClientId=self.id
            )
            self._parked.add(i)
        else:
            p.removeBody(bid, physicsClientId=self.id)

    def rebuild(self, arena: Arena, poses: np.ndarray) -> Bodies:
        """The client holding ``arena`` with one robot at each of ``poses`` (N, 3), as if built from nothing.

        When the client already holds the same static geometry (and ``reuse_bodies``), only the robots are
        reset: wheeled bodies are removed and built again (~1.3 ms instead of ~4–5 ms for one-door-v0),
        kinematic bodies are moved to their new poses; otherwise the client is cleared (``resetSimulation``) and
        everything is built. All give bit-identical runs: a wheeled body built anew has fresh contact caches, and
        a kinematic body is only ever read by geometric queries. Several wheeled robots are always built from
        nothing: removed and built again, their contacts with each other are solved in another order than in a
        fresh client (PyBullet's broadphase keeps counting its proxies; a team replayed after another seed
        diverged within 3 s), so their runs would depend on the episodes before. (Resetting a wheeled body's pose, velocities
        and joints in place does not: some of PyBullet's state survives, e.g. contact manifolds with warm-start
        impulses; replays diverged in 5 of 12 seeds with contacts, and in 7 of 12 without, even with its
        collision filters reset and its links put to sleep while waiting.)
        """
        poses = np.asarray(poses, dtype=float)
        key = (arena.boxes, arena.cylinders, len(poses))
        dynamic = self.config.motion == "dynamic"
        fresh_due = dynamic and (self._respawns >= self.clear_every or len(poses) > 1)
        if self.reuse_bodies and self._bodies is not None and key == self._static and not fresh_due:
            if self.config.motion == "dynamic":
                self._respawns += len(self._present)
            return self._respawn(self._bodies, poses)
        self._respawns = 0
        self._bodies = self._full(arena, poses)
        self._static = key
        self._present = set(range(len(poses)))
        self._parked = set()
        return self._bodies

    def _respawn(self, bodies: Bodies, poses: np.ndarray) -> Bodies:
        """Every robot at ``poses``: kinematic bodies are moved there (only geometric queries ever read them);
        wheeled bodies that remain are removed and every robot is built again, in index order."""
        cid = self.id
        if self.config.motion == "kinematic":
            z = self.config.robot.base_z
            for bid, (x, y, yaw) in zip(bodies.robots, poses):
                p.resetBasePositionAndOrientation(
                    bid, [x, y, z], p.getQuaternionFromEuler([0, 0, yaw]), physicsClientId=cid
                )
            self._present = set(range(len(poses)))
            self._parked.clear()
            return bodies
        for i in sorted(self._present):
            p.removeBody(bodies.robots[i], physicsClientId=cid)
        for bid in bodies.robots:
            del bodies.names[bid], bodies.robot_index[bid]
        bodies.robots.clear()
        self._add_robots(bodies, poses)
        self._present = set(range(len(poses)))
        return bodies

    def _add_robots(self, bodies: Bodies, poses: np.ndarray) -> None:
        cfg, cid = self.config, self.id
        build = build_wheeled_body if cfg.motion == "dynamic" else build_kinematic_body
        for i, (x, y, yaw) in enumerate(poses):
            bid = build(cid, cfg.robot, float(x), float(y), float(yaw), self._shapes)
            bodies.robots.append(bid)
            bodies.names[bid] = f"robot_{i}"
            bodies.robot_index[bid] = i
        if cfg.motion == "dynamic":
            for bid in bodies.robots:
                p.setJointMotorControlArray(
                    bid,
                    [0, 1],
                    p.VELOCITY_CONTROL,
                    targetVelocities=[0, 0],
                    forces=[cfg.robot.motor_force] * 2,
                    physicsClientId=cid,
                )

    def _full(self, arena: Arena, poses: np.ndarray) -> Bodies:
        """Clear the client and build ``arena`` with one robot at each of ``poses`` (N, 3)."""
        cfg, cid = self.config, self.id
        p.resetSimulation(physicsClientId=cid)
        self._shapes = {}  # shape ids die with the simulation
        p.setGravity(0, 0, -9.81, physicsClientId=cid)
        p.setPhysicsEngineParameter(
            fixedTimeStep=cfg.dt, numSolverIterations=cfg.solver_iterations, physicsClientId=cid
        )
        bodies = Bodies(
            floor=p.createMultiBody(0, p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid), physicsClientId=cid)
        )
        for b in arena.boxes:
            he = [b.hx, b.hy, b.height / 2]
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=he, physicsClientId=cid)
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=he, rgbaColor=_COLOURS[b.kind], physicsClientId=cid)
            bid = p.createMultiBody(0, col, vis, basePosition=[b.cx, b.cy, b.height / 2], physicsClientId=cid)
            bodies.names[bid] = b.name
        for c in arena.cylinders:
            col = p.createCollisionShape(p.GEOM_CYLINDER, radius=c.radius, height=c.height, physicsClientId=cid)
            vis = p.createVisualShape(
                p.GEOM_CYLINDER, radius=c.radius, length=c.height, rgbaColor=_COLOURS[c.kind], physicsClientId=cid
            )
            bid = p.createMultiBody(0, col, vis, basePosition=[c.cx, c.cy, c.height / 2], physicsClientId=cid)
            bodies.names[bid] = c.name
        self._add_robots(bodies, poses)
        return bodies

    def close(self) -> None:
        """Disconnect; safe to call twice."""
        if self._id is not None:
            try:
                p.disconnect(physicsClientId=self._id)
            except p.error:  # already gone (e.g. the GUI window was closed)
                pass
            self._id = None
            self._bodies = None
            self._static = None

    def __enter__(self) -> PhysicsClient:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
