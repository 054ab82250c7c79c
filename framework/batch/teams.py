"""Team rows of a batch (``immunav bench --robots N`` / ``--team a,b,c``): their configuration and running one.

A team row's configuration is a single-robot row's plus ``robots`` (N, which every row already records as 1)
and, for a mixed team, ``team``: one ``[arbiter id, resolved options, defaults]`` per robot (its ``arbiter``
is then ``"team"``). A single-robot row's configuration, and so its key, is unchanged: stores written before
teams existed resume as they were. The metrics are :func:`~immunav.framework.runner.teams.team_metrics`.
"""

from __future__ import annotations

import time
from typing import Any

__all__ = ["team_config", "team_label_of", "run_team_job"]


def team_config(members: list[tuple[str, dict[str, Any], dict[str, Any]]]) -> dict[str, Any]:
    """The arbiter part of a team row's configuration from each robot's (id, options, defaults)."""
    if len({repr(m) for m in members}) == 1:  # the same arbiter and options for every robot
        arb_id, opts, defaults = members[0]
        return {"arbiter": arb_id, "arbiter_options": opts, "arbiter_defaults": defaults, "robots": len(members)}
    return {
        "arbiter": "team",
        "arbiter_options": {},
        "arbiter_defaults": {},
        "robots": len(members),
        "team": [list(m) for m in members],
    }


def _members(c: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    if "team" in c:
        return [(m[0], m[1]) for m in c["team"]]
    return [(c["arbiter"], c["arbiter_options"])] * int(c.get("robots", 1))


def team_label_of(c: dict[str, Any], label: Any) -> str:
    """The arbiter column of a team row: ``4x idiotypic-v0``, or the members joined by ``+`` (with options)."""
    if "team" in c:
        return "+".join(label(m[0], m[1], m[2]) for m in c["team"])
    return f"{c.get('robots', 1)}x " + label(c["arbiter"], c["arbiter_options"], c.get("arbiter_defaults", {}))


def run_team_job(c: dict[str, Any], seed: int, reuse: bool = True) -> dict[str, Any]:
    """Run one team row; as :func:`~.jobs.run_job` returns."""
    from ..plugins.registry import arbiters, scenarios
    from ..runner.episode import run_cycles
    from ..runner.teams import team_metrics
    from .jobs import cached_simulation, package_versions, sim_config_from_dict

    members = _members(c)
    arbs = [arbiters().create(name, opts) for name, opts in members]
    cfg = sim_config_from_dict(c["sim"])
    t0 = time.perf_counter()
    if reuse:
        sim = cached_simulation(c["scenario"], c["scenario_options"], c["sim"], len(members))
        res = run_cycles(sim.scenario, arbs, seed, cfg, sim=sim)
        limit = sim.time_limit
    else:
        scen = scenarios().create(c["scenario"], c["scenario_options"])
        res = run_cycles(scen, arbs, seed, cfg)
        limit = cfg.time_limit or scen.time_limit
    metrics = team_metrics(res, [name for name, _ in members], limit)
    stats = [s for s in res.arbiter_stats if s]
    if stats:
        metrics["arbiter_stats"] = res.arbiter_stats
    return {"metrics": metrics, "wall_s": time.perf_counter() - t0, "versions": package_versions()}
