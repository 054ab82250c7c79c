"""The ``idiotypic`` arbiter plugin: antigens in, the antibody of highest concentration out."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from immunav.framework import Arbiter, ConfigError, Observation
from immunav.framework.antigens import dominant

from .mappings import ANTIBODY_NAMES, ANTIGEN_NAMES, Mapping, MappingError, default_mapping
from .network import Dynamics, Network
from .reinforcement import ReinforcementParams, Reinforcer

__all__ = ["IdiotypicArbiter", "IdiotypicConfig"]


@dataclass(frozen=True)
class IdiotypicConfig:
    """Options of the idiotypic arbiter (``--arbiter-opt key=value``).

    - ``mapping``: a mapping file (JSON, see :mod:`.mappings`); empty: the shipped default.
    - ``idiotope``: False switches the antibody–antibody terms off (antigen stimulation only: the ablation).
    - ``b``, ``k1``, ``k2``, ``time_scale``, ``substeps``, ``c_min``, ``c_total``: eq. 2 and its integration
      (:class:`~.network.Dynamics`).
    - ``learn``: reinforce the paratope mapping on line (paper §2.2; off by default: see docs/idiotypic.md);
      ``learning_rate``, ``reinforce_delay_s``, ``affinity_limit``: :class:`~.reinforcement.ReinforcementParams`.
    - ``measure_influence``: at each decision also integrate without the idiotope terms from the same
      concentrations, to count the decisions in which the antibody–antibody interaction changed the winner.
    """

    mapping: str = ""
    idiotope: bool = True
    b: float = 1.0
    k1: float = 1.0
    k2: float = 0.1
    time_scale: float = 3.0
    substeps: int = 6
    c_min: float = 0.01
    c_total: float = 1.0
    learn: bool = False
    learning_rate: float = 0.02
    reinforce_delay_s: float = 0.5
    affinity_limit: float = 10.0
    measure_influence: bool = True

    def __post_init__(self) -> None:
        self.dynamics()  # validate early
        self.reinforcement()

    def dynamics(self) -> Dynamics:
        return Dynamics(self.b, self.k1, self.k2, self.time_scale, self.substeps, self.c_min, self.c_total)

    def reinforcement(self) -> ReinforcementParams:
        return ReinforcementParams(self.learning_rate, self.reinforce_delay_s, self.affinity_limit)


class IdiotypicArbiter(Arbiter):
    """Farmer's idiotypic network over the paper's 9 antigens and 12 antibodies (SPEC §2)."""

    Config = IdiotypicConfig
    description = "The paper's idiotypic immune network: Farmer dynamics over 9 antigens and 12 antibodies."
    version = 0

    def __init__(self, config: IdiotypicConfig | None = None, mapping: Mapping | None = None) -> None:
        super().__init__(config)
        cfg = self.config
        if mapping is None:
            try:
                mapping = Mapping.load(cfg.mapping) if cfg.mapping else default_mapping()
            except MappingError as exc:
                raise ConfigError(str(exc)) from None
        self.mapping = mapping.copy()
        self.network = Network(self.mapping.paratope, self.mapping.idiotope, cfg.dynamics())
        self.mapping.paratope = self.network.paratope  # learning updates the network's matrix, seen here too
        self.reinforcer = Reinforcer(self.network.paratope, cfg.reinforcement()) if cfg.learn else None
        self.stats = {"decisions": 0, "changed": 0, "effective": 0, "changed_effective": 0}
        self._last: dict[str, Any] = {}

    def reset(self, rng: np.random.Generator) -> None:
        super().reset(rng)
        self.network.reset()
        if self.reinforcer is not None:
            self.reinforcer.reset()
        self._last = {}

    def decide(self, obs: Observation) -> int:
        cfg, net = self.config, self.network
        y = obs.antigens.astype(float)
        before = net.c
        net.c = net.advance(before, y, idiotope=cfg.idiotope)
        winner = int(np.argmax(net.c))
        changed = False
        if cfg.measure_influence and cfg.idiotope:
            alone = int(np.argmax(net.advance(before, y, idiotope=False)))
            changed = alone != winner
            s = self.stats
            s["decisions"] += 1
            s["changed"] += changed
            # A choice takes effect only if the running behaviour can be replaced (or is the one chosen).
            if obs.preemptible or obs.running is None:
                s["effective"] += 1
                s["changed_effective"] += changed
        dom = dominant(obs.antigens)
        if self.reinforcer is not None:
            self.reinforcer.update(obs, dom, winner)
        self._last = {"winner": winner, "dominant": dom, "changed": changed, "y": y, "c": net.c}
        return winner

    def trace(self) -> dict[str, Any]:
        """The antigens' concentrations, every antibody's concentration and the winner of the last decision."""
        if not self._last:
            return {}
        d = self._last
        out: dict[str, Any] = {"winner": ANTIBODY_NAMES[d["winner"]], "dominant": ANTIGEN_NAMES[d["dominant"]],
                               "idiotope_changed_winner": d["changed"]}
        out.update({f"y_{n}": float(v) for n, v in zip(ANTIGEN_NAMES, d["y"])})
        out.update({f"c_{n}": round(float(v), 6) for n, v in zip(ANTIBODY_NAMES, d["c"])})
        return out

    # ------------------------------------------------------------------ introspection
    @property
    def influence(self) -> dict[str, float]:
        """Share of decisions (all, and those whose choice took effect) where idiotope terms changed the winner."""
        s = self.stats
        return {"decisions": s["decisions"],
                "changed_share": s["changed"] / s["decisions"] if s["decisions"] else 0.0,
                "changed_effective_share": s["changed_effective"] / s["effective"] if s["effective"] else 0.0}

    def save_mapping(self, path: str | Path) -> None:
        """Write the current (possibly learned) mapping in the file format of :mod:`.mappings`."""
        self.mapping.save(path)

    def interaction_graph(self):
        """The network as a signed, weighted :class:`networkx.DiGraph` (see :mod:`immunav.framework.graph`)."""
        from immunav.framework.graph import build_graph

        idio = self.mapping.idiotope if self.config.idiotope else np.zeros_like(self.mapping.idiotope)
        return build_graph(self.mapping.paratope, idio, ANTIBODY_NAMES, ANTIGEN_NAMES, k1=self.config.k1)


