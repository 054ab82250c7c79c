"""The ``idiotypic`` arbiter plugin: antigens in, the antibody of highest concentration out."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from immunav.framework import Arbiter, ArbiterContext, ConfigError, Observation
from immunav.framework.nav.antigens import dominant

from .mappings import ANTIBODY_NAMES, ANTIGEN_NAMES, Mapping, MappingError, default_mapping, naive_mapping
from .network import Dynamics, Network
from .reinforcement import ReinforcementParams, Reinforcer

__all__ = ["IdiotypicArbiter", "IdiotypicConfig"]


@dataclass(frozen=True)
class IdiotypicConfig:
    """Options of the idiotypic arbiter (``--arbiter-opt key=value``).

    - ``mapping``: empty (or ``hand``): the shipped hand-designed mapping of the simulation's behaviour set;
      ``naive``: :func:`~.mappings.naive_mapping` from ``naive_seed`` and ``naive_scale``; anything else: a
      mapping file (JSON, see :mod:`.mappings`; write ``./naive`` for a file of that name).
    - ``idiotope``: False switches the antibody–antibody terms off (antigen stimulation only: the ablation).
    - ``b``, ``k1``, ``k2``, ``time_scale``, ``substeps``, ``c_min``, ``c_total``: eq. 2 and its integration
      (:class:`~.network.Dynamics`).
    - ``learn``: reinforce the paratope mapping on line (paper §2.2; off by default: see docs/idiotypic.md §5);
      ``learning_rate``, ``learning_decay``, ``tie_tol``, ``affinity_limit``:
      :class:`~.reinforcement.ReinforcementParams`.
    - ``measure_influence``: at each decision also integrate without the idiotope terms from the same
      concentrations, to count the decisions in which the antibody–antibody interaction changed the winner.
    """

    mapping: str = ""
    naive_seed: int = 0
    naive_scale: float = 0.1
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
    learning_decay: float = 0.01
    tie_tol: float = 0.005
    affinity_limit: float = 20.0
    measure_influence: bool = True

    def __post_init__(self) -> None:
        self.dynamics()  # validate early
        self.reinforcement()

    def dynamics(self) -> Dynamics:
        return Dynamics(self.b, self.k1, self.k2, self.time_scale, self.substeps, self.c_min, self.c_total)

    def reinforcement(self) -> ReinforcementParams:
        return ReinforcementParams(self.learning_rate, self.learning_decay, self.tie_tol, self.affinity_limit)


class IdiotypicArbiter(Arbiter):
    """Farmer's idiotypic network over the paper's 9 antigens and 12 antibodies (paper §2)."""

    Config = IdiotypicConfig
    description = "The paper's idiotypic immune network: Farmer dynamics over 9 antigens and 12 antibodies."
    version = 0

    def __init__(self, config: IdiotypicConfig | None = None, mapping: Mapping | None = None) -> None:
        super().__init__(config)
        cfg = self.config
        self._hand = mapping is None and cfg.mapping in ("", "hand")  # follows the simulation's behaviour set
        try:
            if mapping is None:
                if self._hand:
                    mapping = default_mapping(self.context.behaviour_set)
                elif cfg.mapping == "naive":
                    mapping = naive_mapping(cfg.naive_seed, cfg.naive_scale)
                else:
                    mapping = Mapping.load(cfg.mapping)
        except MappingError as exc:
            raise ConfigError(str(exc)) from None
        self._use(mapping)
        self._counts = {
            "decisions": 0,
            "changed": 0,
            "effective": 0,
            "changed_effective": 0,
            "stuck": 0,
            "changed_stuck": 0,
        }
        self._last: tuple | None = None  # (winner, idiotope changed it, y, c) of the last decision

    def _use(self, mapping: Mapping) -> None:
        cfg = self.config
        self.mapping = mapping.copy()
        self.network = Network(self.mapping.paratope, self.mapping.idiotope, cfg.dynamics())
        self.mapping.paratope = self.network.paratope  # learning updates the network's matrix, seen here too
        try:
            self.reinforcer = Reinforcer(self.network.paratope, cfg.reinforcement()) if cfg.learn else None
        except ValueError as exc:
            raise ConfigError(str(exc)) from None

    def setup(self, context: ArbiterContext) -> None:
        """Take the hand-designed mapping of the simulation's behaviour set, or check that the given one fits."""
        super().setup(context)
        want = context.behaviour_set
        if self._hand:
            if self.mapping.behaviours != want:
                self._use(default_mapping(want))
        else:
            try:
                self.mapping.require_set(want, self.config.mapping)
            except MappingError as exc:
                raise ConfigError(str(exc)) from None
        if self.reinforcer is not None:
            self.reinforcer.side_deg = context.side_deg

    def reset(self, rng: np.random.Generator) -> None:
        super().reset(rng)
        self.network.reset()
        if self.reinforcer is not None:
            self.reinforcer.reset()
        self._last = None

    def decide(self, obs: Observation) -> int:
        cfg, net = self.config, self.network
        if self.reinforcer is not None:
            self.reinforcer.update(obs, dominant(obs.antigens))
        y = obs.antigens.astype(float)
        changed = False
        if cfg.measure_influence and cfg.idiotope:
            net.c, alone = net.advance_pair(net.c, y)
            winner = int(net.c.argmax())
            changed = alone != winner
            s = self._counts
            s["decisions"] += 1
            s["changed"] += changed
            # A choice takes effect only if the running behaviour can be replaced (or is the one chosen).
            if obs.preemptible or obs.running is None:
                s["effective"] += 1
                s["changed_effective"] += changed
            if obs.stuck:
                s["stuck"] += 1
                s["changed_stuck"] += changed
        else:
            net.c = net.advance(net.c, y, idiotope=cfg.idiotope)
            winner = int(net.c.argmax())
        self._last = (winner, changed, y, net.c)
        return winner

    def trace(self) -> dict[str, Any]:
        """The antigens' concentrations, every antibody's concentration and the winner of the last decision."""
        if self._last is None:
            return {}
        winner, changed, y, c = self._last
        out: dict[str, Any] = {
            "winner": ANTIBODY_NAMES[winner],
            "dominant": ANTIGEN_NAMES[dominant(y)],
            "idiotope_changed_winner": changed,
        }
        out.update({f"y_{n}": float(v) for n, v in zip(ANTIGEN_NAMES, y)})
        out.update({f"c_{n}": round(float(v), 6) for n, v in zip(ANTIBODY_NAMES, c)})
        return out

    # ------------------------------------------------------------------ introspection
    @property
    def influence(self) -> dict[str, float]:
        """Share of decisions where the idiotope terms changed the winner: of all, of those whose choice took
        effect, and of those taken while stuck."""
        s = self._counts
        share = lambda k, n: s[k] / s[n] if s[n] else 0.0  # noqa: E731
        return {
            "decisions": s["decisions"],
            "changed_share": share("changed", "decisions"),
            "effective_decisions": s["effective"],
            "changed_effective_share": share("changed_effective", "effective"),
            "stuck_decisions": s["stuck"],
            "changed_stuck_share": share("changed_stuck", "stuck"),
        }

    def stats(self) -> dict[str, Any]:
        """The idiotope's influence (:attr:`influence`) and, when learning, the reinforcement's counts and drift."""
        out: dict[str, Any] = dict(self.influence)
        if self.reinforcer is not None:
            r = self.reinforcer
            out.update(r.counts)
            out["max_drift"] = r.drift
            out["at_limit"] = int(np.sum(np.abs(self.network.paratope) >= r.params.limit - 1e-12))
            out["saturated"] = r.saturated()
        return out

    def save_mapping(self, path: str | Path) -> None:
        """Write the current (possibly learned) mapping in the file format of :mod:`.mappings`."""
        self.mapping.save(path)

    def interaction_graph(self):
        """The network as a signed, weighted :class:`networkx.DiGraph` (see :mod:`immunav.framework.analysis.graph`)."""
        from immunav.framework.analysis.graph import build_graph

        idio = self.mapping.idiotope if self.config.idiotope else np.zeros_like(self.mapping.idiotope)
        return build_graph(self.mapping.paratope, idio, ANTIBODY_NAMES, ANTIGEN_NAMES, k1=self.config.k1)
