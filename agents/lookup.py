"""``lookup``: the idiotypic arbiter's mapping read as a table, with no dynamics (the network's control).

At every decision the winner is the argmax of the paratope stimulation by the present antigens,
``s_i = Σ_p m_ip y_p`` (ties: the lowest index, as ``numpy.argmax``), under the same mapping as the idiotypic
network (the same ``mapping`` option and files, :mod:`immunav.agents.idiotypic.mappings`), with no equation 2,
no concentrations carried between decisions and no idiotope. The pre-emption rules are the runner's, the same
for every arbiter. What the network does beyond this table is what its dynamics add.

It reads the same extra signals as the network, so that a comparison isolates the dynamics from the signal:

- ``stall``: the progress signal (:class:`~immunav.framework.nav.stall.StallMonitor`); while the robot is
  stalled the running behaviour's stimulation is lowered by ``stall_penalty``, exactly the amount the network
  takes off that antibody's growth rate (``docs/idiotypic.md`` §3.2).
- ``whitbrook``: Whitbrook, Aickelin & Garibaldi's stall control (2007): while stalled, take the second-ranked
  behaviour instead of the first with probability ``whitbrook_p`` (0.5), drawn from the arbiter's seeded
  generator at each decision taken while stalled. Off by default.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from immunav.framework import Arbiter, ArbiterContext, ConfigError, Observation
from immunav.framework.nav.stall import StallMonitor, StallParams

__all__ = ["LookupArbiter", "LookupConfig"]


@dataclass(frozen=True)
class LookupConfig:
    """Options of ``lookup`` (``--arbiter-opt key=value``).

    - ``mapping``: as the idiotypic arbiter's (empty or ``hand``: the shipped mapping of the simulation's
      behaviour set; ``naive``: :func:`~immunav.agents.idiotypic.mappings.naive_mapping` from ``naive_seed``
      and ``naive_scale``; anything else: a mapping file).
    - ``stall``, ``stall_penalty``, ``stall_window_s``, ``stall_move_m``: the progress signal (module docstring).
    - ``whitbrook``, ``whitbrook_p``: the second-ranked behaviour with probability ``whitbrook_p`` while stalled.
    """

    mapping: str = ""
    naive_seed: int = 0
    naive_scale: float = 0.1
    stall: bool = False
    stall_penalty: float = 3.0
    stall_window_s: float = 5.0
    stall_move_m: float = 0.05
    whitbrook: bool = False
    whitbrook_p: float = 0.5

    def __post_init__(self) -> None:
        StallParams(self.stall_window_s, self.stall_move_m)
        if not (isinstance(self.stall_penalty, (int, float)) and 0 <= self.stall_penalty <= 100):
            raise ValueError(f"stall_penalty must be a number in [0, 100], got {self.stall_penalty!r}")
        p = self.whitbrook_p
        if not (isinstance(p, (int, float)) and math.isfinite(p) and 0 <= p <= 1):
            raise ValueError(f"whitbrook_p is a probability, must be in [0, 1], got {p!r}")


class LookupArbiter(Arbiter):
    """The argmax of the paratope stimulation at each decision (module docstring)."""

    Config = LookupConfig
    description = "The idiotypic mapping as a table: argmax of the antigens' paratope stimulation, no dynamics."
    version = 0

    def __init__(self, config: LookupConfig | None = None) -> None:
        from immunav.agents.idiotypic.mappings import Mapping, MappingError, naive_mapping

        super().__init__(config)
        cfg = self.config
        self._hand = cfg.mapping in ("", "hand")
        try:
            if self._hand:
                self._given = None
            elif cfg.mapping == "naive":
                self._given = naive_mapping(cfg.naive_seed, cfg.naive_scale)
            else:
                self._given = Mapping.load(cfg.mapping)
        except MappingError as exc:
            raise ConfigError(str(exc)) from None
        self._paratope = self._paratope_for("primitive")
        self._stall = (
            StallMonitor(StallParams(cfg.stall_window_s, cfg.stall_move_m)) if cfg.stall or cfg.whitbrook else None
        )
        self._counts = {"decisions": 0, "stalled": 0, "second": 0}
        self._last: dict[str, Any] = {}

    def _paratope_for(self, behaviour_set: str) -> np.ndarray:
        from immunav.agents.idiotypic.mappings import MappingError, default_mapping

        if self._given is None:
            return default_mapping(behaviour_set).paratope
        try:
            self._given.require_set(behaviour_set, self.config.mapping)
        except MappingError as exc:
            raise ConfigError(str(exc)) from None
        return self._given.paratope.copy()

    def setup(self, context: ArbiterContext) -> None:
        """Take the mapping of the simulation's behaviour set, or check that the given one fits."""
        super().setup(context)
        self._paratope = self._paratope_for(context.behaviour_set)

    def reset(self, rng: np.random.Generator) -> None:
        super().reset(rng)
        if self._stall is not None:
            self._stall.reset()
        self._last = {}

    def stimulation(self, antigens: np.ndarray) -> np.ndarray:
        """``Σ_p m_ip y_p`` for every behaviour i: what the table ranks."""
        return self._paratope @ np.asarray(antigens, dtype=float)

    def decide(self, obs: Observation) -> int:
        cfg = self.config
        s = self.stimulation(obs.antigens)
        self._counts["decisions"] += 1
        stalled = self._stall is not None and self._stall.update(obs.time, obs.odom[0], obs.odom[1])
        second = False
        if stalled:
            self._counts["stalled"] += 1
            if cfg.stall and obs.running is not None:
                s[int(obs.running)] -= cfg.stall_penalty
            if cfg.whitbrook and float(self.rng.random()) < cfg.whitbrook_p:
                second = True
                self._counts["second"] += 1
        if second:
            order = np.argsort(-s, kind="stable")
            winner = int(order[1])
        else:
            winner = int(np.argmax(s))
        self._last = {"stalled": stalled, "second_ranked": second}
        return winner

    def trace(self) -> dict[str, Any]:
        return dict(self._last)

    def stats(self) -> dict[str, Any]:
        """Decisions, those taken while stalled, and those that took the second-ranked behaviour."""
        return dict(self._counts)
