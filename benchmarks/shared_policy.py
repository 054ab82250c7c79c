"""Teams of N robots of one arbiter each, judged per robot against the first team, on the same seeds: the
multi-robot row of the learners (``docs/training.md``).

For each arbiter spec (default: the hand-designed network ``idiotypic``, the shipped one-robot PPO ``policy``,
and ``policy:model=FILE`` for every ``--model FILE`` (a file, or a shipped model's name such as
``one-door-4robots``), e.g. the policy ``immunav train --method ppo --method-opt
robots=4`` wrote), N robots of it share one arena of ``--scenario`` on seeds ``0 .. S-1``, one single pass each
(``immunav run --robots N``'s code path: each run in a simulation of its own, on ``--workers`` processes). Robot i
of seed s starts from the same pose whatever the arbiter, so robots are paired by (seed, i). Per team: the robots that passed of N·S (95 % Wilson interval),
the arenas in which all N passed, the mean time of the passes, the collisions per robot-episode (with the arena
and with other robots), the median L_f (the paper's fitness). Against the first team (and, below the table, between
every two teams): McNemar's exact test on the paired passes, Wilcoxon's signed-rank test on the paired L_f. The robots of one arena are not independent of each
other (they meet at the door): the tests treat the N·S pairs as independent, and the per-arena figures are given
beside them.

    python benchmarks/shared_policy.py --model ppo4.npz [--robots 4] [--seeds 50] [--scenario one-door-v0]
                                       [--arbiters idiotypic policy] [--workers 2] [--time-limit S] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from typing import Any

from immunav.framework import SimConfig, run_episode, scenarios
from immunav.framework import arbiters as arbiter_registry
from immunav.framework.batch.jobs import parse_spec
from immunav.framework.batch.summary import markdown_table, wilson_interval
from immunav.framework.runner.simulation import Protocol

ARBITERS = ("idiotypic", "policy")


def mcnemar(a: list[bool], b: list[bool]) -> float:
    """Exact two-sided McNemar p on paired pass/fail (binomial test on the discordant pairs); 1.0 with none."""
    from scipy.stats import binomtest

    only_a = sum(x and not y for x, y in zip(a, b))
    only_b = sum(y and not x for x, y in zip(a, b))
    n = only_a + only_b
    return 1.0 if n == 0 else float(binomtest(only_a, n, 0.5).pvalue)


def wilcoxon(a: list[float], b: list[float]) -> float | None:
    """Two-sided Wilcoxon signed-rank p on paired values; None when every pair is equal."""
    from scipy.stats import wilcoxon as signed_rank

    if all(x == y for x, y in zip(a, b)):
        return None
    return float(signed_rank(a, b).pvalue)


def _robots(task: tuple[str, str, int, int, float | None]) -> list[dict[str, Any]]:
    """One run of a team of ``robots`` robots of one arbiter spec: each robot's metrics."""
    spec, scenario, seed, robots, time_limit = task
    name, opts = parse_spec(spec)
    team = [arbiter_registry().create(name, opts) for _ in range(robots)]
    sim = SimConfig() if time_limit is None else SimConfig(protocol=Protocol(time_limit=time_limit))
    res = run_episode(scenarios().create(scenario), team, seed, sim)
    return [{"passed": m.passed, "time_s": m.time_s, "collisions": m.collisions,
             "robot_collisions": m.robot_collisions, "fitness": m.fitness} for m in res.robots]  # fmt: skip


def _team(spec: str, runs: list[list[dict[str, Any]]], robots: int) -> dict[str, Any]:
    per = [r for run in runs for r in run]
    passed = [bool(r["passed"]) for r in per]
    lo, hi = wilson_interval(sum(passed), len(per))
    times = [r["time_s"] for r in per if r["passed"]]
    return {
        "arbiter": spec,
        "robots": robots,
        "robot_episodes": len(per),
        "robots_passed": sum(passed),
        "pass_rate": sum(passed) / len(per),
        "ci95": [lo, hi],
        "all_passed_arenas": sum(all(r["passed"] for r in run) for run in runs),
        "arenas": len(runs),
        "mean_pass_time_s": statistics.fmean(times) if times else None,
        "collisions_per_robot_episode": statistics.fmean(r["collisions"] for r in per),
        "robot_collisions_per_robot_episode": statistics.fmean(r["robot_collisions"] for r in per),
        "median_fitness": statistics.median(r["fitness"] for r in per),
        "passed": passed,
        "fitness": [r["fitness"] for r in per],
    }


def run(
    models: tuple[str, ...] = (),
    arbiters: tuple[str, ...] = ARBITERS,
    robots: int = 4,
    seeds: int = 50,
    scenario: str = "one-door-v0",
    workers: int = 1,
    time_limit: float | None = None,
) -> dict[str, Any]:
    """Every team over ``seeds`` seeds; the rows, and each team's tests against the first."""
    specs = [*arbiters, *(f"policy:model={m}" for m in models)]
    for spec in specs:  # an unknown arbiter or option, or too many robots, is an error before anything runs
        name, opts = parse_spec(spec)
        arbiter_registry().create(name, opts)
    if robots > scenarios().create(scenario).max_robots:
        raise ValueError(f"{scenario} holds at most {scenarios().create(scenario).max_robots} robots, asked {robots}")
    tasks = [(spec, scenario, seed, robots, time_limit) for spec in specs for seed in range(seeds)]
    if workers > 1:
        import multiprocessing

        with multiprocessing.get_context("spawn").Pool(workers) as pool:
            runs = pool.map(_robots, tasks, chunksize=1)
    else:
        runs = [_robots(t) for t in tasks]
    teams = [_team(spec, runs[i * seeds : (i + 1) * seeds], robots) for i, spec in enumerate(specs)]
    ref = teams[0]
    for t in teams[1:]:
        t["vs_first"] = {
            "mcnemar_p": mcnemar(t["passed"], ref["passed"]),
            "wilcoxon_fitness_p": wilcoxon(t["fitness"], ref["fitness"]),
        }
    pairs = [
        {"a": a["arbiter"], "b": b["arbiter"], "mcnemar_p": mcnemar(b["passed"], a["passed"]),
         "wilcoxon_fitness_p": wilcoxon(b["fitness"], a["fitness"])}
        for i, a in enumerate(teams) for b in teams[i + 1 :]
    ]  # fmt: skip
    return {"scenario": scenario, "robots": robots, "seeds": f"0-{seeds - 1}", "teams": teams, "pairs": pairs}


def format_table(res: dict[str, Any]) -> str:
    head = ["team", "robots passed (95 % CI)", "all passed", "time per pass", "coll./robot-episode",
            "of them robot-robot", "median L_f", "vs first: McNemar p", "Wilcoxon L_f p"]  # fmt: skip
    lines = []
    for t in res["teams"]:
        vs = t.get("vs_first", {})
        w = vs.get("wilcoxon_fitness_p")
        lines.append(
            [
                f"{t['robots']}x {t['arbiter']}",
                f"{t['robots_passed']}/{t['robot_episodes']} ({100 * t['ci95'][0]:.0f}–{100 * t['ci95'][1]:.0f} %)",
                f"{t['all_passed_arenas']}/{t['arenas']}",
                "-" if t["mean_pass_time_s"] is None else f"{t['mean_pass_time_s']:.1f} s",
                f"{t['collisions_per_robot_episode']:.2f}",
                f"{t['robot_collisions_per_robot_episode']:.2f}",
                f"{t['median_fitness']:.4f}",
                f"{vs['mcnemar_p']:.2g}" if vs else "-",
                "-" if not vs else ("equal" if w is None else f"{w:.2g}"),
            ]
        )
    pairs = "\n".join(
        f"{p['b']} against {p['a']}: McNemar p = {p['mcnemar_p']:.2g}, Wilcoxon (L_f) p = "
        + ("- (all equal)" if p["wilcoxon_fitness_p"] is None else f"{p['wilcoxon_fitness_p']:.2g}")
        for p in res["pairs"]
    )
    title = f"{res['scenario']}, {res['robots']} robots per arena, seeds {res['seeds']}"
    return f"{title}\n{markdown_table(head, lines)}\n\n{pairs}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", action="append", default=[], help="a policy-v0 model to play (repeatable)")
    ap.add_argument("--arbiters", nargs="*", default=list(ARBITERS), help="the teams before the models")
    ap.add_argument("--robots", type=int, default=4)
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--scenario", default="one-door-v0")
    ap.add_argument("--workers", type=int, default=1, help="processes (default: 1)")
    ap.add_argument("--time-limit", type=float, default=None, metavar="S", help="default: the scenario's")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if not 1 <= a.seeds <= 1000 or not 2 <= a.robots <= 64 or not 1 <= a.workers <= 64:
        ap.error(f"--seeds must be 1..1000, --robots 2..64, --workers 1..64; got {a.seeds}, {a.robots}, {a.workers}")
    if not a.arbiters and not a.model:
        ap.error("give at least one arbiter or --model")
    res = run(tuple(a.model), tuple(a.arbiters), a.robots, a.seeds, a.scenario, a.workers, a.time_limit)
    if a.json:
        print(json.dumps({**res, "teams": [{k: v for k, v in t.items() if k not in ("passed", "fitness")}
                                           for t in res["teams"]]}))  # fmt: skip
    else:
        print(format_table(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
