"""Episode returns of three fixed policies under each reward option (docs/envs.md's table).

Policies: ``random`` (uniform over the behaviours the mask allows, seeded), ``always-search`` (behaviour 7,
SEARCH, every step) and the ``two-line`` rule (REACH_TARGET when a door is recognised, else SEARCH). Each episode
is run once with every reward part weighted 1, so ``info["reward_parts"]`` holds the raw measurements; the
return under an option is then its weights times their sums (exact: every option is linear in the parts).

    python benchmarks/rewards.py [--seeds 10] [--first-seed 1000] [--max-episode-s S] [--json]

Seeds start at 1000 (design seeds, never the evaluation seeds 0-99). ``--max-episode-s`` shortens episodes (the
RL ids use 100 s); without it the scenario's limit applies (1000 s for the paper's).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

import numpy as np

from immunav.framework import Behaviour
from immunav.framework.envs import gym_env
from immunav.framework.envs.rewards import PARTS, REWARDS, reward_weights

POLICIES = ("random", "always-search", "two-line")
ONES = dict.fromkeys(PARTS, 1.0)


def _act(policy: str, env: Any, rng: np.random.Generator) -> int:
    if policy == "random":
        return int(rng.choice(np.flatnonzero(env.action_masks())))
    if policy == "always-search":
        return int(Behaviour.SEARCH)
    door = env.parallel.sim.observations[0].door  # the two-line rule
    return int(Behaviour.REACH_TARGET if door is not None else Behaviour.SEARCH)


def episode(policy: str, seed: int, max_episode_s: float | None, motion: str | None) -> dict[str, Any]:
    """One episode's summed raw parts, whether it passed, its time and collisions."""
    kw: dict[str, Any] = {"reward": "fitness", "reward_weights": ONES, "max_episode_s": max_episode_s}
    if motion:
        kw["motion"] = motion
    env = gym_env(**kw)
    rng = np.random.default_rng([seed, 7])
    env.reset(seed=seed)
    sums = dict.fromkeys(PARTS, 0.0)
    while True:
        _, _, term, trunc, info = env.step(_act(policy, env, rng))
        for k, v in info["reward_parts"].items():
            sums[k] += v
        if term or trunc:
            break
    env.close()
    return {"sums": sums, "passed": bool(info["passed"]), "time": info["time"], "collisions": info["collisions"]}


def run(seeds: int = 10, first_seed: int = 1000, max_episode_s: float | None = None, motion: str | None = None):
    """Mean return (and its standard error) of each policy under each reward option, and pass rates."""
    if not 1 <= seeds <= 1000:
        raise ValueError(f"seeds must be 1..1000, got {seeds}")
    out: dict[str, Any] = {"seeds": f"{first_seed}-{first_seed + seeds - 1}", "max_episode_s": max_episode_s}
    t0 = time.perf_counter()
    for policy in POLICIES:
        eps = [episode(policy, first_seed + k, max_episode_s, motion) for k in range(seeds)]
        row: dict[str, Any] = {
            "passed": sum(e["passed"] for e in eps) / seeds,
            "mean_time_s": round(float(np.mean([e["time"] for e in eps])), 1),
            "collisions": round(float(np.mean([e["collisions"] for e in eps])), 2),
        }
        for reward in REWARDS:
            w = reward_weights(reward)
            rets = np.array([sum(w[k] * e["sums"][k] for k in PARTS) for e in eps])
            row[reward] = {
                "mean": round(float(rets.mean()), 4),
                "sem": round(float(rets.std(ddof=1) / np.sqrt(seeds)), 4) if seeds > 1 else None,
            }
        out[policy] = row
        print(f"{policy}: done ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    out["wall_s"] = round(time.perf_counter() - t0, 1)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=1000)
    ap.add_argument("--max-episode-s", type=float, default=None)
    ap.add_argument("--motion", choices=["dynamic", "kinematic"], default=None)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if not 1 <= a.seeds <= 1000:
        ap.error(f"--seeds must be 1..1000, got {a.seeds}")
    res = run(a.seeds, a.first_seed, a.max_episode_s, a.motion)
    if a.json:
        print(json.dumps(res))
        return 0
    limit = f"{a.max_episode_s:g} s" if a.max_episode_s else "the scenario's limit"
    print(f"mean return ± s.e.m. over seeds {res['seeds']} ({limit})")
    print(f"{'policy':<15}{'passed':>7}{'time s':>8}{'coll.':>7}" + "".join(f"{r:>20}" for r in REWARDS))
    for p in POLICIES:
        row = res[p]
        cells = "".join(f"{row[r]['mean']:>12.3f} ± {row[r]['sem'] or 0:<5.3f}" for r in REWARDS)
        print(f"{p:<15}{row['passed']:>7.0%}{row['mean_time_s']:>8.1f}{row['collisions']:>7.2f}{cells}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
