"""Planning a batch: every (arbiter or team, scenario, seed) as a :class:`~.jobs.Job`, every name and option
validated (and every setting tried on each scenario) before anything runs."""

from __future__ import annotations

import dataclasses
import json

from ..plugins.config import ConfigError
from ..plugins.registry import arbiters, scenarios
from ..runner.simulation import SimConfig, Simulation
from .jobs import Job, JobConfig, Member, parse_spec
from .sim_json import canonical, sim_config_to_dict

__all__ = ["plan_jobs"]


def _resolve(registry: object, spec: str) -> Member:
    """The full id, every option resolved, and the defaults; unknown names and options raise here."""
    name, opts = parse_spec(spec)
    plugin = registry.create(name, opts)  # type: ignore[attr-defined]  # validates name and options
    plugin_id = registry.resolve(name)  # type: ignore[attr-defined]
    resolved = json.loads(canonical(dataclasses.asdict(plugin.config)))
    defaults = json.loads(canonical(dataclasses.asdict(type(plugin.config)())))
    return Member(plugin_id, resolved, defaults)


def _check_runnable(scenario_specs: list[str], arbiter_specs: list[str], sizes: list[int], sim: SimConfig) -> None:
    """Settings a scenario cannot run (a laser too coarse for the antigens' sectors, more robots than it holds),
    an arbiter that cannot drive it: a :class:`ConfigError` now."""
    for spec in scenario_specs:
        try:
            ctxs = [Simulation(scenarios().create(*parse_spec(spec)), n, sim).arbiter_context for n in sizes]
        except ValueError as exc:
            raise ConfigError(f"cannot simulate {spec}: {exc}") from None
        for arb_spec in arbiter_specs:  # ctxs[0] connects nothing yet
            arbiters().create(*parse_spec(arb_spec)).setup(ctxs[0])


def plan_jobs(
    arbiter_specs: list[str],
    scenario_specs: list[str],
    seeds: list[int],
    sim: SimConfig | None = None,
    *,
    robots: int = 1,
    teams: list[list[str]] | None = None,
) -> list[Job]:
    """Every (arbiter, scenario, seed) as a :class:`Job`, in a stable order. Validates every name and option.

    ``robots`` > 1 makes each arbiter spec a team of that many robots; each of ``teams`` (one spec per robot)
    is one more team."""
    teams = teams or []
    if not (arbiter_specs or teams) or not scenario_specs:
        raise ConfigError("give at least one arbiter (or team) and one scenario")
    if not seeds:
        raise ConfigError("no seeds to run (--seeds must be >= 1)")
    sim = sim or SimConfig()
    simd = sim_config_to_dict(sim)
    rows = [(_resolve(arbiters(), s),) * robots for s in arbiter_specs]
    rows += [tuple(_resolve(arbiters(), s) for s in team) for team in teams]
    scens = [_resolve(scenarios(), s) for s in scenario_specs]
    sizes = sorted({robots if arbiter_specs else 1, *(len(t) for t in teams)})
    _check_runnable(scenario_specs, arbiter_specs + [s for team in teams for s in team], sizes, sim)
    jobs: list[Job] = []
    seen: set[tuple[str, int]] = set()
    for scen in scens:
        for members in rows:
            config = JobConfig(scen, members, simd).to_dict()
            for job in (Job(config, s) for s in seeds):
                if (job.config_key, job.seed) not in seen:  # the same spec given twice is one experiment
                    seen.add((job.config_key, job.seed))
                    jobs.append(job)
    return jobs
