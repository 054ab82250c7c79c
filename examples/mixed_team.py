"""A mixed team through one door: two idiotypic and two subsumption robots in one arena, via PettingZoo.

    python examples/mixed_team.py [--seed 0] [--scenario one-door-v0] [--motion dynamic|kinematic]

Each robot's arbiter runs as a policy (``ArbiterPolicy``) through the standard ``ParallelEnv`` API; the robots
see and can bump into each other. Prints each robot's metrics when the episode ends.
"""

from __future__ import annotations

import argparse

from immunav.framework import ArbiterPolicy, parallel_env

TEAM = ("idiotypic", "idiotypic", "subsumption", "subsumption")


def run(seed: int = 0, scenario: str = "one-door-v0", motion: str = "dynamic") -> dict[str, dict]:
    """Run one episode; returns {agent: {arbiter, passed, time_s, collisions, path_m, fitness, return}}."""
    env = parallel_env(scenario, n_robots=len(TEAM), motion=motion)
    policies = {a: ArbiterPolicy(name) for a, name in zip(env.possible_agents, TEAM)}
    returns = dict.fromkeys(env.possible_agents, 0.0)
    try:
        env.reset(seed=seed)
        for agent, pol in policies.items():
            pol.reset(env, agent)
        while env.agents:
            _, rewards, _, _, _ = env.step({a: policies[a].act(env, a) for a in env.agents})
            for a, r in rewards.items():
                returns[a] += r
        return {
            a: {"arbiter": policies[a].name, **env.metrics(a).as_dict(), "return": round(returns[a], 4)}
            for a in env.possible_agents
        }
    finally:
        env.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scenario", default="one-door-v0")
    ap.add_argument("--motion", choices=["dynamic", "kinematic"], default="dynamic")
    a = ap.parse_args()
    for agent, m in run(a.seed, a.scenario, a.motion).items():
        status = "passed" if m["passed"] else "FAILED"
        print(
            f"{agent}  {m['arbiter']:<12} {status:<6} time {m['time_s']:7.1f} s  collisions {m['collisions']:>2}  "
            f"path {m['path_m']:5.2f} m  L_f {m['fitness']:.3e}  return {m['return']:+.4f}"
        )


if __name__ == "__main__":
    main()
