"""Teams through one door: how teams of 1, 2 and 4 robots of each arbiter, and a mixed team, do together.

For each scenario (``one-door-v0``, ``arena-v0``) and team (N robots of one arbiter, N in ``--sizes``; and the
mixed team ``idiotypic,idiotypic,subsumption,random``), seeds ``0 .. S-1``, one single pass each, on worker
processes (the rows of ``immunav bench --robots N`` / ``--team``). Per team: the share of runs in which every
robot passed (95 % Wilson interval), the mean time until the last robot passed (over those runs), and the
collisions per robot with other robots and with the arena, counted apart. Robots that have passed leave the
arena (``framework/runner/teams.py``), so the figures are of robots still inside getting in each other's way.

    python benchmarks/teams.py [--seeds 30] [--sizes 1 2 4] [--arbiters idiotypic subsumption ...]
                               [--scenarios one-door-v0 arena-v0] [--motion kinematic] [--time-limit S] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from typing import Any

from immunav.framework import SimConfig, WorldConfig
from immunav.framework.batch import plan_jobs, run_jobs
from immunav.framework.batch.summary import markdown_table, wilson_interval

ARBITERS = ("idiotypic", "subsumption", "random-stimulated", "random")
MIXED = ("idiotypic", "idiotypic", "subsumption", "random")
SCENARIOS = ("one-door-v0", "arena-v0")


def run(
    seeds: int = 30,
    sizes: tuple[int, ...] = (1, 2, 4),
    arbiters: tuple[str, ...] = ARBITERS,
    scenarios: tuple[str, ...] = SCENARIOS,
    mixed: tuple[str, ...] | None = MIXED,
    motion: str = "dynamic",
    time_limit: float | None = None,
    workers: int | None = None,
) -> dict[str, Any]:
    """Every (scenario, team) over ``seeds`` seeds; returns the rows of the table and the settings."""
    sim = SimConfig(world=WorldConfig(motion=motion), time_limit=time_limit)  # type: ignore[arg-type]
    jobs = []
    for n in sizes:
        if n == 1:
            jobs += plan_jobs(list(arbiters), list(scenarios), list(range(seeds)), sim)
        else:
            jobs += plan_jobs(list(arbiters), list(scenarios), list(range(seeds)), sim, robots=n)
    if mixed:
        jobs += plan_jobs([], list(scenarios), list(range(seeds)), sim, teams=[list(mixed)])
    rows = run_jobs(jobs, workers=workers)
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r.scenario, r.arbiter), []).append(r.metrics)
    out = []
    for (scen, team), ms in groups.items():
        size = ms[0].get("team", {}).get("size", 1)
        ok = [m for m in ms if m["passed"]]
        lo, hi = wilson_interval(len(ok), len(ms))
        robot = [m.get("team", {}).get("robot_collisions", 0) for m in ms]
        wall = [m.get("team", {}).get("wall_collisions", m["collisions"]) for m in ms]
        out.append(
            {
                "scenario": scen,
                "team": team if size > 1 else f"1x {team}",
                "robots": size,
                "runs": len(ms),
                "all_passed": len(ok),
                "pass_rate": len(ok) / len(ms),
                "ci95": [lo, hi],
                "mean_last_pass_s": statistics.fmean(m["time_s"] for m in ok) if ok else None,
                "robot_collisions_per_robot": sum(robot) / (len(ms) * size),
                "wall_collisions_per_robot": sum(wall) / (len(ms) * size),
            }
        )
    out.sort(key=lambda r: (r["scenario"], r["robots"], r["team"]))
    return {
        "seeds": seeds,
        "motion": motion,
        "time_limit": time_limit,
        "rows": out,
    }


def format_table(res: dict[str, Any]) -> str:
    lines = [
        [
            r["scenario"],
            r["team"],
            str(r["runs"]),
            f"{r['all_passed']}/{r['runs']} ({100 * r['ci95'][0]:.0f}–{100 * r['ci95'][1]:.0f} %)",
            "-" if r["mean_last_pass_s"] is None else f"{r['mean_last_pass_s']:.1f} s",
            f"{r['robot_collisions_per_robot']:.2f}",
            f"{r['wall_collisions_per_robot']:.2f}",
        ]
        for r in res["rows"]
    ]
    head = ["scenario", "team", "runs", "all passed (95 % CI)", "until the last passed", "robot-robot coll./robot",
            "wall coll./robot"]  # fmt: skip
    limit = "the scenario's" if res["time_limit"] is None else f"{res['time_limit']:g} s"
    return (
        f"{res['seeds']} seeds per row, single passes, motion {res['motion']}, time limit {limit}\n"
        + markdown_table(head, lines)
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 2, 4])
    ap.add_argument("--arbiters", nargs="+", default=list(ARBITERS))
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    ap.add_argument("--no-mixed", action="store_true", help="leave out the mixed team")
    ap.add_argument("--motion", choices=["dynamic", "kinematic"], default="dynamic")
    ap.add_argument("--time-limit", type=float, default=None, metavar="S")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if a.seeds < 1 or any(n < 1 for n in a.sizes):
        ap.error("--seeds and --sizes must be >= 1")
    res = run(
        a.seeds,
        tuple(a.sizes),
        tuple(a.arbiters),
        tuple(a.scenarios),
        None if a.no_mixed else MIXED,
        a.motion,
        a.time_limit,
        a.workers,
    )
    print(json.dumps(res) if a.json else format_table(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
