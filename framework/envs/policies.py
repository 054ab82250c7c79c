"""Any registered arbiter as a policy for the PettingZoo env: same decisions as in ``immunav run``."""

from __future__ import annotations

from typing import Any

from ..plugins.arbiter import Arbiter
from ..plugins.registry import arbiters

__all__ = ["ArbiterPolicy"]


class ArbiterPolicy:
    """Drives one agent of an :class:`~.pz_env.ImmunavParallelEnv` (behaviour actions) with an arbiter.

    Call :meth:`reset` after each ``env.reset`` (it hands the arbiter its seeded generator for that robot),
    then :meth:`act` at every step::

        policies = {a: ArbiterPolicy("idiotypic") for a in env.possible_agents}
        env.reset(seed=0)
        for a, pol in policies.items():
            pol.reset(env, a)
        while env.agents:
            env.step({a: policies[a].act(env, a) for a in env.agents})
    """

    def __init__(self, arbiter: str | Arbiter, options: dict[str, Any] | None = None) -> None:
        self.arbiter = arbiter if isinstance(arbiter, Arbiter) else arbiters().create(arbiter, options)
        self.name = arbiter if isinstance(arbiter, str) else type(arbiter).__name__

    def reset(self, env, agent: str) -> None:
        base = env.unwrapped
        if base.action_type != "behaviour":
            raise ValueError("an arbiter chooses behaviours: make the env with action_type='behaviour'")
        sim = base.sim
        self.arbiter.setup(sim.arbiter_context)
        self.arbiter.reset(sim.arbiter_rng(base.possible_agents.index(agent)))

    def act(self, env, agent: str) -> int:
        obs = env.unwrapped.observation_of(agent)
        if obs is None:
            raise ValueError(f"agent {agent!r} has left the arena")
        return int(self.arbiter.decide(obs))
