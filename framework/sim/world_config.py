"""What a world is made of, apart from the arena: time step, control rate, motion, sensing, noise, the robot and
its sensors (:class:`WorldConfig`, read by :class:`~.world.World` and :class:`~.physics.PhysicsClient`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from ..validation import MAX_WHEEL_NOISE, option
from .robot import RobotSpec
from .sensors import LaserSpec, SonarSpec

__all__ = ["WorldConfig", "Motion", "Sensing"]

Motion = Literal["dynamic", "kinematic"]
Sensing = Literal["planar", "pybullet"]


@dataclass(frozen=True)
class WorldConfig:
    """Simulation settings shared by every scenario.

    - ``dt``: physics time step (s); ``control_hz``: decisions per second. ``1/dt`` must be a whole multiple
      of ``control_hz``. dt = 1/60 drives within 3 % of the ideal distance and costs a quarter of 1/240 per
      simulated second (measured: ``docs/design.md``).
    - ``solver_iterations``: PyBullet's constraint solver iterations (its default is 50; 10 is 2–3× faster and
      indistinguishable for a two-wheeled robot on a flat floor).
    - ``motion``: ``"dynamic"`` drives the wheel joints under PyBullet dynamics; ``"kinematic"`` integrates
      the unicycle model and moves the body by pose resets, rejecting moves that would overlap a body
      (found in the plane: the robot's disc against the arena's boxes, cylinders and the other robots).
    - ``sensing``: ``"planar"`` (compiled planar caster, default) or ``"pybullet"`` (``rayTestBatch``).
    - ``wheel_noise``: each wheel's speed is multiplied by (1 + N(0, wheel_noise)) at every control step.
    - ``contact_release_s``: a contact counts as over only after this long without touching, so a robot
      grinding along a wall makes one collision, not one per physics step.
    - ``gui``: connect to the PyBullet GUI (needs a display). Not part of a recorded configuration or a batch
      key: watching a run does not change it.
    - ``contact_check_every``: contacts are read every this many physics steps (3: at 20 Hz with dt = 1/60)
      and at the end of each control period, only for robots that were within reach of something at the last
      sensing, and only where the exact planar gap is under 2 mm; a touch shorter than 50 ms can go unseen.
    """

    dt: float = 1.0 / 60.0
    control_hz: float = 10.0
    solver_iterations: int = 10
    motion: Motion = option(
        "dynamic",
        "motion",
        "wheel dynamics or kinematic unicycle motion",
        kind="choice",
        choices=("dynamic", "kinematic"),
    )
    sensing: Sensing = option(
        "planar",
        "sensing",
        "planar ray caster or PyBullet rayTestBatch",
        kind="choice",
        choices=("planar", "pybullet"),
    )
    wheel_noise: float = option(
        0.02,
        "wheel-noise",
        f"wheel speed noise std as a fraction, 0 .. {MAX_WHEEL_NOISE:g}",
        minimum=0.0,
        maximum=MAX_WHEEL_NOISE,
        metavar="FRACTION",
    )
    contact_release_s: float = 0.2
    contact_check_every: int = 3
    gui: bool = field(default=False, metadata={"recorded": False})  # how to watch, not what runs: in no key
    robot: RobotSpec = field(default_factory=RobotSpec)
    laser: LaserSpec = field(default_factory=LaserSpec)
    sonar: SonarSpec = field(default_factory=SonarSpec)

    def __post_init__(self) -> None:
        if self.dt <= 0 or self.control_hz <= 0:
            raise ValueError(f"dt and control_hz must be > 0, got dt={self.dt}, control_hz={self.control_hz}")
        ratio = 1.0 / (self.dt * self.control_hz)
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise ValueError(
                f"physics rate 1/dt = {1 / self.dt:g} Hz must be a whole multiple of control_hz = "
                f"{self.control_hz:g} Hz (e.g. dt = 1/60 with 10, 12, 15, 20, 30 or 60 Hz)"
            )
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
        return round(1.0 / (self.dt * self.control_hz))

    @property
    def control_dt(self) -> float:
        return 1.0 / self.control_hz
