"""The team options of ``immunav run`` and ``immunav bench`` (``--robots N``, ``--team a,b,c``) and running a
team from ``immunav run`` (:mod:`immunav.framework.runner.teams` has what a team is and what is measured)."""

from __future__ import annotations

import argparse
import json
import statistics
from typing import Any

from ..validation import MAX_ROBOTS
from . import UsageError
from .options import int_option, split_specs

__all__ = ["add_team_arguments", "team_requested", "team_specs", "run_team"]


def add_team_arguments(ap: argparse.ArgumentParser | argparse._ArgumentGroup, *, bench: bool = False) -> None:
    """``--robots N`` (the same arbiter for every robot) and ``--team SPECS`` (one arbiter per robot)."""
    ap.add_argument(
        "--robots",
        type=int_option(1, MAX_ROBOTS),
        default=1,
        metavar="N",
        help=("every --arbiters spec as a team of N robots" if bench else "N robots, each with --arbiter")
        + " in one arena (default: 1)",
    )
    ap.add_argument(
        "--team",
        action="append",
        default=[],
        metavar="SPECS",
        help="a team, one arbiter spec id[:key=value,...] per robot, comma-separated, e.g. "
        "idiotypic,idiotypic,subsumption,random"
        + (" (repeatable; with --team, --arbiters defaults to none)" if bench else " (instead of --arbiter)"),
    )


def team_requested(a: argparse.Namespace) -> bool:
    return a.robots > 1 or bool(a.team)


def team_specs(team: str) -> list[str]:
    """``"idiotypic:learn=true,subsumption"`` -> one spec per robot (options stay with their arbiter)."""
    specs = split_specs([team])
    if not specs:
        raise UsageError(f"--team {team!r} names no arbiter; give one spec per robot, comma-separated")
    return specs


def _team_of(a: argparse.Namespace) -> list[str]:
    if a.team:
        if len(a.team) > 1:
            raise UsageError("immunav run takes one --team (immunav bench takes several)")
        if a.robots > 1:
            raise UsageError("give --robots N (N robots of --arbiter) or --team SPECS (one per robot), not both")
        if a.arbiter_opt:
            raise UsageError("--arbiter-opt applies to --arbiter; with --team give options in the spec (id:key=value)")
        return team_specs(a.team[0])
    opts = ",".join(a.arbiter_opt)
    return [a.arbiter + (":" + opts if opts else "")] * a.robots


def run_team(a: argparse.Namespace) -> int:
    """``immunav run`` with ``--robots N`` or ``--team``: one line per robot and one for the team per run."""
    from ..batch.jobs import parse_spec
    from ..plugins.config import parse_options
    from ..plugins.registry import arbiters, scenarios
    from ..runner.teams import team_metrics
    from .options import make_simulation, sim_config_from_args
    from .seed_loop import each_run
    from .trace import TraceWriter, trace_header

    cfg = sim_config_from_args(a)
    specs = _team_of(a)
    parsed = [parse_spec(s) for s in specs]
    ids = [arbiters().resolve(name) for name, _ in parsed]
    scen = scenarios().create(a.scenario, parse_options(a.scenario_opt))
    sim = make_simulation(scen, cfg, len(specs))
    trace = TraceWriter(a.trace, trace_header(a, cfg, team=list(specs))) if a.trace else None
    results = []
    fresh = lambda i: [arbiters().create(name, opts) for name, opts in parsed]  # noqa: E731
    try:
        for seed, _, res in each_run(a, sim, cfg, fresh, f"team {','.join(specs)}", trace=trace):
            m = team_metrics(res, ids, sim.time_limit)
            row = {"scenario": a.scenario, "team": m["team"]["label"], "seed": seed, **m}
            results.append(m)
            print(json.dumps(row) if a.json else _format(row), flush=True)
        if trace:
            trace.commit()
    finally:
        sim.close()
        if trace:
            trace.discard()
    if a.episodes > 1:
        s = _summary(results)
        print(json.dumps({"summary": s}) if a.json else _format_summary(s))
    return 0


def _format(row: dict[str, Any]) -> str:
    lines = []
    for i, r in enumerate(row["robots"]):
        t = "-" if r["mean_pass_time_s"] is None else f"{r['mean_pass_time_s']:.1f} s"
        lines.append(
            f"seed {row['seed']:>4}  robot {i:<2} {r['arbiter']:<22} passes {r['passes']:>3}/{r['cycles']:<3} "
            f"time to pass {t:>8}  collisions wall {r['wall_collisions']:>3} robot {r['robot_collisions']:>3}  "
            f"L_f {r['fitness']:.3e}"
        )
    tm = row["team"]
    last = "-" if tm["last_pass_s"] is None else f"{tm['last_pass_s']:.1f} s"
    lines.append(
        f"seed {row['seed']:>4}  team     {tm['label']:<22} {'ALL PASSED' if tm['all_passed'] else 'NOT ALL':<10} "
        f"{tm['robots_passed']}/{tm['size'] * row['cycles']} passes, until the last {last}, collisions "
        f"wall {tm['wall_collisions']} robot {tm['robot_collisions']}"
    )
    return "\n".join(lines)


def _summary(results: list[dict[str, Any]]) -> dict[str, Any]:
    lasts = [m["team"]["last_pass_s"] for m in results if m["team"]["last_pass_s"] is not None]
    return {
        "runs": len(results),
        "all_passed_rate": sum(m["team"]["all_passed"] for m in results) / len(results),
        "mean_last_pass_s": statistics.fmean(lasts) if lasts else None,
        "robot_collisions_per_robot": statistics.fmean(m["team"]["robot_collisions_per_robot"] for m in results),
        "wall_collisions_per_run": statistics.fmean(m["team"]["wall_collisions"] for m in results),
        "mean_fitness": statistics.fmean(m["fitness"] for m in results),
    }


def _format_summary(s: dict[str, Any]) -> str:
    last = "-" if s["mean_last_pass_s"] is None else f"{s['mean_last_pass_s']:.1f} s"
    return (
        f"summary: {s['runs']} runs, the whole team passed in {100 * s['all_passed_rate']:.0f} %, mean time until "
        f"the last passed {last}, robot-robot collisions per robot {s['robot_collisions_per_robot']:.2f}, wall "
        f"collisions per run {s['wall_collisions_per_run']:.2f}, mean L_f {s['mean_fitness']:.3e}"
    )
