"""``random`` and ``random-stimulated``: the paper's baseline and the one that separates antigens from network.

- ``random`` (paper §3): a uniformly random behaviour out of all 12, re-drawn every ``hold_s`` seconds.
- ``random-stimulated``: uniformly random among the behaviours that the present antigens *stimulate* (net
  paratope stimulation ``Σ_p m_ip y_p > 0`` under the idiotypic arbiter's hand-designed mapping for the
  simulation's behaviour set), re-drawn every ``hold_s`` seconds and whenever the set of stimulated behaviours
  changes; uniform over all 12 when none is stimulated. The same behaviours and antigens as the network, no
  concentrations and no antibody–antibody terms: a comparison with it tells what the network's dynamics add to
  "what the antigens say".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from immunav.framework import N_BEHAVIOURS, Arbiter, ArbiterContext, ConfigError, Observation

__all__ = ["RandomArbiter", "RandomConfig", "RandomStimulatedArbiter", "RandomStimulatedConfig"]


@dataclass(frozen=True)
class RandomConfig:
    """``hold_s``: how long a random choice is kept before the next draw (0: a new draw every decision).

    The paper does not say; 1 s (our default) is the duration of a forward behaviour, so a random robot does
    complete the moves it picks. With 0 it re-draws every 0.1 s and its forward moves last one step each.
    """

    hold_s: float = 1.0

    def __post_init__(self) -> None:
        if not self.hold_s >= 0:
            raise ValueError(f"hold_s must be >= 0, got {self.hold_s}")


class RandomArbiter(Arbiter):
    """A uniformly random behaviour out of all 12, re-drawn every ``hold_s`` seconds."""

    Config = RandomConfig
    description = "The paper's baseline: a uniformly random behaviour, re-drawn every hold_s (1 s)."
    version = 0

    def reset(self, rng) -> None:
        super().reset(rng)
        self._choice = 0
        self._until = -1.0

    def decide(self, obs: Observation) -> int:
        if obs.time >= self._until - 1e-9:
            self._choice = int(self.rng.integers(N_BEHAVIOURS))
            self._until = obs.time + self.config.hold_s
        return self._choice


@dataclass(frozen=True)
class RandomStimulatedConfig(RandomConfig):
    """``hold_s`` as for ``random``; ``mapping``: a mapping file whose paratope says which antigen stimulates
    which behaviour (empty: the idiotypic arbiter's hand-designed one for the simulation's behaviour set)."""

    mapping: str = ""


class RandomStimulatedArbiter(Arbiter):
    """Uniformly random among the behaviours the present antigens stimulate (module docstring)."""

    Config = RandomStimulatedConfig
    description = "Uniformly random among the behaviours the present antigens stimulate (no network dynamics)."
    version = 0

    def __init__(self, config: RandomStimulatedConfig | None = None) -> None:
        from immunav.agents.idiotypic.mappings import Mapping, MappingError, default_mapping

        super().__init__(config)
        self._default = default_mapping
        try:
            self._given = Mapping.load(self.config.mapping) if self.config.mapping else None
        except MappingError as exc:
            raise ConfigError(str(exc)) from None
        self._paratope = (self._given or default_mapping(self.context.behaviour_set)).paratope

    def setup(self, context: ArbiterContext) -> None:
        """The hand-designed paratope of the simulation's behaviour set, or check that the given one fits."""
        from immunav.agents.idiotypic.mappings import MappingError

        super().setup(context)
        if self._given is None:
            self._paratope = self._default(context.behaviour_set).paratope
            return
        try:
            self._given.require_set(context.behaviour_set, self.config.mapping)
        except MappingError as exc:
            raise ConfigError(str(exc)) from None

    def reset(self, rng) -> None:
        super().reset(rng)
        self._choice = 0
        self._until = -1.0
        self._stimulated: tuple[int, ...] = ()

    def decide(self, obs: Observation) -> int:
        s = self._paratope @ obs.antigens.astype(float)
        stimulated = tuple(int(i) for i in np.flatnonzero(s > 0))
        if obs.time >= self._until - 1e-9 or stimulated != self._stimulated:
            pool = stimulated or tuple(range(N_BEHAVIOURS))
            self._choice = int(pool[int(self.rng.integers(len(pool)))])
            self._until = obs.time + self.config.hold_s
            self._stimulated = stimulated
        return self._choice

    def trace(self) -> dict:
        return {"stimulated": list(self._stimulated)}
