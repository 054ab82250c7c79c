"""The robot: a small differential-drive base, built as a PyBullet multibody.

Dimensions (the paper gives none; see docs/design.md for the reasoning):

- body: a cylinder 0.12 m across (radius 0.06 m), 0.07 m tall, its underside 0.03 m above the floor. The door is
  0.22 m wide, so the body has 5 cm to spare on each side: small enough to pass, large enough that a careless
  approach clips the door frame, as in the paper (``docs/design.md``).
- wheels: radius 0.025 m, 0.01 m wide, track (wheel base) 0.10 m, so both lie inside the body's footprint.
- top wheel speed 8 rad/s: 0.2 m/s forward, 4 rad/s turning in place. 0.2 m/s is the speed of small research
  robots of this size (e-puck 0.13 m/s, Khepera IV 0.8 m/s) and lets the robot cross the 1 m room in 5 s.
- two frictionless spherical casters (radius 0.0125 m) front and back keep the body level; the body itself is
  frictionless so it slides along a wall it touches instead of sticking to it.
- the laser and sonar sit at the body's centre, 0.08 m above the floor (below the top of other robots' bodies,
  so robots see each other).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pybullet as p

__all__ = ["RobotSpec", "build_wheeled_body", "build_kinematic_body"]


@dataclass(frozen=True)
class RobotSpec:
    """Physical parameters of the differential-drive robot (SI units)."""

    radius: float = 0.06
    body_height: float = 0.07
    clearance: float = 0.03
    wheel_radius: float = 0.025
    wheel_width: float = 0.01
    track: float = 0.10
    max_wheel_speed: float = 8.0  # rad/s
    body_mass: float = 0.6
    wheel_mass: float = 0.05
    motor_force: float = 0.2  # N m, the velocity motors' torque limit
    sensor_height: float = 0.08

    def __post_init__(self) -> None:
        for name in (
            "radius",
            "body_height",
            "wheel_radius",
            "track",
            "max_wheel_speed",
            "body_mass",
            "wheel_mass",
            "motor_force",
        ):
            if getattr(self, name) <= 0:
                raise ValueError(f"robot {name} must be > 0, got {getattr(self, name)!r}")
        if self.track / 2 + self.wheel_width / 2 > self.radius:
            raise ValueError(f"robot wheels (track {self.track}) must fit inside the body radius {self.radius}")
        if not self.clearance < self.sensor_height < self.clearance + self.body_height:
            raise ValueError(
                f"sensor_height {self.sensor_height} must lie within the body "
                f"({self.clearance}..{self.clearance + self.body_height})"
            )

    @property
    def max_speed(self) -> float:
        """Top forward speed, m/s."""
        return self.max_wheel_speed * self.wheel_radius

    @property
    def max_turn_rate(self) -> float:
        """Top turn rate in place, rad/s."""
        return 2.0 * self.max_speed / self.track

    @property
    def base_z(self) -> float:
        """Height of the body's centre above the floor."""
        return self.clearance + self.body_height / 2


def build_wheeled_body(
    client: int, spec: RobotSpec, x: float, y: float, yaw: float, shapes: dict[str, int] | None = None
) -> int:
    """A body with two driven wheel joints (0 = left, 1 = right) and two casters, standing on the floor.

    ``shapes``: a cache of this client's shape ids, filled on first use, so bodies built again later (a world
    reset) share them (shapes live until the client's ``resetSimulation``)."""
    shapes = {} if shapes is None else shapes
    if "wheeled" not in shapes:
        shapes["wheeled"], shapes["wheeled_vis"], shapes["wheel"] = _wheeled_shapes(client, spec)
    col, vis, wheel = shapes["wheeled"], shapes["wheeled_vis"], shapes["wheel"]
    zc = spec.base_z
    wz = spec.wheel_radius - zc
    body = p.createMultiBody(
        baseMass=spec.body_mass,
        baseCollisionShapeIndex=col,
        baseVisualShapeIndex=vis,
        basePosition=[x, y, zc],
        baseOrientation=p.getQuaternionFromEuler([0, 0, yaw]),
        linkMasses=[spec.wheel_mass] * 2,
        linkCollisionShapeIndices=[wheel, wheel],
        linkVisualShapeIndices=[-1, -1],
        linkPositions=[[0, spec.track / 2, wz], [0, -spec.track / 2, wz]],
        linkOrientations=[[0, 0, 0, 1]] * 2,
        linkInertialFramePositions=[[0, 0, 0]] * 2,
        linkInertialFrameOrientations=[[0, 0, 0, 1]] * 2,
        linkParentIndices=[0, 0],
        linkJointTypes=[p.JOINT_REVOLUTE] * 2,
        linkJointAxis=[[0, 1, 0]] * 2,
        physicsClientId=client,
    )
    p.changeDynamics(body, -1, lateralFriction=0.0, spinningFriction=0.0, rollingFriction=0.0, physicsClientId=client)
    for j in (0, 1):
        p.changeDynamics(body, j, lateralFriction=1.0, physicsClientId=client)
    return body


def _wheeled_shapes(client: int, spec: RobotSpec) -> tuple[int, int, int]:
    zc = spec.base_z
    caster_r = spec.clearance / 2 - 0.0025
    col = p.createCollisionShapeArray(
        [p.GEOM_CYLINDER, p.GEOM_SPHERE, p.GEOM_SPHERE],
        radii=[spec.radius, caster_r, caster_r],
        lengths=[spec.body_height, 0.0, 0.0],
        collisionFramePositions=[
            [0, 0, 0],
            [0.75 * spec.radius, 0, caster_r - zc],
            [-0.75 * spec.radius, 0, caster_r - zc],
        ],
        physicsClientId=client,
    )
    vis = _body_visual(client, spec, [0.2, 0.4, 0.9, 1])
    axle = p.getQuaternionFromEuler([math.pi / 2, 0, 0])
    wheel = p.createCollisionShape(
        p.GEOM_CYLINDER,
        radius=spec.wheel_radius,
        height=spec.wheel_width,
        collisionFrameOrientation=axle,
        physicsClientId=client,
    )
    return col, vis, wheel


def build_kinematic_body(
    client: int, spec: RobotSpec, x: float, y: float, yaw: float, shapes: dict[str, int] | None = None
) -> int:
    """A plain cylinder for kinematic motion: moved by pose resets, never stepped, used only for queries.

    It has mass > 0: PyBullet reports no contacts between a mass-0 body and static walls. ``shapes`` as in
    :func:`build_wheeled_body`.
    """
    shapes = {} if shapes is None else shapes
    if "kinematic" not in shapes:
        shapes["kinematic"] = p.createCollisionShape(
            p.GEOM_CYLINDER, radius=spec.radius, height=spec.body_height, physicsClientId=client
        )
        shapes["kinematic_vis"] = _body_visual(client, spec, [0.9, 0.4, 0.2, 1])
    return p.createMultiBody(
        baseMass=spec.body_mass,
        baseCollisionShapeIndex=shapes["kinematic"],
        baseVisualShapeIndex=shapes["kinematic_vis"],
        basePosition=[x, y, spec.base_z],
        baseOrientation=p.getQuaternionFromEuler([0, 0, yaw]),
        physicsClientId=client,
    )


def _body_visual(client: int, spec: RobotSpec, rgba: list[float]) -> int:
    """The body's look: a cylinder with a light mark on top at the front, so pictures show the heading."""
    mark = spec.radius * 0.35
    return p.createVisualShapeArray(
        [p.GEOM_CYLINDER, p.GEOM_BOX],
        radii=[spec.radius, 0],
        lengths=[spec.body_height, 0],
        halfExtents=[[0, 0, 0], [mark, mark / 2, 0.002]],
        visualFramePositions=[[0, 0, 0], [spec.radius - mark, 0, spec.body_height / 2 + 0.002]],
        rgbaColors=[rgba, [1, 1, 0.3, 1]],
        physicsClientId=client,
    )
