"""Teams: several robots in one arena, each driven by its own arbiter, and the figures of a team's run.

A team is a list of arbiters, one per robot (``immunav run --robots 4 --arbiter idiotypic``, or ``--team
idiotypic,idiotypic,subsumption,random``). Every robot runs the same protocol (:func:`~.episode.run_cycles`):
a cycle lasts until the last robot has passed or the time limit. A robot that has passed its last goal leaves
the arena so that it cannot block the door for the others: with wheel dynamics its body is removed from the
physics world, with kinematic motion it is parked far outside the arena (``framework/sim/physics.py``); either
way it is no longer sensed by, nor can it touch, the robots still inside.

Per robot: passed, time to pass, collisions with the arena (walls, frames, obstacles) and with other robots,
counted separately (a collision's ``other`` names what was touched: an arena element or ``robot_<i>``), and
L_f. Per team: whether every robot passed, the time until the last one passed, total collisions of each
kind and the robot-robot collisions per robot. :func:`team_metrics` turns a :class:`~.episode.RunResult` into
one JSON-able dict whose top-level keys are those of a single robot's run (``passed``: the whole team passed
every cycle; ``time_s``: each cycle until its last robot passed, summed; ``collisions``: the team's total;
``fitness``: the mean of the robots' L_f), so batch summaries read team rows as they read single-robot ones.
"""

from __future__ import annotations

import statistics
from typing import Any

from .episode import RunResult

__all__ = ["team_metrics", "team_label"]


def team_label(arbiter_ids: list[str]) -> str:
    """A team's readable name: ``4x idiotypic-v1`` for one arbiter, ``idiotypic-v1+subsumption-v0`` otherwise."""
    if len(set(arbiter_ids)) == 1:
        return f"{len(arbiter_ids)}x {arbiter_ids[0]}"
    return "+".join(arbiter_ids)


def _robot(run: RunResult, i: int) -> dict[str, Any]:
    m = run.robots[i].as_dict()
    robot = sum(c.robots[i].robot_collisions for c in run.cycles)
    return {**m, "wall_collisions": m["collisions"] - robot, "robot_collisions": robot}


def team_metrics(run: RunResult, arbiter_ids: list[str], time_limit: float) -> dict[str, Any]:
    """The figures of a team's run (module docstring); ``arbiter_ids`` names each robot's arbiter."""
    n = len(run.robots)
    if len(arbiter_ids) != n:
        raise ValueError(f"{len(arbiter_ids)} arbiter ids for a team of {n} robots")
    robots = [{"arbiter": arbiter_ids[i], **_robot(run, i)} for i in range(n)]
    per_cycle = []
    for c in run.cycles:
        everyone = all(m.passed for m in c.robots)
        row = {
            "passed": everyone,
            "time_s": round(max(m.time_s for m in c.robots), 3),  # until the last passed (or the limit)
            "collisions": sum(m.collisions for m in c.robots),
            "robot_collisions": sum(m.robot_collisions for m in c.robots),
            "robots_passed": sum(m.passed for m in c.robots),
        }
        row["wall_collisions"] = row["collisions"] - row["robot_collisions"]
        if c.cut and not everyone:
            row["cut"] = True
        per_cycle.append(row)
    ended = [c for c in per_cycle if not c.get("cut")]
    passes = sum(c["passed"] for c in ended)
    times = [c["time_s"] for c in ended if c["passed"]]
    collisions = sum(r["collisions"] for r in robots)
    robot_collisions = sum(r["robot_collisions"] for r in robots)
    return {
        "passed": bool(ended) and passes == len(ended),
        "time_s": round(sum(c["time_s"] for c in per_cycle), 3),
        "collisions": collisions,
        "path_m": round(sum(r["path_m"] for r in robots), 4),
        "fitness": statistics.fmean(r["fitness"] for r in robots),
        "stuck_s": round(sum(r["stuck_s"] for r in robots), 3),
        "cycles": len(ended),
        "passes": passes,
        "pass_rate": passes / len(ended) if ended else 0.0,
        "mean_pass_time_s": round(statistics.fmean(times), 3) if times else None,
        "per_cycle": per_cycle,
        "team": {
            "size": n,
            "arbiters": list(arbiter_ids),
            "label": team_label(list(arbiter_ids)),
            "all_passed": bool(ended) and passes == len(ended),
            "last_pass_s": round(sum(c["time_s"] for c in ended), 3) if ended and passes == len(ended) else None,
            "robots_passed": sum(r["passes"] for r in robots),
            "collisions": collisions,
            "wall_collisions": collisions - robot_collisions,
            "robot_collisions": robot_collisions,
            "robot_collisions_per_robot": robot_collisions / n,
            "time_limit_s": time_limit,
        },
        "robots": robots,
    }
