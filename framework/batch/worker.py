"""What a worker process does with a job: :func:`run_job`, for a single robot and a team alike."""

from __future__ import annotations

import platform
import time
from functools import cache
from importlib import metadata
from typing import Any

from ..plugins.registry import arbiters, scenarios
from ..runner.episode import RunResult, run_cycles
from ..runner.teams import team_metrics
from .jobs import JobConfig
from .sim_cache import cached_simulation

__all__ = ["run_job", "package_versions", "scenario_time_limit"]


@cache
def package_versions() -> dict[str, str]:
    """Versions of Python and of the packages that decide an episode's outcome, in this process."""
    out = {"python": platform.python_version()}
    names = ["immunav", "pybullet", "numpy", "numba"]
    try:
        names += sorted(
            {
                ep.dist.name
                for group in ("immunav.arbiters", "immunav.scenarios")
                for ep in metadata.entry_points(group=group)
                if ep.dist is not None
            }
            - set(names)
        )
    except Exception:  # pragma: no cover - broken metadata must not stop a batch
        pass
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def scenario_time_limit(scenario: str, options: dict[str, Any] | None = None) -> float:
    """One cycle's time limit of a scenario with these options."""
    return float(scenarios().create(scenario, options or {}).time_limit)


def run_job(job: dict[str, Any], reuse: bool = True) -> dict[str, Any]:
    """Run one job (a :meth:`~.jobs.Job.to_dict`) and return its metrics, wall time and this process's versions.

    A top-level function so worker processes and Ray tasks can import it. The arbiters and scenario are built
    fresh for every run (what an arbiter learns is carried across the cycles of its run, never into another
    run), the PyBullet client is reused (``reuse``, :func:`~.sim_cache.cached_simulation`; a run that raises
    drops it). A team's metrics are :func:`~immunav.framework.runner.teams.team_metrics`.
    """
    spec, seed = JobConfig.from_dict(job["config"]), int(job["seed"])
    arbs = [arbiters().create(m.id, m.options) for m in spec.members]
    drive: Any = arbs if spec.team else arbs[0]
    cfg = spec.sim_config()
    t0 = time.perf_counter()
    if reuse:
        with cached_simulation(spec.scenario.id, spec.scenario.options, spec.sim, spec.robots) as sim:
            res = run_cycles(sim.scenario, drive, seed, cfg, sim=sim)
            limit = sim.time_limit
    else:
        scen = scenarios().create(spec.scenario.id, spec.scenario.options)
        res = run_cycles(scen, drive, seed, cfg)
        limit = cfg.protocol.time_limit or scen.time_limit
    return {"metrics": _metrics(spec, res, limit), "wall_s": time.perf_counter() - t0, "versions": package_versions()}


def _metrics(spec: JobConfig, res: RunResult, time_limit: float) -> dict[str, Any]:
    if spec.team:
        metrics = team_metrics(res, [m.id for m in spec.members], time_limit)
        if any(res.arbiter_stats):
            metrics["arbiter_stats"] = res.arbiter_stats
        return metrics
    metrics = res.metrics.as_dict()
    if res.arbiter_stats[0]:
        metrics["arbiter_stats"] = res.arbiter_stats[0]
    return metrics
