"""Run whole episodes: each robot's arbiter decides at every control step until all pass or time runs out."""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .arbiter import Arbiter
from .scenario import Scenario
from .simulation import RobotMetrics, SimConfig, Simulation, antigen_names

__all__ = ["run_episode", "EpisodeResult", "TraceFn"]

log = logging.getLogger(__name__)

TraceFn = Callable[[dict[str, Any]], None]


@dataclass
class EpisodeResult:
    seed: int
    robots: list[RobotMetrics]
    trajectory: np.ndarray | None = None  # (steps + 1, N, 3) true poses, when recorded
    behaviours: list[list[int]] = field(default_factory=list)  # per step, per robot (-1: inactive)

    @property
    def metrics(self) -> RobotMetrics:
        """The first robot's metrics (the whole result for single-robot episodes)."""
        return self.robots[0]


def run_episode(scenario: Scenario, arbiters: Arbiter | Sequence[Arbiter], seed: int,
                config: SimConfig | None = None, *, record: bool = False, trace: TraceFn | None = None,
                sim: Simulation | None = None) -> EpisodeResult:
    """One episode of ``scenario`` from ``seed`` with one arbiter per robot.

    ``record`` keeps every true pose and chosen behaviour; ``trace`` is called with one dict per robot per
    decision (time, antigens present, the behaviour chosen and the arbiter's own :meth:`~Arbiter.trace`).
    A ``sim`` may be passed to reuse its PyBullet client across episodes.
    """
    arbs = [arbiters] if isinstance(arbiters, Arbiter) else list(arbiters)
    own = sim is None
    sim = sim or Simulation(scenario, len(arbs), config)
    if sim.n_robots != len(arbs):
        raise ValueError(f"the simulation has {sim.n_robots} robots but {len(arbs)} arbiters were given")
    try:
        sim.reset(seed)
        for arb, rng in zip(arbs, sim.arbiter_rngs):
            arb.reset(rng)
        poses = [np.array([r.pose for r in sim.world.robots])] if record else None
        chosen_log: list[list[int]] = []
        while not sim.done():
            choices: dict[int, int] = {}
            for i in sim.active():
                obs = sim.observations[i]
                choices[i] = int(arbs[i].decide(obs))
                if trace is not None:
                    trace({"t": round(obs.time, 3), "robot": i, "antigens": antigen_names(obs.antigens),
                           "chosen": choices[i], **arbs[i].trace()})
            sim.step(behaviours=choices)
            if record:
                poses.append(np.array([r.pose for r in sim.world.robots]))
                chosen_log.append([choices.get(i, -1) for i in range(sim.n_robots)])
        result = EpisodeResult(seed, [sim.metrics(i) for i in range(sim.n_robots)],
                               np.array(poses) if record else None, chosen_log)
        log.info("seed %d: %s", seed, [m.as_dict() for m in result.robots])
        return result
    finally:
        if own:
            sim.close()
