"""What one batch row is: a :class:`Job`, a :class:`JobConfig` (the scenario, one :class:`Member` per robot,
simulation settings and protocol) and a seed.

A job is one *run* of the paper's protocol (``SimConfig.protocol``: ``cycles`` / ``budget_s``; a single pass is a run of one
cycle), so the protocol is part of the configuration and of its key.

A job is plain JSON so it can travel to a worker process or a Ray task, be stored with its result, and be run
again later. Its identity is ``(config_key, seed)``, where ``config_key`` hashes the *resolved* configuration:
full plugin ids (``random`` -> ``random-v0``) and every option with its default filled in, so ``hold_s=1.0``
and no option at all are the same experiment.

The JSON of a configuration (:meth:`JobConfig.to_dict`): ``arbiter``, ``arbiter_options``,
``arbiter_defaults`` of the robots' arbiter, ``robots`` (N, 1 for one robot), the scenario's three fields and
``sim``; a team whose robots differ has ``arbiter`` ``"team"`` and ``team``, one ``[id, options, defaults]``
per robot. A single-robot row's configuration, and so its key, is the one it had before teams existed.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from dataclasses import dataclass
from functools import cached_property
from typing import Any

from ..plugins.config import ConfigError, parse_options
from ..runner.simulation import SimConfig
from .sim_json import canonical, current_sim_dict, legacy_sim_dict, sim_config_from_dict, sim_config_to_dict

__all__ = ["Job", "JobConfig", "Member", "parse_spec", "sim_label", "sim_config_to_dict", "sim_config_from_dict"]


def parse_spec(spec: str) -> tuple[str, dict[str, str]]:
    """``"id[:key=value,...]"`` (the form ``benchmarks/compare.py`` uses) into a name and its options."""
    name, _, opts = spec.strip().partition(":")
    if not name:
        raise ConfigError(f"empty plugin name in {spec!r}; expected id[:key=value,...]")
    return name, parse_options([o for o in opts.split(",") if o.strip()])


@dataclass(frozen=True)
class Member:
    """A plugin as a row records it: its full id, every option resolved, and the defaults of its options."""

    id: str
    options: dict[str, Any]
    defaults: dict[str, Any]

    @property
    def label(self) -> str:
        """The id plus the options that differ from the defaults, e.g. ``idiotypic-v1:idiotope=False``."""
        diff = [f"{k}={v}" for k, v in sorted(self.options.items()) if self.defaults.get(k, object()) != v]
        return self.id + (":" + ",".join(diff) if diff else "")


@dataclass(frozen=True)
class JobConfig:
    """One batch row's configuration: the scenario, the arbiter of each robot (one member: a single robot) and
    the :class:`SimConfig` as JSON (:func:`sim_config_to_dict`)."""

    scenario: Member
    members: tuple[Member, ...]
    sim: dict[str, Any]

    def __post_init__(self) -> None:
        if not self.members:
            raise ConfigError("a job needs at least one robot's arbiter")

    @property
    def robots(self) -> int:
        return len(self.members)

    @property
    def team(self) -> bool:
        return len(self.members) > 1

    @property
    def mixed(self) -> bool:
        """Robots with different arbiters or options."""
        return len({repr(m) for m in self.members}) > 1

    @property
    def arbiter_label(self) -> str:
        """``idiotypic-v1``, a uniform team ``4x idiotypic-v1``, a mixed one its members joined by ``+``."""
        if self.mixed:
            return "+".join(m.label for m in self.members)
        return ("" if not self.team else f"{self.robots}x ") + self.members[0].label

    def sim_config(self) -> SimConfig:
        return sim_config_from_dict(self.sim)

    def to_dict(self) -> dict[str, Any]:
        """The JSON a row stores and hashes (its layout: the module's docstring)."""
        if self.mixed:
            arbiter: dict[str, Any] = {"arbiter": "team", "arbiter_options": {}, "arbiter_defaults": {}}
            arbiter["team"] = [[m.id, m.options, m.defaults] for m in self.members]
        else:
            m = self.members[0]
            arbiter = {"arbiter": m.id, "arbiter_options": m.options, "arbiter_defaults": m.defaults}
        s = self.scenario
        return {
            **arbiter,
            "scenario": s.id,
            "scenario_options": s.options,
            "scenario_defaults": s.defaults,
            "sim": self.sim,
            "robots": self.robots,
        }

    @classmethod
    def from_dict(cls, c: dict[str, Any]) -> JobConfig:
        """Read a stored configuration (rows written before teams existed have no ``robots``: one robot)."""
        try:
            if "team" in c:
                members = tuple(Member(m[0], m[1], m[2]) for m in c["team"])
            else:
                one = Member(c["arbiter"], c["arbiter_options"], c.get("arbiter_defaults", {}))
                members = (one,) * int(c.get("robots", 1))
            scen = Member(c["scenario"], c["scenario_options"], c.get("scenario_defaults", {}))
            return cls(scen, members, current_sim_dict(c["sim"]))
        except (KeyError, IndexError, TypeError, ValueError) as exc:
            raise ConfigError(f"a job configuration that lacks or garbles a field: {exc!r}") from None


_KEYS: OrderedDict[int, tuple[dict[str, Any], str, str]] = OrderedDict()


def _hash(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def _in_current_form(config: dict[str, Any]) -> dict[str, Any]:
    sim = config.get("sim")
    current = current_sim_dict(sim) if isinstance(sim, dict) else sim
    return config if current is sim else {**config, "sim": current}


def _json_and_key(config: dict[str, Any]) -> tuple[str, str]:
    """The canonical JSON of a configuration and its key (of the configuration in today's form, so a row
    recorded in an earlier form has the key of the same experiment today), computed once for the jobs that
    share one (a batch's 100,000 seeds of one combination share one dict; configurations are never changed in
    place)."""
    hit = _KEYS.get(id(config))
    if hit is not None and hit[0] is config:
        return hit[1], hit[2]
    text = canonical(config)
    current = _in_current_form(config)
    key = _hash(text if current is config else canonical(current))
    _KEYS[id(config)] = (config, text, key)
    if len(_KEYS) > 256:
        _KEYS.popitem(last=False)
    return text, key


@dataclass(frozen=True)
class Job:
    """One run to do. ``config`` is the resolved configuration as JSON (:meth:`JobConfig.to_dict`), ``seed`` the
    run's seed; :attr:`spec` is the configuration typed."""

    config: dict[str, Any]
    seed: int

    @property
    def config_json(self) -> str:
        return _json_and_key(self.config)[0]

    @property
    def config_key(self) -> str:
        return _json_and_key(self.config)[1]

    @property
    def legacy_key(self) -> str:
        """The key this configuration had before SimConfig's groups (and with ``world.gui`` in it): what a
        results file written then holds, so it resumes (:meth:`~.store.ResultStore.missing`)."""
        current = _in_current_form(self.config)
        sim = current.get("sim")
        return _hash(canonical({**current, "sim": legacy_sim_dict(sim) if isinstance(sim, dict) else sim}))

    @cached_property
    def spec(self) -> JobConfig:
        return JobConfig.from_dict(self.config)

    @property
    def label(self) -> tuple[str, str, str]:
        """(arbiter, scenario, settings) as short readable names: ids plus the options that differ from defaults."""
        spec = self.spec
        return spec.arbiter_label, spec.scenario.label, sim_label(spec.sim)

    def to_dict(self) -> dict[str, Any]:
        return {"config": self.config, "seed": self.seed}


def sim_label(sim: dict[str, Any]) -> str:
    """The simulation settings that differ from :class:`SimConfig`'s defaults, e.g. ``motion=kinematic``."""
    diff: list[str] = []

    def walk(prefix: str, ours: dict[str, Any], base: dict[str, Any]) -> None:
        for k in sorted(ours):
            if isinstance(ours[k], dict) and isinstance(base.get(k), dict):
                walk(f"{prefix}{k}.", ours[k], base[k])
            elif base.get(k, object()) != ours[k]:
                diff.append(f"{prefix}{k}={ours[k]}")

    ours, base = (legacy_sim_dict(current_sim_dict(d)) for d in (sim, sim_config_to_dict(SimConfig())))
    walk("", ours, base)  # in the flat names of before, so a label is what it was
    return ",".join(d.removeprefix("world.") for d in diff) or "default"
