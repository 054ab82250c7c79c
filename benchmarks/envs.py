"""Speed of the env API against the internal loop, and of the native vector env against Gymnasium's sync wrapper.

Measured in one process, side by side, alternating episode by episode on the same seeds (``0..N-1``):

- **internal**: decisions per second of the framework's own loop, a :class:`~immunav.framework.Simulation` and
  ``idiotypic`` arbiters (``benchmarks/episodes.py``'s workload): reset to the seed, ``decide`` then ``step``
  until every robot has passed or the limit;
- **gym**: steps per second of ``gymnasium.make("immunav/OneDoor-v0", motion=...)`` (every wrapper ``make``
  adds) driven by the same arbiter through :class:`~immunav.framework.envs.ArbiterPolicy`, so both loops run the
  very same episodes (the trajectories are identical, ``tests/test_env_speed.py``) and the ratio is the env's
  overhead alone; ``env_ratio_<motion>`` = gym steps/s over internal decisions/s, one robot;
- **pz4**: the PettingZoo ``ParallelEnv`` with 4 robots against 4 robots through the internal loop, steps (one
  decision of every robot still in the arena) per second; ``pz4_ratio_kinematic``;
- **vector**: ``gymnasium.make_vec("immunav/OneDoorFlat-v0", 16, vectorization_mode=...)``, ``"sync"`` against
  ``"vector_entry_point"`` (:class:`~immunav.framework.envs.ImmunavVectorEnv`, its kinematic sub-envs stepped
  together), kinematic, the same seeded random behaviours in both, sub-env steps per second;
  ``vector_speedup_16``.

Beside each ratio: ``internal_us_<case>``, the internal loop's step; ``overhead_us_<case>``, what the env adds to
it; ``slack_us_<case>``, how many us the step both share (simulation, behaviours, arbiter) could lose before the
ratio fell under its target, since a faster shared step with the same overhead is a lower ratio.

Each ratio is the median of the passes' own ratios (``--repeats``). Targets: ``env_ratio_kinematic``,
``env_ratio_dynamic`` and ``pz4_ratio_kinematic`` >= 0.8; ``vector_speedup_16`` >= 3.

    python benchmarks/envs.py [--seeds 10] [--repeats 3] [--vector-steps 300] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from dataclasses import replace

import gymnasium
import numpy as np

from immunav.framework import SimConfig, Simulation, WorldConfig, arbiters, scenarios
from immunav.framework.envs import pz_env
from immunav.framework.envs.policies import ArbiterPolicy

TARGETS = {
    "env_ratio_kinematic": 0.8,
    "env_ratio_dynamic": 0.8,
    "pz4_ratio_kinematic": 0.8,
    "vector_speedup_16": 3.0,
}
MOTIONS = ("kinematic", "dynamic")


def _config(motion: str) -> SimConfig:
    return SimConfig(world=replace(WorldConfig(), motion=motion))


def _internal(sim: Simulation, seed: int) -> tuple[int, float]:
    """One episode of the internal loop; (decisions, wall s)."""
    t0 = time.perf_counter()
    arbs = [arbiters().create("idiotypic") for _ in range(sim.n_robots)]
    for a in arbs:
        a.setup(sim.arbiter_context)
    sim.reset(seed)
    for i, a in enumerate(arbs):
        a.reset(sim.arbiter_rng(i))
    steps = 0
    while not sim.done():
        obs = sim.observations
        sim.step(behaviours={i: arbs[i].decide(obs[i]) for i in sim.active()})
        steps += 1
    return steps, time.perf_counter() - t0


def _gym(env, seed: int) -> tuple[int, float]:
    """One episode of the single-robot Gymnasium env driven by the idiotypic arbiter; (steps, wall s)."""
    t0 = time.perf_counter()
    par = env.unwrapped.parallel
    pol = ArbiterPolicy("idiotypic")
    env.reset(seed=seed)
    agent = par.possible_agents[0]
    pol.reset(par, agent)
    steps, done = 0, False
    while not done:
        _, _, term, trunc, _ = env.step(pol.act(par, agent))
        done = term or trunc
        steps += 1
    return steps, time.perf_counter() - t0


def _pz(env, seed: int) -> tuple[int, float]:
    """One episode of the ParallelEnv driven by one idiotypic arbiter per robot; (steps, wall s)."""
    t0 = time.perf_counter()
    pols = {a: ArbiterPolicy("idiotypic") for a in env.possible_agents}
    env.reset(seed=seed)
    for a, pol in pols.items():
        pol.reset(env, a)
    steps = 0
    while env.agents:
        env.step({a: pols[a].act(env, a) for a in env.agents})
        steps += 1
    return steps, time.perf_counter() - t0


def _pair(seeds: list[int], repeats: int, internal, other) -> dict[str, float]:
    """Rates of two loops over the same seeds, alternating episode by episode; medians over ``repeats``."""
    ra, rb, ratios = [], [], []
    for _ in range(repeats):
        na = wa = nb = wb = 0.0
        for seed in seeds:
            n, w = internal(seed)
            na, wa = na + n, wa + w
            n, w = other(seed)
            nb, wb = nb + n, wb + w
        ra.append(na / wa)
        rb.append(nb / wb)
        ratios.append(rb[-1] / ra[-1])
    return {"internal": statistics.median(ra), "env": statistics.median(rb), "ratio": statistics.median(ratios)}


def _budget(r: dict[str, float], target: float, suffix: str) -> dict[str, float]:
    """The env's overhead per step (us) beside the internal loop's step, and the slack: how many us the step both
    share (simulation, behaviours, arbiter) could lose before the ratio, overhead over the internal loop, fell
    under ``target``: T - O * target / (1 - target), with T the internal step (its median rate's) and O the
    overhead the reported ratio r implies, T * (1 - r) / r; so the slack is >= 0 exactly when r >= target."""
    step = 1e6 / r["internal"]
    over = step * (1 - r["ratio"]) / r["ratio"]
    return {
        f"internal_us{suffix}": round(step, 1),
        f"overhead_us{suffix}": round(over, 1),
        f"slack_us{suffix}": round(step - over * target / (1 - target), 1),
    }


def _vector(n_envs: int, steps: int, repeats: int, block: int = 50) -> dict[str, float]:
    """Sub-env steps/s of Gymnasium's sync wrapper and of the native vector env, alternating blocks of steps."""
    kw = {"motion": "kinematic"}
    envs = {
        mode: gymnasium.make_vec("immunav/OneDoorFlat-v0", n_envs, vectorization_mode=mode, **kw)
        for mode in ("sync", "vector_entry_point")
    }
    rates: dict[str, list[float]] = {m: [] for m in envs}
    ratios = []
    try:
        for rep in range(repeats):
            rngs = {m: np.random.default_rng(rep) for m in envs}
            wall = dict.fromkeys(envs, 0.0)
            for v in envs.values():
                v.reset(seed=[1000 * rep + k for k in range(n_envs)])
            for _ in range(0, steps, block):
                for m, v in envs.items():
                    t0 = time.perf_counter()
                    for _ in range(block):
                        v.step(rngs[m].integers(0, 12, n_envs))
                    wall[m] += time.perf_counter() - t0
            for m in envs:
                rates[m].append(n_envs * steps / wall[m])
            ratios.append(rates["vector_entry_point"][-1] / rates["sync"][-1])
    finally:
        for v in envs.values():
            v.close()
    return {
        "sync": statistics.median(rates["sync"]),
        "native": statistics.median(rates["vector_entry_point"]),
        "ratio": statistics.median(ratios),
    }


def run(seeds: int = 10, repeats: int = 3, vector_steps: int = 300, n_envs: int = 16) -> dict:
    """Measure everything in the module docstring; returns the figures."""
    ids = list(range(seeds))
    scenario = scenarios().create("one-door")
    out: dict = {"seeds": seeds, "repeats": repeats}
    for motion in MOTIONS:
        sim = Simulation(scenario, 1, _config(motion))
        env = gymnasium.make("immunav/OneDoor-v0", motion=motion)
        try:
            _internal(sim, 0), _gym(env, 0)  # warm-up: kernels compiled or loaded
            r = _pair(ids, repeats, lambda s, sim=sim: _internal(sim, s), lambda s, env=env: _gym(env, s))
        finally:
            sim.close()
            env.close()
        out[f"internal_decisions_per_s_{motion}"] = round(r["internal"], 1)
        out[f"env_steps_per_s_{motion}"] = round(r["env"], 1)
        out[f"env_ratio_{motion}"] = round(r["ratio"], 3)
        out.update(_budget(r, TARGETS[f"env_ratio_{motion}"], f"_{motion}"))
    sim4 = Simulation(scenario, 4, _config("kinematic"))
    par = pz_env.parallel_env("one-door-v0", 4, motion="kinematic")
    try:
        r = _pair(ids, repeats, lambda s: _internal(sim4, s), lambda s: _pz(par, s))
    finally:
        sim4.close()
        par.close()
    out["internal4_steps_per_s_kinematic"] = round(r["internal"], 1)
    out["pz4_steps_per_s_kinematic"] = round(r["env"], 1)
    out["pz4_ratio_kinematic"] = round(r["ratio"], 3)
    out.update(_budget(r, TARGETS["pz4_ratio_kinematic"], "_pz4_kinematic"))
    if vector_steps:
        v = _vector(n_envs, vector_steps, repeats)
        out[f"sync_steps_per_s_{n_envs}"] = round(v["sync"], 1)
        out[f"vector_steps_per_s_{n_envs}"] = round(v["native"], 1)
        out[f"vector_speedup_{n_envs}"] = round(v["ratio"], 3)
    return out


def _table(res: dict) -> str:
    rows = [
        ("1 robot, kinematic", "internal_decisions_per_s_kinematic", "env_steps_per_s_kinematic", "env_ratio_kinematic"),
        ("1 robot, dynamic", "internal_decisions_per_s_dynamic", "env_steps_per_s_dynamic", "env_ratio_dynamic"),
        ("4 robots, kinematic (PettingZoo)", "internal4_steps_per_s_kinematic", "pz4_steps_per_s_kinematic",
         "pz4_ratio_kinematic"),
        ("16 envs, kinematic (sync -> native)", "sync_steps_per_s_16", "vector_steps_per_s_16", "vector_speedup_16"),
    ]  # fmt: skip
    lines = ["| case | reference /s | env /s | ratio | target |", "|---|---|---|---|---|"]
    for name, a, b, k in rows:
        if k in res:
            ok = "ok" if res[k] >= TARGETS[k] else "MISS"
            lines.append(f"| {name} | {res[a]:,.0f} | {res[b]:,.0f} | {res[k]:.3f} | >= {TARGETS[k]} {ok} |")
    lines += ["", "| case | internal step, us | env overhead, us | slack, us |", "|---|---|---|---|"]
    for name, suffix in (("1 robot, kinematic", "_kinematic"), ("1 robot, dynamic", "_dynamic"),
                         ("4 robots, kinematic (PettingZoo)", "_pz4_kinematic")):  # fmt: skip
        if f"slack_us{suffix}" in res:
            lines.append(f"| {name} | {res[f'internal_us{suffix}']:.1f} | {res[f'overhead_us{suffix}']:.1f} | "
                         f"{res[f'slack_us{suffix}']:.1f} |")  # fmt: skip
    lines.append(
        "(slack: how much faster the step the env and the internal loop share may get with the ratio on target)"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--vector-steps", type=int, default=300, help="vector steps per pass (0: skip the vector env)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if not (1 <= a.seeds <= 1000 and 1 <= a.repeats <= 100 and 0 <= a.vector_steps <= 100_000):
        ap.error("need 1 <= --seeds <= 1000, 1 <= --repeats <= 100, 0 <= --vector-steps <= 100000")
    res = run(a.seeds, a.repeats, a.vector_steps)
    print(json.dumps(res) if a.json else _table(res))


if __name__ == "__main__":
    main()
