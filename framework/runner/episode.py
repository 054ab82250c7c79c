"""Run episodes and runs of cycles: each robot's arbiter decides at every control step.

- :func:`run_episode`: one *cycle*, from a seeded start until every robot has passed or the time limit.
- :func:`run_cycles`: the paper's protocol (paper §1.1), a *run*: a sequence of cycles in one arena, each from a
  fresh seeded start pose, until ``SimConfig.cycles`` cycles have been run or ``SimConfig.budget_s`` simulated
  seconds have passed. The arbiters are the same objects throughout, so whatever they learn is carried from
  cycle to cycle; :meth:`~.arbiter.Arbiter.reset` is called at the start of every cycle (the idiotypic arbiter
  resets its concentrations there and keeps its learnt affinities).

A run's fitness is the paper's L_f over the whole run, ``1 / (Σ L_t + Σ L_c)``: L_t of a cycle is its time to
pass, or the time limit plus the 800 s penalty when it failed; L_c is 500 s per collision. A last cycle cut
short by the budget counts its time and no penalty, and is not counted among the cycles.
"""

from __future__ import annotations

import logging
import statistics
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import PluginFailure
from ..nav.behaviours import N_BEHAVIOURS
from ..plugins.arbiter import Arbiter, Observation
from ..plugins.scenario import Scenario
from ..validation import describe
from .simulation import RobotMetrics, SimConfig, Simulation, antigen_names, cycle_cost

__all__ = ["run_episode", "run_cycles", "EpisodeResult", "RunResult", "RunMetrics", "TraceFn", "StepFn"]

log = logging.getLogger(__name__)

TraceFn = Callable[[dict[str, Any]], None]
StepFn = Callable[[Simulation], None]  # called with the simulation once a cycle is placed and after every step


@dataclass
class EpisodeResult:
    """One cycle: each robot's metrics, and, when recorded, the true poses and the behaviours chosen."""

    seed: int
    robots: list[RobotMetrics]
    trajectory: np.ndarray | None = None  # (steps + 1, N, 3) true poses, when recorded
    behaviours: list[list[int]] = field(default_factory=list)  # per step, per robot (-1: inactive)
    cut: bool = False  # ended by a run's budget before the time limit

    @property
    def metrics(self) -> RobotMetrics:
        """The first robot's metrics (the whole result for single-robot episodes)."""
        return self.robots[0]


@dataclass(frozen=True)
class RunMetrics:
    """One robot's result over a run of cycles.

    ``cycles`` counts the cycles that ended (passed, or failed at the time limit); a last cycle cut short by the
    budget is in ``per_cycle`` (marked ``cut``) but not in ``cycles``. With several robots a cycle lasts until
    the last of them is through (the others wait beyond the door), so a fast robot's ``time_s`` is less than
    the run's duration.
    """

    cycles: int
    passes: int
    collisions: int
    time_s: float  # Σ of this robot's cycle times: to pass, the limit if failed, the time a cut cycle lasted
    path_m: float
    fitness: float  # the paper's L_f over the run
    stuck_s: float
    per_cycle: tuple[dict[str, Any], ...]

    @property
    def pass_rate(self) -> float:
        return self.passes / self.cycles if self.cycles else 0.0

    @property
    def pass_times(self) -> list[float]:
        return [c["time_s"] for c in self.per_cycle if c["passed"]]

    def as_dict(self) -> dict[str, Any]:
        """JSON-able; for a single cycle ``passed`` is that cycle's, for a run whether every cycle passed."""
        times = self.pass_times
        return {
            "passed": self.cycles > 0 and self.passes == self.cycles,
            "time_s": round(self.time_s, 3),
            "collisions": self.collisions,
            "path_m": round(self.path_m, 4),
            "fitness": self.fitness,
            "stuck_s": round(self.stuck_s, 3),
            "cycles": self.cycles,
            "passes": self.passes,
            "pass_rate": self.pass_rate,
            "mean_pass_time_s": round(statistics.fmean(times), 3) if times else None,
            "per_cycle": list(self.per_cycle),
        }


@dataclass
class RunResult:
    """A run of cycles: per robot :class:`RunMetrics`, every cycle's :class:`EpisodeResult`, and each
    arbiter's :meth:`~.arbiter.Arbiter.stats` at the end."""

    seed: int
    robots: list[RunMetrics]
    cycles: list[EpisodeResult]
    arbiter_stats: list[dict[str, Any]]

    @property
    def metrics(self) -> RunMetrics:
        return self.robots[0]


def _setup(sim: Simulation, arbs: Sequence[Arbiter]) -> None:
    ctx = sim.arbiter_context
    for arb in arbs:
        arb.setup(ctx)


@contextmanager
def _started(
    scenario: Scenario,
    arbiters: Arbiter | Sequence[Arbiter],
    seed: int,
    config: SimConfig | None,
    sim: Simulation | None,
) -> Iterator[tuple[Simulation, list[Arbiter]]]:
    """The simulation (``sim``, or one of our own, closed at the end) reset to ``seed`` with its arbiters set up."""
    arbs = [arbiters] if isinstance(arbiters, Arbiter) else list(arbiters)
    own = sim is None
    sim = sim or Simulation(scenario, len(arbs), config)
    try:
        if sim.n_robots != len(arbs):
            raise ValueError(f"the simulation has {sim.n_robots} robots but {len(arbs)} arbiters were given")
        _setup(sim, arbs)
        sim.reset(seed)
        yield sim, arbs
    finally:
        if own:
            sim.close()


def _cycle(
    sim: Simulation,
    arbs: list[Arbiter],
    limit: float,
    record: bool,
    trace: TraceFn | None,
    on_step: StepFn | None = None,
) -> EpisodeResult:
    """Run the cycle the simulation has just placed, until all pass, the time limit or ``limit`` (the budget)."""
    for i, arb in enumerate(arbs):
        arb.reset(sim.arbiter_rng(i))
    if on_step is not None:
        on_step(sim)
    poses = [np.array([r.pose for r in sim.world.robots])] if record else None
    chosen_log: list[list[int]] = []
    half_step = sim.config.world.control_dt / 2
    while not sim.done() and sim.time + half_step < limit:
        choices: dict[int, int] = {}
        for i in sim.active():
            obs = sim.observation(i)
            choices[i] = checked_choice(arbs[i], arbs[i].decide(obs), obs.time)
            if trace is not None:
                trace(_record(sim, i, obs, choices[i], arbs[i]))
        sim.step(behaviours=choices)
        if on_step is not None:
            on_step(sim)
        if poses is not None:
            poses.append(np.array([r.pose for r in sim.world.robots]))
            chosen_log.append([choices.get(i, -1) for i in range(sim.n_robots)])
    cut = not sim.done()
    robots = [sim.metrics(i) for i in range(sim.n_robots)]
    if cut:  # stopped by the budget: the time actually spent, no failure penalty
        robots = [m if m.passed else _cut_short(sim, m) for m in robots]
    return EpisodeResult(sim.seed or 0, robots, np.array(poses) if record else None, chosen_log, cut)


def checked_choice(arb: Arbiter, choice: Any, t: float) -> int:
    """An arbiter's ``decide()`` result as a behaviour index; anything else (a float such as 3.7, never
    truncated; a bool; an index outside 0..11) is the plugin's error, a :class:`PluginFailure` (exit 1)."""
    if isinstance(choice, (bool, np.bool_)) or not isinstance(choice, (int, np.integer)):
        raise PluginFailure(
            f"arbiter {_name(arb)}: decide() must return a whole behaviour index 0..{N_BEHAVIOURS - 1}, "
            f"got {describe(choice)} ({type(choice).__name__}) at t={t:.1f} s"
        )
    if not 0 <= int(choice) < N_BEHAVIOURS:
        raise PluginFailure(
            f"arbiter {_name(arb)}: decide() returned {int(choice)}, outside 0..{N_BEHAVIOURS - 1}, at t={t:.1f} s"
        )
    return int(choice)


def _name(arb: Arbiter) -> str:
    return str(getattr(arb, "id", None) or type(arb).__name__)


def _record(sim: Simulation, i: int, obs: Observation, chosen: int, arb: Arbiter) -> dict[str, Any]:
    """One decision as a trace records it."""
    x, y, yaw = sim.world.robots[i].pose
    return {
        "cycle": sim.cycle,
        "t": round(obs.time, 3),
        "robot": i,
        "x": round(float(x), 4),
        "y": round(float(y), 4),
        "yaw": round(float(yaw), 4),
        "collisions": obs.collisions,
        "running": -1 if obs.running is None else int(obs.running),
        "antigens": antigen_names(obs.antigens),
        "chosen": chosen,
        **arb.trace(),
    }


def _cut_short(sim: Simulation, m: RobotMetrics) -> RobotMetrics:
    """A robot's metrics of a cycle cut by the run's budget: the time it lasted, no failure penalty."""
    cost = cycle_cost(False, sim.time, m.collisions, sim.time_limit, cut=True)
    return RobotMetrics(False, sim.time, m.collisions, m.path_m, 1.0 / cost, m.stuck_s, m.robot_collisions)


def run_episode(
    scenario: Scenario,
    arbiters: Arbiter | Sequence[Arbiter],
    seed: int,
    config: SimConfig | None = None,
    *,
    record: bool = False,
    trace: TraceFn | None = None,
    sim: Simulation | None = None,
    on_step: StepFn | None = None,
) -> EpisodeResult:
    """One cycle of ``scenario`` from ``seed`` with one arbiter per robot (``config.protocol.cycles`` is not read).

    ``record`` keeps every true pose and chosen behaviour; ``trace`` is called with one dict per robot per
    decision (time, true pose, collisions so far, the behaviour running and the one chosen, antigens present,
    and the arbiter's own :meth:`~Arbiter.trace`). ``on_step`` is called with the simulation once the cycle
    is placed and after every control step (recorders and live views, :mod:`immunav.framework.viz`). A
    ``sim`` may be passed to reuse its PyBullet client across episodes.
    """
    with _started(scenario, arbiters, seed, config, sim) as (sim, arbs):
        result = _cycle(sim, arbs, float("inf"), record, trace, on_step)
    log.info("seed %d: %s", seed, [m.as_dict() for m in result.robots])
    return result


def run_cycles(
    scenario: Scenario,
    arbiters: Arbiter | Sequence[Arbiter],
    seed: int,
    config: SimConfig | None = None,
    *,
    record: bool = False,
    trace: TraceFn | None = None,
    sim: Simulation | None = None,
    on_step: StepFn | None = None,
) -> RunResult:
    """A run of the paper's protocol from ``seed``: cycles until ``config.max_cycles`` or ``config.protocol.budget_s``.

    Everything is fixed by ``seed``: the arena, every cycle's start poses and noise, the arbiters' generators.
    ``record``, ``trace`` and ``on_step`` as in :func:`run_episode` (trace records carry a ``cycle`` field).
    """
    results: list[EpisodeResult] = []
    used = 0.0
    with _started(scenario, arbiters, seed, config, sim) as (sim, arbs):
        cfg = sim.config
        budget = cfg.protocol.budget_s if cfg.protocol.budget_s is not None else float("inf")
        max_cycles = cfg.max_cycles
        half_step = cfg.world.control_dt / 2
        while True:
            res = _cycle(sim, arbs, budget - used, record, trace, on_step)
            results.append(res)
            used += sim.time
            if res.cut or budget - used < half_step or (max_cycles is not None and len(results) >= max_cycles):
                break
            sim.next_cycle()
        run = RunResult(
            seed,
            [_run_metrics([c.robots[i] for c in results], results, sim.time_limit) for i in range(sim.n_robots)],
            results,
            [a.stats() for a in arbs],
        )
    log.info("seed %d: %s", seed, [m.as_dict() for m in run.robots])
    return run


def _run_metrics(per: list[RobotMetrics], cycles: list[EpisodeResult], limit: float) -> RunMetrics:
    total = 0.0
    rows = []
    for m, c in zip(per, cycles):
        cut = c.cut and not m.passed
        total += cycle_cost(m.passed, m.time_s, m.collisions, limit, cut=cut)
        rows.append({**m.as_dict(), "cut": True} if cut else m.as_dict())
    ended = sum(not r.get("cut") for r in rows)
    return RunMetrics(
        ended,
        sum(m.passed for m in per),
        sum(m.collisions for m in per),
        float(sum(m.time_s for m in per)),
        float(sum(m.path_m for m in per)),
        1.0 / total if total > 0 else 0.0,
        float(sum(m.stuck_s for m in per)),
        tuple(rows),
    )
