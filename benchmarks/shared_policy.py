"""Teams of N robots of one arbiter each, judged per robot against the first team, on the same seeds: the
multi-robot row of the learners (``docs/training.md``).

For each arbiter spec (default: the hand-designed network ``idiotypic``, the shipped one-robot PPO ``policy``,
and ``policy:model=FILE`` for every ``--model FILE``, e.g. the policy ``immunav train --method ppo --method-opt
robots=4`` wrote), N robots of it share one arena of ``--scenario`` on seeds ``0 .. S-1``, one single pass each
(``immunav bench --robots N``'s jobs, on worker processes). Robot i of seed s starts from the same pose whatever
the arbiter, so robots are paired by (seed, i). Per team: the robots that passed of N·S (95 % Wilson interval),
the arenas in which all N passed, the mean time of the passes, the collisions per robot-episode (with the arena
and with other robots), the median L_f (the paper's fitness). Against the first team: McNemar's exact test on the
paired passes, Wilcoxon's signed-rank test on the paired L_f. The robots of one arena are not independent of each
other (they meet at the door): the tests treat the N·S pairs as independent, and the per-arena figures are given
beside them.

    python benchmarks/shared_policy.py --model ppo4.npz [--robots 4] [--seeds 50] [--scenario one-door-v0]
                                       [--arbiters idiotypic policy] [--workers 2] [--time-limit S] [--db FILE] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from typing import Any

from immunav.framework import SimConfig
from immunav.framework.batch import plan_jobs, run_jobs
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


def _team(spec: str, rows: list[Any], robots: int) -> dict[str, Any]:
    per = [r for row in sorted(rows, key=lambda r: r.seed) for r in row.metrics["robots"]]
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
        "all_passed_arenas": sum(bool(row.metrics["team"]["all_passed"]) for row in rows),
        "arenas": len(rows),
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
    workers: int | None = None,
    time_limit: float | None = None,
    db: str | None = None,
) -> dict[str, Any]:
    """Every team over ``seeds`` seeds; the rows, and each team's tests against the first. ``db``: a results
    store (``immunav bench --db``) that keeps the runs, so a team added later runs alone."""
    specs = [*arbiters, *(f"policy:model={m}" for m in models)]
    sim = SimConfig() if time_limit is None else SimConfig(protocol=Protocol(time_limit=time_limit))
    jobs = plan_jobs(specs, [scenario], list(range(seeds)), sim, robots=robots)
    rows = run_jobs(jobs, db, workers=workers)
    if len(rows) != len(specs) * seeds:
        raise ValueError(f"give each arbiter once: {specs}")
    teams = [_team(spec, rows[i * seeds : (i + 1) * seeds], robots) for i, spec in enumerate(specs)]
    ref = teams[0]
    for t in teams[1:]:
        t["vs_first"] = {
            "mcnemar_p": mcnemar(t["passed"], ref["passed"]),
            "wilcoxon_fitness_p": wilcoxon(t["fitness"], ref["fitness"]),
        }
    return {"scenario": scenario, "robots": robots, "seeds": f"0-{seeds - 1}", "teams": teams}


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
    return f"{res['scenario']}, {res['robots']} robots per arena, seeds {res['seeds']}\n" + markdown_table(head, lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", action="append", default=[], help="a policy-v0 model to play (repeatable)")
    ap.add_argument("--arbiters", nargs="*", default=list(ARBITERS), help="the teams before the models")
    ap.add_argument("--robots", type=int, default=4)
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--scenario", default="one-door-v0")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--time-limit", type=float, default=None, metavar="S", help="default: the scenario's")
    ap.add_argument("--db", default=None, help="keep the runs in this SQLite file (a rerun reuses them)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if not 1 <= a.seeds <= 1000 or not 2 <= a.robots <= 64:
        ap.error(f"--seeds must be 1..1000 and --robots 2..64, got {a.seeds} and {a.robots}")
    if not a.arbiters and not a.model:
        ap.error("give at least one arbiter or --model")
    res = run(tuple(a.model), tuple(a.arbiters), a.robots, a.seeds, a.scenario, a.workers, a.time_limit, a.db)
    if a.json:
        print(json.dumps({**res, "teams": [{k: v for k, v in t.items() if k not in ("passed", "fitness")}
                                           for t in res["teams"]]}))  # fmt: skip
    else:
        print(format_table(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
