"""``random``: the paper's baseline (SPEC §5), a uniformly random behaviour at each decision."""

from __future__ import annotations

from dataclasses import dataclass

from immunav.framework import N_BEHAVIOURS, Arbiter, Observation

__all__ = ["RandomArbiter", "RandomConfig"]


@dataclass(frozen=True)
class RandomConfig:
    """``hold_s``: how long a random choice is kept before the next draw (0: a new draw every decision).

    The paper does not say; 1 s (our default) is the duration of a forward behaviour, so a random robot does
    complete the moves it picks. With 0 it re-draws every 0.1 s and its forward moves last one step each.
    """

    hold_s: float = 1.0

    def __post_init__(self) -> None:
        if self.hold_s < 0:
            raise ValueError(f"hold_s must be >= 0, got {self.hold_s}")


class RandomArbiter(Arbiter):
    """A uniformly random behaviour out of all 12, re-drawn every ``hold_s`` seconds."""

    Config = RandomConfig
    description = "The paper's baseline: a uniformly random behaviour at each decision."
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
