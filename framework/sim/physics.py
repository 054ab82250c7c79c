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
from typing import TYPE_CHECKING

import numpy as np
import pybullet as p

from .geometry import Arena
from .robot import build_kinematic_body, build_wheeled_body

if TYPE_CHECKING:
    from .world import WorldConfig

__all__ = ["PhysicsClient", "Bodies", "DisplayError"]

_COLOURS = {"wall": [0.75, 0.75, 0.72, 1], "door_frame": [0.55, 0.35, 0.2, 1], "obstacle": [0.3, 0.6, 0.3, 1]}


class DisplayError(RuntimeError):
    """A GUI was asked for where there is no display."""


@dataclass
class Bodies:
    """The body ids of one build: the floor, each robot's (by robot index), and every body's name."""

    floor: int = -1
    robots: list[int] = field(default_factory=list)
    names: dict[int, str] = field(default_factory=dict)
    robot_index: dict[int, int] = field(default_factory=dict)  # body id -> robot index


class PhysicsClient:
    """A PyBullet client of its own, configured by a :class:`~.world.WorldConfig`; connects on first use."""

    def __init__(self, config: WorldConfig) -> None:
        self.config = config
        self._id: int | None = None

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

    def rebuild(self, arena: Arena, poses: np.ndarray) -> Bodies:
        """Clear the client and build ``arena`` with one robot at each of ``poses`` (N, 3)."""
        cfg, cid = self.config, self.id
        p.resetSimulation(physicsClientId=cid)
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
        build = build_wheeled_body if cfg.motion == "dynamic" else build_kinematic_body
        for i, (x, y, yaw) in enumerate(np.asarray(poses, dtype=float)):
            bid = build(cid, cfg.robot, float(x), float(y), float(yaw))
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
        return bodies

    def close(self) -> None:
        """Disconnect; safe to call twice."""
        if self._id is not None:
            try:
                p.disconnect(physicsClientId=self._id)
            except p.error:  # already gone (e.g. the GUI window was closed)
                pass
            self._id = None

    def __enter__(self) -> PhysicsClient:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
