"""The arbiter plugin interface: given what its robot senses, an arbiter returns the behaviour to run.

To write one, subclass :class:`Arbiter` and implement :meth:`Arbiter.decide`. Optional hooks: :meth:`reset`
(called at the start of every episode with the arbiter's own seeded generator) and :meth:`trace` (the internals
of the last decision, written by ``immunav run --trace``). Set ``Config`` to a frozen dataclass to take options
(``immunav run --arbiter-opt key=value``), and ``description`` and ``version`` for ``immunav plugins``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .behaviours import Behaviour
from .door import DoorSighting, TrackedDoor
from .sensors import Readings

__all__ = ["Arbiter", "Observation", "NoConfig"]


@dataclass(frozen=True)
class NoConfig:
    """The configuration of a plugin that takes no options."""


@dataclass(slots=True)
class Observation:
    """Everything a robot knows at one decision.

    - ``readings``: laser (right to left) and sonar ranges, metres.
    - ``antigens``: the 9 antigen flags of the paper's table 1, by priority (see :mod:`.antigens`).
    - ``door``: the recognised door in the odometry frame, or None; ``sighting``: the door seen in this scan.
    - ``odom``: the robot's own pose estimate (x, y, yaw); ``time``: seconds since the start.
    - ``running``: the behaviour now running, ``preemptible``: whether choosing another will replace it.
    - ``in_contact``/``new_collision``/``collisions``: what the bumper says.
    """

    readings: Readings
    antigens: np.ndarray
    door: TrackedDoor | None
    sighting: DoorSighting | None
    odom: np.ndarray
    time: float
    running: Behaviour | None
    preemptible: bool
    in_contact: bool
    new_collision: bool
    collisions: int
    stuck: bool
    door_width: float


class Arbiter(ABC):
    """Chooses one of the 12 behaviours (:class:`~immunav.framework.behaviours.Behaviour`) at each decision."""

    Config: ClassVar[type] = NoConfig
    description: ClassVar[str] = ""
    version: ClassVar[int] = 0

    def __init__(self, config: Any = None) -> None:
        self.config = config if config is not None else self.Config()
        if not isinstance(self.config, self.Config):
            raise TypeError(f"{type(self).__name__} takes a {self.Config.__name__}, got {type(config).__name__}")
        self.rng = np.random.default_rng(0)

    def reset(self, rng: np.random.Generator) -> None:
        """Start of an episode. Framework-owned part: stores ``rng``; override and call ``super().reset``."""
        self.rng = rng

    @abstractmethod
    def decide(self, obs: Observation) -> int:
        """The behaviour to run now (an int in 0..11 or a :class:`Behaviour`)."""

    def trace(self) -> dict[str, Any]:
        """Internals of the last decision for ``--trace`` (optional)."""
        return {}
