"""What one batch row is: a :class:`Job` (arbiter, scenario, their options, simulation settings and protocol, seed).

A job is one *run* of the paper's protocol (``SimConfig.cycles`` / ``budget_s``; a single pass is a run of one
cycle), so the protocol is part of the configuration and of its key.

A job is plain JSON so it can travel to a worker process or a Ray task, be stored with its result, and be run
again later. Its identity is ``(config_key, seed)``, where ``config_key`` hashes the *resolved* configuration:
full plugin ids (``random`` -> ``random-v0``) and every option with its default filled in, so ``hold_s=1.0``
and no option at all are the same experiment.
"""

from __future__ import annotations

import atexit
import dataclasses
import hashlib
import json
import platform
import time
import typing
from collections import OrderedDict
from dataclasses import dataclass
from functools import cache
from importlib import metadata
from typing import Any

from ..plugins.config import ConfigError, coerce_field, parse_options
from ..plugins.registry import arbiters, scenarios
from ..runner.simulation import SimConfig, Simulation
from ..validation import describe

__all__ = [
    "Job",
    "plan_jobs",
    "parse_spec",
    "run_job",
    "sim_config_to_dict",
    "sim_config_from_dict",
    "package_versions",
    "scenario_time_limit",
    "cached_simulation",
]


def parse_spec(spec: str) -> tuple[str, dict[str, str]]:
    """``"id[:key=value,...]"`` (the form ``benchmarks/compare.py`` uses) into a name and its options."""
    name, _, opts = spec.strip().partition(":")
    if not name:
        raise ConfigError(f"empty plugin name in {spec!r}; expected id[:key=value,...]")
    return name, parse_options([o for o in opts.split(",") if o.strip()])


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)


_KEYS: OrderedDict[int, tuple[dict[str, Any], str, str]] = OrderedDict()


def _json_and_key(config: dict[str, Any]) -> tuple[str, str]:
    """The canonical JSON of a configuration and its key, computed once for the jobs that share one (a batch's
    100,000 seeds of one combination share one dict; configurations are never changed in place)."""
    hit = _KEYS.get(id(config))
    if hit is not None and hit[0] is config:
        return hit[1], hit[2]
    text = _canonical(config)
    key = hashlib.sha256(text.encode()).hexdigest()[:32]
    _KEYS[id(config)] = (config, text, key)
    if len(_KEYS) > 256:
        _KEYS.popitem(last=False)
    return text, key


@dataclass(frozen=True)
class Job:
    """One episode to run. ``config`` is the resolved configuration (JSON-able), ``seed`` the episode's seed."""

    config: dict[str, Any]
    seed: int

    @property
    def config_json(self) -> str:
        return _json_and_key(self.config)[0]

    @property
    def config_key(self) -> str:
        return _json_and_key(self.config)[1]

    @property
    def label(self) -> tuple[str, str, str]:
        """(arbiter, scenario, settings) as short readable names: ids plus the options that differ from defaults."""
        c = self.config
        if c.get("robots", 1) > 1:  # a team (batch/teams.py)
            from .teams import team_label_of

            return (
                team_label_of(c, _label),
                _label(c["scenario"], c["scenario_options"], c.get("scenario_defaults", {})),
                sim_label(c["sim"]),
            )
        return (
            _label(c["arbiter"], c["arbiter_options"], c.get("arbiter_defaults", {})),
            _label(c["scenario"], c["scenario_options"], c.get("scenario_defaults", {})),
            sim_label(c["sim"]),
        )

    def to_dict(self) -> dict[str, Any]:
        return {"config": self.config, "seed": self.seed}


def _label(plugin_id: str, options: dict[str, Any], defaults: dict[str, Any]) -> str:
    diff = [f"{k}={v}" for k, v in sorted(options.items()) if defaults.get(k, object()) != v]
    return plugin_id + (":" + ",".join(diff) if diff else "")


def sim_label(sim: dict[str, Any]) -> str:
    """The simulation settings that differ from :class:`SimConfig`'s defaults, e.g. ``motion=kinematic``."""
    diff: list[str] = []

    def walk(prefix: str, ours: dict[str, Any], base: dict[str, Any]) -> None:
        for k in sorted(ours):
            if isinstance(ours[k], dict) and isinstance(base.get(k), dict):
                walk(f"{prefix}{k}.", ours[k], base[k])
            elif base.get(k, object()) != ours[k]:
                diff.append(f"{prefix}{k}={ours[k]}")

    walk("", sim, sim_config_to_dict(SimConfig()))
    return ",".join(d.removeprefix("world.") for d in diff) or "default"


# ---------------------------------------------------------------------------------------------- SimConfig <-> JSON
def sim_config_to_dict(cfg: SimConfig) -> dict[str, Any]:
    return json.loads(_canonical(dataclasses.asdict(cfg)))


# What a SimConfig recorded before a field existed meant: the behaviour set was the assisted one, the door
# band had no bias term.
_LEGACY = {"behaviour_set": "assisted", "door_bias_k": 0.0}


def sim_config_from_dict(data: dict[str, Any], cls: type = SimConfig) -> Any:
    """Rebuild a (nested, frozen) dataclass from :func:`sim_config_to_dict`; unknown fields are an error.

    A :class:`SimConfig` recorded before a field existed gets the value that reproduces it (``_LEGACY``).
    """
    if cls is SimConfig:
        data = {**{k: v for k, v in _LEGACY.items() if k not in data}, **data}
    hints = typing.get_type_hints(cls)
    fields = {f.name for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - fields)
    if unknown:
        raise ConfigError(f"{cls.__name__} has no field(s) {', '.join(unknown)} (recorded by another version?)")
    values: dict[str, Any] = {}
    for k, v in data.items():
        hint = hints.get(k)
        if isinstance(hint, type) and dataclasses.is_dataclass(hint):
            if not isinstance(v, dict):
                raise ConfigError(f"{cls.__name__}.{k} must be an object of {hint.__name__} fields, got {describe(v)}")
            values[k] = sim_config_from_dict(v, hint)
        elif typing.get_origin(hint) is tuple:
            if not isinstance(v, (list, tuple)) or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) for x in v
            ):
                raise ConfigError(f"{cls.__name__}.{k} must be a list of numbers, got {describe(v)}")
            values[k] = tuple(v)
        else:
            values[k] = coerce_field(f"{cls.__name__}.{k}", v, hint)
    try:
        return cls(**values)
    except (TypeError, ValueError, AttributeError, ArithmeticError) as exc:
        raise ConfigError(f"a recorded {cls.__name__} that this immunav cannot run: {exc}") from None


# ---------------------------------------------------------------------------------------------- planning
def _resolve(registry: Any, spec: str) -> tuple[str, dict[str, Any], dict[str, Any]]:
    """(full id, every option resolved, the defaults); unknown names and options raise here, before any run."""
    name, opts = parse_spec(spec)
    plugin = registry.create(name, opts)  # validates name and options
    plugin_id = registry.resolve(name)
    resolved = json.loads(_canonical(dataclasses.asdict(plugin.config)))
    defaults = json.loads(_canonical(dataclasses.asdict(type(plugin.config)())))
    return plugin_id, resolved, defaults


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
    is one more team (:mod:`.teams`)."""
    teams = teams or []
    if not (arbiter_specs or teams) or not scenario_specs:
        raise ConfigError("give at least one arbiter (or team) and one scenario")
    if not seeds:
        raise ConfigError("no seeds to run (--seeds must be >= 1)")
    sim = sim or SimConfig()
    simd = sim_config_to_dict(sim)
    arbs = [_resolve(arbiters(), s) for s in arbiter_specs]
    team_members = [[_resolve(arbiters(), s) for s in team] for team in teams]
    scens = [_resolve(scenarios(), s) for s in scenario_specs]
    sizes = sorted({robots if arbiter_specs else 1, *(len(t) for t in teams)})
    for spec in scenario_specs:  # settings this scenario cannot run (a laser too coarse for the antigens' sectors)
        try:
            ctxs = [Simulation(scenarios().create(*parse_spec(spec)), n, sim).arbiter_context for n in sizes]
        except ValueError as exc:  # also more robots than the scenario holds
            raise ConfigError(f"cannot simulate {spec}: {exc}") from None
        ctx = ctxs[0]  # connects nothing yet
        for arb_spec in arbiter_specs + [s for team in teams for s in team]:  # one that cannot drive it
            arbiters().create(*parse_spec(arb_spec)).setup(ctx)
    jobs: list[Job] = []
    for scen_id, scen_opts, scen_def in scens:
        for arb_id, arb_opts, arb_def in arbs:
            config = {
                "arbiter": arb_id,
                "arbiter_options": arb_opts,
                "arbiter_defaults": arb_def,
                "scenario": scen_id,
                "scenario_options": scen_opts,
                "scenario_defaults": scen_def,
                "sim": simd,
                "robots": 1,
            }
            if robots > 1:
                from .teams import team_config

                config.update(team_config([(arb_id, arb_opts, arb_def)] * robots))
            jobs.extend(Job(config, s) for s in seeds)
        for members in team_members:
            from .teams import team_config

            config = {
                "scenario": scen_id,
                "scenario_options": scen_opts,
                "scenario_defaults": scen_def,
                "sim": simd,
                **team_config(members),
            }
            jobs.extend(Job(config, s) for s in seeds)
    seen: set[tuple[str, int]] = set()
    unique = []
    for j in jobs:  # the same spec given twice is one experiment
        if (j.config_key, j.seed) not in seen:
            seen.add((j.config_key, j.seed))
            unique.append(j)
    return unique


# ---------------------------------------------------------------------------------------------- running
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


_SIMS: dict[str, Simulation] = {}  # per worker process: one PyBullet client per (scenario, settings)


def _close_sims() -> None:
    for sim in _SIMS.values():
        sim.close()
    _SIMS.clear()


atexit.register(_close_sims)


def _drop_simulation(sim: Simulation) -> None:
    for key, cached in list(_SIMS.items()):
        if cached is sim:
            del _SIMS[key]
    try:
        sim.close()
    except Exception:  # a client already broken: nothing more to release
        pass


def scenario_time_limit(scenario: str, options: dict[str, Any] | None = None) -> float:
    """One cycle's time limit of a scenario with these options."""
    return float(scenarios().create(scenario, options or {}).time_limit)


def cached_simulation(
    scenario: str, scenario_options: dict[str, Any], sim: dict[str, Any], robots: int = 1
) -> Simulation:
    """This process's :class:`Simulation` for a (scenario, options, settings, robots), built on first use and
    kept: its PyBullet client is reused from run to run, since a world rebuilt from a seed is bit-identical
    (``docs/design.md``). For worker functions (:func:`run_job`, the offline trainer's evaluations)."""
    key = _canonical([scenario, scenario_options, sim, robots])
    found = _SIMS.get(key)
    if found is None:
        found = _SIMS[key] = Simulation(
            scenarios().create(scenario, scenario_options), robots, sim_config_from_dict(sim)
        )
    return found


def run_job(job: dict[str, Any], reuse: bool = True) -> dict[str, Any]:
    """Run one job (a :meth:`Job.to_dict`) and return its metrics, wall time and this process's versions.

    A top-level function so worker processes and Ray tasks can import it. The arbiter and scenario are built
    fresh for every run (what an arbiter learns is carried across the cycles of its run, never into another
    run), the PyBullet client is reused (``reuse``, :func:`cached_simulation`).
    """
    from ..runner.episode import run_cycles

    c, seed = job["config"], int(job["seed"])
    if c.get("robots", 1) > 1:  # a team row
        from .teams import run_team_job

        return run_team_job(c, seed, reuse)
    arb = arbiters().create(c["arbiter"], c["arbiter_options"])
    cfg = sim_config_from_dict(c["sim"])
    t0 = time.perf_counter()
    if reuse:
        sim = cached_simulation(c["scenario"], c["scenario_options"], c["sim"], c.get("robots", 1))
        try:
            res = run_cycles(sim.scenario, arb, seed, cfg, sim=sim)
        except BaseException:  # stopped half-way (an error, a timeout): the next run gets a fresh client
            _drop_simulation(sim)
            raise
    else:
        res = run_cycles(scenarios().create(c["scenario"], c["scenario_options"]), arb, seed, cfg)
    metrics = res.metrics.as_dict()
    if res.arbiter_stats[0]:
        metrics["arbiter_stats"] = res.arbiter_stats[0]
    return {"metrics": metrics, "wall_s": time.perf_counter() - t0, "versions": package_versions()}
