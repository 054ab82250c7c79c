"""The ``idiotypic`` arbiter plugin: antigens in, the antibody of highest concentration out."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from immunav.framework import Arbiter, ArbiterContext, ConfigError, Observation
from immunav.framework.nav.antigens import dominant
from immunav.framework.nav.stall import StallMonitor, StallParams

from .mappings import ANTIBODY_NAMES, ANTIGEN_NAMES, Mapping, MappingError, default_mapping, naive_mapping
from .network import Dynamics, Network
from .reinforcement import ReinforcementParams, Reinforcer

__all__ = ["IdiotypicArbiter", "IdiotypicConfig", "IdiotypicArbiterV0", "IdiotypicV0Config"]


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
      :class:`~.reinforcement.ReinforcementParams`. Ours, each off by default (docs/idiotypic.md §5.1):
      ``credit_interval_s`` (> 0: a behaviour still running after this many seconds is credited by rule 1 as if
      it had ended, and measured afresh) and ``stuck_tie_penalty`` (a behaviour that starts and ends "stopped" is
      penalised instead of earning nothing) and ``progress_credit`` (with ``stall``: an improvement of the
      dominant antigen's measure judged while the stall signal holds is a penalty, not a reward).
    - ``measure_influence``: at each decision also integrate without the idiotope terms from the same
      concentrations, to count the decisions in which the antibody–antibody interaction changed the winner.
    - ``memory``: False resets the concentrations before every decision (no state carried from one decision
      to the next: the ablation of eq. 2's memory; ours, docs/idiotypic.md §3.1).
    - ``stall``: read the progress signal (:class:`~immunav.framework.nav.stall.StallMonitor`: net odometry
      displacement under ``stall_move_m`` in ``stall_window_s``); while it holds, the running antibody's growth
      rate is lowered by ``b * stall_penalty`` (ours, docs/idiotypic.md §3.2). False: eq. 2 as before, bit for bit.
    - ``stall_memory_s``: with ``stall``, an antibody suppressed for a stall stays suppressed after it stops
      running or the stall ends, the suppression fading with this time constant (s), so that the network does
      not go straight back to a behaviour that just failed (ours, §3.2). 0: the suppression ends with the stall.
    """

    mapping: str = ""
    naive_seed: int = 0
    naive_scale: float = 0.1
    idiotope: bool = True
    b: float = 1.0
    k1: float = 1.0
    k2: float = 0.1
    time_scale: float = 0.5
    substeps: int = 6
    c_min: float = 0.01
    c_total: float = 1.0
    learn: bool = False
    learning_rate: float = 0.02
    learning_decay: float = 0.01
    tie_tol: float = 0.005
    affinity_limit: float = 20.0
    credit_interval_s: float = 0.0
    stuck_tie_penalty: bool = False
    progress_credit: bool = False
    measure_influence: bool = True
    memory: bool = True
    stall: bool = True
    stall_penalty: float = 3.0
    stall_window_s: float = 5.0
    stall_move_m: float = 0.05
    stall_memory_s: float = 0.0

    def __post_init__(self) -> None:
        self.dynamics()  # validate early
        self.reinforcement()
        self.stall_params()
        if self.progress_credit and not self.stall:
            raise ValueError("progress_credit reads the stall signal: it needs stall=true")
        if not (isinstance(self.stall_penalty, (int, float)) and 0 <= self.stall_penalty <= 100):
            raise ValueError(f"stall_penalty must be a number in [0, 100], got {self.stall_penalty!r}")
        m = self.stall_memory_s
        if not (isinstance(m, (int, float)) and 0 <= m <= 600):
            raise ValueError(f"stall_memory_s must be a number of seconds in [0, 600], got {m!r}")

    def stall_params(self) -> StallParams:
        return StallParams(self.stall_window_s, self.stall_move_m)

    def dynamics(self) -> Dynamics:
        return Dynamics(self.b, self.k1, self.k2, self.time_scale, self.substeps, self.c_min, self.c_total)

    def reinforcement(self) -> ReinforcementParams:
        return ReinforcementParams(
            self.learning_rate,
            self.learning_decay,
            self.tie_tol,
            self.affinity_limit,
            self.credit_interval_s,
            self.stuck_tie_penalty,
            self.progress_credit,
        )


class IdiotypicArbiter(Arbiter):
    """Farmer's idiotypic network over the paper's 9 antigens and 12 antibodies (paper §2)."""

    Config = IdiotypicConfig
    description = "The paper's idiotypic immune network: Farmer dynamics over 9 antigens and 12 antibodies."
    version = 1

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
            "decided": 0,  # decisions counted against the argmax (with or without the idiotope)
            "differs_argmax": 0,
            "stalled": 0,
            "differs_argmax_stalled": 0,
        }
        self._stall = StallMonitor(cfg.stall_params()) if cfg.stall else None
        self._bias = np.zeros(len(ANTIBODY_NAMES))
        self._fatigue = np.zeros(len(ANTIBODY_NAMES))  # 1: suppressed in full for a stall; fades (stall_memory_s)
        self._fatigue_t = 0.0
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
        if self._stall is not None:
            self._stall.reset()
        self._fatigue[:] = 0.0
        self._fatigue_t = 0.0
        self._last = None

    def decide(self, obs: Observation) -> int:
        cfg, net = self.config, self.network
        bias = self._stall_bias(obs)  # first: the reinforcer may read the stall signal (it changes no affinity)
        stalled = self._stall is not None and self._stall.stalled
        if self.reinforcer is not None:
            self.reinforcer.update(obs, dominant(obs.antigens), stalled)
        if not cfg.memory:
            net.reset()
        s = self._counts
        if cfg.measure_influence and cfg.idiotope:
            # one compiled call: the winner, the winner without the idiotope terms and the lookup table's
            winner, alone, plain = net.decision(obs.antigens, bias)
            changed = alone != winner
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
            changed = False
            net.c = net.advance(net.c, obs.antigens, idiotope=cfg.idiotope, bias=bias)
            winner = int(net.c.argmax())
            if cfg.measure_influence:
                plain = int(np.argmax(net.paratope @ obs.antigens.astype(float)))
        if cfg.measure_influence:
            s["decided"] += 1
            differs = winner != plain  # against the plain lookup table
            s["differs_argmax"] += differs
            if stalled:
                s["stalled"] += 1
                s["differs_argmax_stalled"] += differs
        self._last = (winner, changed, obs.antigens, net.c)
        return winner

    def _stall_bias(self, obs: Observation) -> np.ndarray | None:
        """The stall suppression of the running antibody (None when off, or when nothing is suppressed)."""
        if self._stall is None:
            return None
        cfg = self.config
        stalled = self._stall.update(obs.time, obs.odom[0], obs.odom[1]) and obs.running is not None
        if cfg.stall_memory_s <= 0:
            if not stalled:
                return None
            bias = self._bias
            bias[:] = 0.0
            bias[int(obs.running)] = -cfg.b * cfg.stall_penalty
            return bias
        f = self._fatigue
        f *= math.exp(-max(0.0, obs.time - self._fatigue_t) / cfg.stall_memory_s)
        self._fatigue_t = obs.time
        if stalled:
            f[int(obs.running)] = 1.0
        if not f.any():
            return None
        f[f < 1e-3] = 0.0
        return -cfg.b * cfg.stall_penalty * f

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
        out.update({f"y_{n}": float(v) for n, v in zip(ANTIGEN_NAMES, y)})  # the antigens' flags: 1.0 or 0.0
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
            "decided": s["decided"],
            "differs_argmax_share": share("differs_argmax", "decided"),
            "stalled_decisions": s["stalled"],
            "differs_argmax_stalled_share": share("differs_argmax_stalled", "stalled"),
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


@dataclass(frozen=True)
class IdiotypicV0Config(IdiotypicConfig):
    """``idiotypic-v0``'s defaults: the network as it was before the stall signal (``time_scale=3``,
    ``stall=False``); every other option as :class:`IdiotypicConfig`."""

    time_scale: float = 3.0
    stall: bool = False


class IdiotypicArbiterV0(IdiotypicArbiter):
    """``idiotypic-v0``: the same network with the earlier defaults, kept so that a stored result or a command
    naming ``idiotypic-v0`` gives what it gave (``idiotypic`` alone is the newest version, ``idiotypic-v1``)."""

    Config = IdiotypicV0Config
    description = "The idiotypic network with its first defaults (time scale 3, no stall signal)."
    version = 0
