"""The configuration of a run: :class:`SimConfig` (everything about a run that is not the scenario or the
arbiter) and its own groups, :class:`Protocol` and :class:`DoorParams`; the flat names of before
(:data:`FLAT_NAMES`). Re-exported by :mod:`.simulation`, where they are documented to live."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace
from typing import Any

from ..nav.antigens import AntigenParams
from ..nav.behaviours import BEHAVIOUR_SETS, BehaviourParams, BehaviourSet
from ..nav.door import DOOR_BIAS_K, DOOR_TOL
from ..sim.world import WorldConfig
from ..validation import MAX_CYCLES, MAX_SIM_S, option

__all__ = ["SimConfig", "Protocol", "DoorParams", "FLAT_NAMES"]


@dataclass(frozen=True)
class Protocol:
    """The protocol of a *run* (:func:`~.episode.run_cycles`).

    - ``time_limit``: one cycle's limit in simulated seconds (None: the scenario's, 1000 s for the paper's).
    - ``cycles``, ``budget_s``: up to ``cycles`` cycles, or as many as fit in ``budget_s`` simulated seconds
      (counted in whole control periods), whichever ends first; with neither set, one cycle (a single pass).
      :attr:`SimConfig.max_cycles` resolves the two.
    """

    time_limit: float | None = option(
        None,
        "time-limit",
        f"one cycle's time limit, simulated seconds, > 0 and <= {MAX_SIM_S:g} (default: the scenario's; there is "
        "no unlimited)",
        minimum=0.0,
        maximum=MAX_SIM_S,
        strict=True,
        metavar="S",
    )
    cycles: int | None = option(
        None,
        "cycles",
        f"a run of K cycles (1 .. {MAX_CYCLES}), each from a fresh start pose, learning carried across "
        "(default: 1, or as many as --budget-s allows)",
        kind="int",
        minimum=1,
        maximum=MAX_CYCLES,
        metavar="K",
    )
    budget_s: float | None = option(
        None,
        "budget-s",
        f"end the run after T simulated seconds in all (the paper's fixed time; at most {MAX_SIM_S:g})",
        minimum=0.0,
        maximum=MAX_SIM_S,
        strict=True,
        metavar="T",
    )

    def __post_init__(self) -> None:
        if self.time_limit is not None and not 0 < self.time_limit < math.inf:
            raise ValueError(f"time_limit must be a finite number > 0 s, got {self.time_limit}")
        if self.cycles is not None and (
            isinstance(self.cycles, bool) or not isinstance(self.cycles, int) or self.cycles < 1
        ):
            raise ValueError(f"cycles must be a whole number >= 1, got {self.cycles!r}")
        if self.budget_s is not None and not 0 < self.budget_s < math.inf:
            raise ValueError(f"budget_s must be a finite number > 0 of simulated seconds, got {self.budget_s!r}")


@dataclass(frozen=True)
class DoorParams:
    """The door detector's acceptance band ``tol`` and its bias term ``bias_k``, and how many sightings the
    tracker wants before it believes a door (``confirm``) (:mod:`.door`)."""

    tol: float = DOOR_TOL
    bias_k: float = DOOR_BIAS_K
    confirm: int = 3

    def __post_init__(self) -> None:
        if not self.tol > 0 or self.bias_k < 0 or self.confirm < 1:
            raise ValueError(
                f"need door tol > 0, bias_k >= 0 and confirm >= 1, got {self.tol}, {self.bias_k}, {self.confirm}"
            )


#: The flat names SimConfig had before its groups (deprecated: ``SimConfig(time_limit=...)``,
#: ``config.time_limit``), and where each now is.
FLAT_NAMES = {
    "time_limit": ("protocol", "time_limit"),
    "cycles": ("protocol", "cycles"),
    "budget_s": ("protocol", "budget_s"),
    "door_tol": ("door", "tol"),
    "door_bias_k": ("door", "bias_k"),
    "door_confirm": ("door", "confirm"),
}
_WARNED: set[str] = set()


def _deprecated(name: str) -> None:
    if name not in _WARNED:
        _WARNED.add(name)
        group, attr = FLAT_NAMES[name]
        warnings.warn(
            f"SimConfig's {name} is deprecated: use SimConfig.{group}.{attr} ({group}=... when building one)",
            DeprecationWarning,
            stacklevel=3,
        )


@dataclass(frozen=True, init=False)
class SimConfig:
    """Everything about a run that is not the scenario or the arbiter, in groups: ``world``
    (:class:`~.world.WorldConfig`), ``behaviours`` (:class:`~.behaviours.BehaviourParams`), ``antigens``
    (:class:`~.antigens.AntigenParams`), ``protocol`` (:class:`Protocol`), ``door`` (:class:`DoorParams`), and
    ``behaviour_set``: ``"primitive"`` (default) or ``"assisted"`` (:mod:`.behaviours`).

    The flat names of before (``time_limit``, ``cycles``, ``budget_s``, ``door_tol``, ``door_bias_k``,
    ``door_confirm``, :data:`FLAT_NAMES`) still work as keywords and attributes, with a
    ``DeprecationWarning`` (once per name). :func:`~.sim_options.sim_config` builds one from the flat option
    keywords of the command line.
    """

    world: WorldConfig = field(default_factory=WorldConfig)
    behaviours: BehaviourParams = field(default_factory=BehaviourParams)
    antigens: AntigenParams = field(default_factory=AntigenParams)
    behaviour_set: BehaviourSet = option(
        "primitive",
        "behaviours",
        "behaviour set: primitive (reach target steers by eq. 7, search turns on the spot) or assisted (the two "
        "are planners)",
        kind="choice",
        choices=tuple(BEHAVIOUR_SETS),
        metavar="SET",
        noun="behaviour set",
    )
    protocol: Protocol = field(default_factory=Protocol)
    door: DoorParams = field(default_factory=DoorParams)

    def __init__(
        self,
        world: WorldConfig | None = None,
        behaviours: BehaviourParams | None = None,
        antigens: AntigenParams | None = None,
        behaviour_set: BehaviourSet = "primitive",
        protocol: Protocol | None = None,
        door: DoorParams | None = None,
        **flat: Any,
    ) -> None:
        unknown = sorted(set(flat) - set(FLAT_NAMES))
        if unknown:
            raise TypeError(f"SimConfig got unexpected keyword argument(s) {', '.join(unknown)}")
        groups: dict[str, Any] = {"protocol": protocol or Protocol(), "door": door or DoorParams()}
        for name, value in flat.items():
            _deprecated(name)
            group, attr = FLAT_NAMES[name]
            groups[group] = replace(groups[group], **{attr: value})
        set_ = object.__setattr__
        set_(self, "world", world or WorldConfig())
        set_(self, "behaviours", behaviours or BehaviourParams())
        set_(self, "antigens", antigens or AntigenParams())
        set_(self, "behaviour_set", behaviour_set)
        set_(self, "protocol", groups["protocol"])
        set_(self, "door", groups["door"])
        self.__post_init__()

    def __post_init__(self) -> None:
        if self.behaviour_set not in BEHAVIOUR_SETS:
            raise ValueError(f"unknown behaviour set {self.behaviour_set!r}; valid: {', '.join(BEHAVIOUR_SETS)}")
        dt, p = self.world.control_dt, self.protocol
        if p.budget_s is not None and p.budget_s < dt:  # not one decision would fit
            raise ValueError(f"budget_s must be at least one control period ({dt:g} s), got {p.budget_s!r}")
        if p.time_limit is not None and p.time_limit < dt:
            raise ValueError(f"time_limit must be at least one control period ({dt:g} s), got {p.time_limit!r}")

    @property
    def max_cycles(self) -> int | None:
        """The most cycles a run may have: ``cycles``; if unset, 1 without a budget and no limit with one."""
        if self.protocol.cycles is not None:
            return self.protocol.cycles
        return None if self.protocol.budget_s is not None else 1

    # The flat names of before: deprecated, each warns once.
    @property
    def time_limit(self) -> float | None:
        _deprecated("time_limit")
        return self.protocol.time_limit

    @property
    def cycles(self) -> int | None:
        _deprecated("cycles")
        return self.protocol.cycles

    @property
    def budget_s(self) -> float | None:
        _deprecated("budget_s")
        return self.protocol.budget_s

    @property
    def door_tol(self) -> float:
        _deprecated("door_tol")
        return self.door.tol

    @property
    def door_bias_k(self) -> float:
        _deprecated("door_bias_k")
        return self.door.bias_k

    @property
    def door_confirm(self) -> int:
        _deprecated("door_confirm")
        return self.door.confirm
