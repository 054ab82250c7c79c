"""The arbiter plugin interface: given what its robot senses, an arbiter returns the behaviour to run.

To write one, subclass :class:`Arbiter` and implement :meth:`Arbiter.decide`. Optional hooks: :meth:`setup`
(what the simulation it will drive is like, before its first episode: the behaviour set, the control period),
:meth:`reset` (called at the start of every episode, and of every cycle of a run, with the arbiter's own seeded
generator; what the arbiter has learnt is its own to keep), :meth:`trace` (the internals of the last decision,
written by ``immunav run --trace``) and :meth:`stats` (figures about its decisions, stored with a run's result). Set ``Config`` to a frozen dataclass to take options
(``immunav run --arbiter-opt key=value``), and ``description`` and ``version`` for ``immunav plugins``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..nav.behaviours import Behaviour
from ..nav.door import DoorSighting, TrackedDoor
from ..sim.sensors import Readings

__all__ = ["Arbiter", "ArbiterContext", "Observation", "NoConfig"]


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
    - ``running``: the behaviour now running, ``running_since``: when it started (with ``running``, it tells one
      run of a behaviour from the next), ``running_done``: whether it has ended (the next choice starts one anew),
      ``preemptible``: whether choosing another will replace it.
    - ``in_contact``/``new_collision``/``collisions``: what the bumper says.
    """

    readings: Readings
    antigens: np.ndarray
    door: TrackedDoor | None
    sighting: DoorSighting | None
    odom: np.ndarray
    time: float
    running: Behaviour | None
    running_since: float
    running_done: bool
    preemptible: bool
    in_contact: bool
    new_collision: bool
    collisions: int
    stuck: bool
    door_width: float


@dataclass(frozen=True)
class ArbiterContext:
    """What an arbiter is told about the simulation it will drive (:meth:`Arbiter.setup`)."""

    behaviour_set: str = "primitive"
    control_dt: float = 0.1
    door_width: float = 0.22
    side_deg: float = 30.0  # where the antigens' side sectors begin (AntigenParams.side_deg)


class Arbiter(ABC):
    """Chooses one of the 12 behaviours (:class:`~immunav.framework.nav.behaviours.Behaviour`) at each decision."""

    Config: ClassVar[type] = NoConfig
    description: ClassVar[str] = ""
    version: ClassVar[int] = 0
    #: Options whose value names code to import and run (``"module:attr"``), as an entry point does. They are
    #: taken from a command line or from code only: ``bench --replay`` refuses a stored row that sets one
    #: (docs/security.md).
    code_options: ClassVar[tuple[str, ...]] = ()

    def __init__(self, config: Any = None) -> None:
        self.config = config if config is not None else self.Config()
        if not isinstance(self.config, self.Config):
            raise TypeError(f"{type(self).__name__} takes a {self.Config.__name__}, got {type(config).__name__}")
        # default_rng(0) until reset() hands one over, made lazily: a batch makes an arbiter per job, and a
        # generator costs more to make than the rest of a plain arbiter
        self._rng: np.random.Generator | None = None
        self.context = ArbiterContext()

    @property
    def rng(self) -> np.random.Generator:
        """This episode's generator (from :meth:`reset`); ``default_rng(0)`` before the first reset."""
        rng = getattr(self, "_rng", None)  # absent in an arbiter pickled before the generator was made lazily
        if rng is None:
            rng = self._rng = np.random.default_rng(0)
        return rng

    @rng.setter
    def rng(self, value: np.random.Generator) -> None:
        self._rng = value

    def setup(self, context: ArbiterContext) -> None:
        """Before the first episode, and again whenever the simulation changes (optional hook).

        Framework-owned part: stores ``context``; override (and call ``super().setup``) to check or adapt to it.
        Raise :class:`~.config.ConfigError` if the arbiter cannot drive such a simulation.
        """
        self.context = context

    def reset(self, rng: np.random.Generator) -> None:
        """Start of an episode. Framework-owned part: stores ``rng``; override and call ``super().reset``."""
        self.rng = rng

    @abstractmethod
    def decide(self, obs: Observation) -> int:
        """The behaviour to run now (an int in 0..11 or a :class:`Behaviour`)."""

    def trace(self) -> dict[str, Any]:
        """Internals of the last decision for ``--trace`` (optional)."""
        return {}

    def stats(self) -> dict[str, Any]:
        """JSON-able figures about the decisions since the arbiter was made (optional), kept with a run's result."""
        return {}
