"""Gymnasium and PettingZoo ids for every installed scenario, registered when ``immunav.framework`` is imported.

Each scenario id of the entry-point group ``immunav.scenarios`` (built-in or third-party) gets the id
``immunav/<CamelName>-v<N>``: ``one-door-v0`` is ``immunav/OneDoor-v0``, ``one-door-anywhere-v0`` is
``immunav/OneDoorAnywhere-v0``. In Gymnasium's registry it is the single-robot env
(:class:`~.gym_wrapper.SingleRobotEnv`); in PettingZoo's (``pettingzoo.make("parallel" | "aec", id)``, where the
installed PettingZoo has a registry) the multi-robot :func:`~.pz_env.parallel_env` and :func:`~.pz_env.env`.
Keyword arguments of ``make`` pass through to the env.

Gymnasium ≥ 1.0 and PettingZoo load no plugins, so the ids exist once ``immunav.framework`` has been imported
(by any ``import immunav.…``; it registers when Gymnasium/PettingZoo is imported, before or after, without
importing them itself), or, for Gymnasium, with the module prefix,
``gymnasium.make("immunav.framework:immunav/OneDoor-v0")``, in a fresh interpreter. PettingZoo has no such
prefix: ``pettingzoo.make`` finds the ids only after an ``import immunav.framework`` (or any ``immunav``
module), and PettingZoo offers no way for a package to register itself.

**Variants.** Each scenario also gets two ids with other defaults (the paper's ids are unchanged):

- ``immunav/<CamelName>Flat-v<N>``: ``action_mask=False``, so the observation is the flat ``Box`` (array
  clients and SB3's ``MlpPolicy``; masks through ``env.unwrapped.action_masks()``);
- ``immunav/<CamelName>RL-v<N>``: the learner's defaults of :data:`RL_DEFAULTS` (the progress reward, episodes
  of 100 s, normalised flat observations). Every keyword of ``make`` still overrides them.

``immunav/Scenario-v0`` (a scenario given as ``scenario=``) is a deprecated alias of the per-scenario ids: it
warns once and makes the same env.

Registering reads only the entry points' names: no scenario module is imported until an env is made (the entry
point is a string) or a spec's ``max_episode_steps`` is first read (the scenario's time limit over the default
control period; a ``config`` with another time limit or rate needs ``max_episode_steps=`` in ``make`` too).
"""

from __future__ import annotations

import logging
import math
import re
from typing import Any

from gymnasium.envs.registration import EnvSpec

from ..plugins.registry import PluginError, Registry, split_id
from ..plugins.registry import scenarios as _scenarios

__all__ = [
    "NAMESPACE",
    "VARIANTS",
    "RL_DEFAULTS",
    "env_id",
    "env_ids",
    "register_ids",
    "register_gymnasium",
    "register_pettingzoo",
    "ScenarioEnvSpec",
]

log = logging.getLogger(__name__)

NAMESPACE = "immunav"
GYM_ENTRY_POINT = "immunav.framework.envs.gym_wrapper:SingleRobotEnv"
PENALTY_ENTRY_POINT = "immunav.framework.envs.gym_wrapper:TruncationPenalty"
VECTOR_ENTRY_POINT = "immunav.framework.envs.vector:make_vector_env"
PENALTY: Any = None  # the WrapperSpec, made when Gymnasium is there
DEPRECATED_ENTRY_POINT = "immunav.framework.envs.gym_wrapper:deprecated_scenario_env"
DEPRECATED_ID = f"{NAMESPACE}/Scenario-v0"
RL_DEFAULTS: dict[str, Any] = {
    "reward": "progress",
    "max_episode_s": 100.0,
    "action_mask": False,
    "normalize_obs": True,
}
VARIANTS: dict[str, dict[str, Any]] = {"": {}, "Flat": {"action_mask": False}, "RL": RL_DEFAULTS}
PZ_ENTRY_POINTS = {"parallel": "immunav.framework.envs.pz_env:parallel_env", "aec": "immunav.framework.envs.pz_env:env"}


def env_id(scenario_id: str, variant: str = "") -> str:
    """The Gymnasium/PettingZoo id of a scenario id: ``"one-door-v0"`` -> ``"immunav/OneDoor-v0"`` (with
    ``variant="RL"``: ``"immunav/OneDoorRL-v0"``)."""
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {sorted(VARIANTS)}, got {variant!r}")
    name, version = split_id(scenario_id)
    camel = "".join(part[:1].upper() + part[1:] for part in re.split(r"[-_]+", name) if part)
    return f"{NAMESPACE}/{camel}{variant}-v{version}"


def env_ids(registry: Registry | None = None) -> dict[str, str]:
    """``{env id: scenario id}`` for every scenario of ``registry`` (default: the installed ones), sorted by
    env id. Two scenario ids that would share an env id keep the first (a warning names both)."""
    out: dict[str, str] = {}
    for sid in (registry or _scenarios()).ids():
        gid = env_id(sid)
        if gid in out:
            log.warning("scenarios %r and %r share the env id %r: keeping %r", out[gid], sid, gid, out[gid])
            continue
        out[gid] = sid
    return dict(sorted(out.items()))


def _default_steps(scenario_id: str, kwargs: dict[str, Any] | None = None) -> int | None:
    """The episode's limit in decisions at the default control rate (imports the scenario): the scenario's
    time limit, or the spec's ``max_episode_s``, over the decision period (``decision_hz``/``action_repeat``)."""
    from ..runner.simulation import SimConfig

    kwargs = kwargs or {}
    try:
        scen = _scenarios().create(scenario_id)
    except (PluginError, ValueError) as exc:
        log.warning("cannot read the time limit of scenario %r: %s", scenario_id, exc)
        return None
    limit = min(scen.time_limit, kwargs.get("max_episode_s") or math.inf)
    control_dt = SimConfig().world.control_dt
    period = (
        1.0 / kwargs["decision_hz"] if kwargs.get("decision_hz") else control_dt * (kwargs.get("action_repeat") or 1)
    )
    return math.ceil(limit / period - 1e-9)


class ScenarioEnvSpec(EnvSpec):
    """A Gymnasium ``EnvSpec`` whose ``max_episode_steps`` is read from its scenario when first asked for, so
    that registering imports no scenario plugin. Otherwise Gymnasium's own spec."""

    def __init__(self, *args: Any, scenario_id: str = "", **kwargs: Any) -> None:
        self._scenario_id = scenario_id or kwargs.get("kwargs", {}).get("scenario", "")
        self._steps: int | None = None
        self._resolved = False
        super().__init__(*args, **kwargs)

    @property
    def max_episode_steps(self) -> int | None:
        if not self._resolved:
            self._steps, self._resolved = _default_steps(self._scenario_id, self.kwargs), True
        return self._steps

    @max_episode_steps.setter
    def max_episode_steps(self, value: int | None) -> None:
        if value is not None:  # None (the dataclass default) leaves it to the scenario
            self._steps, self._resolved = value, True


def register_ids(registry: Registry | None = None) -> dict[str, str]:
    """Register every scenario's env id with Gymnasium and, where it has a registry, PettingZoo; returns
    :func:`env_ids`. Safe to call again (what is already registered for the same scenario is kept)."""
    ids = env_ids(registry)
    register_gymnasium(ids)
    register_pettingzoo(ids)
    return ids


def register_gymnasium(ids: dict[str, str]) -> None:
    """Put every variant of the scenarios ``ids`` (:func:`env_ids`) in Gymnasium's registry."""
    import gymnasium
    from gymnasium.envs.registration import WrapperSpec

    global PENALTY
    PENALTY = WrapperSpec("TruncationPenalty", PENALTY_ENTRY_POINT, {})
    for gid, sid in _all_ids(ids).items():
        kwargs = {"scenario": sid, **VARIANTS[_variant(gid, sid)]}
        old = gymnasium.registry.get(gid)
        if old is not None and old.entry_point == GYM_ENTRY_POINT and old.kwargs == kwargs:
            continue
        gymnasium.registry[gid] = ScenarioEnvSpec(
            id=gid,
            entry_point=GYM_ENTRY_POINT,
            vector_entry_point=VECTOR_ENTRY_POINT,
            kwargs=kwargs,
            scenario_id=sid,
        )
    if DEPRECATED_ID not in gymnasium.registry:
        gymnasium.register(DEPRECATED_ID, entry_point=DEPRECATED_ENTRY_POINT, max_episode_steps=None)


def _all_ids(ids: dict[str, str]) -> dict[str, str]:
    """``{env id: scenario id}`` of every variant of every scenario."""
    return {env_id(sid, v): sid for sid in ids.values() for v in VARIANTS}


def _variant(gid: str, sid: str) -> str:
    return next(v for v in VARIANTS if env_id(sid, v) == gid)


def register_pettingzoo(ids: dict[str, str]) -> None:
    """Put every variant of the scenarios ``ids`` in PettingZoo's registries, where it has them."""
    import pettingzoo

    register = getattr(pettingzoo, "register", None)
    if register is None:  # an older PettingZoo without a registry: its module factories are the documented way
        return
    registries = {"parallel": pettingzoo.parallel_registry, "aec": pettingzoo.aec_registry}
    for kind, entry in PZ_ENTRY_POINTS.items():
        for gid, sid in _all_ids(ids).items():
            kwargs = {"scenario": sid, **VARIANTS[_variant(gid, sid)]}
            old = registries[kind].get(gid)
            if old is not None and old.entry_point == entry and old.kwargs == kwargs:
                continue
            register(kind, gid, entry_point=entry, kwargs=kwargs)
