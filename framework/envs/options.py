"""The envs' keyword options, checked once: :class:`EnvOptions`, and the :class:`~.simulation.SimConfig` they give.

Every option is a keyword of :class:`~.pz_env.ImmunavParallelEnv`, of ``gym_env`` and of ``gymnasium.make`` /
``pettingzoo.make``; ``docs/envs.md`` lists them with their defaults. A bad value is a ``ValueError`` that
quotes it and says what is allowed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from ..runner.simulation import SimConfig
from .rewards import REWARDS, reward_weights
from .spaces import OBS_TYPES
from .starts import check_start

__all__ = ["EnvOptions", "FINISHED", "ACTION_TYPES", "sim_config", "action_repeat_for"]

FINISHED = ("remove", "keep")
ACTION_TYPES = ("behaviour", "wheels")


def _whole(name: str, value: Any, low: int = 1) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{name} must be a whole number >= {low}, got {value!r}")
    return int(value)


def _seconds(name: str, value: Any) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < math.inf:
        raise ValueError(f"{name} must be a finite number of seconds > 0, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class EnvOptions:
    """What a learner chooses about an env (beyond the scenario, the robots and the simulation's config)."""

    action_type: str = "behaviour"
    obs_type: str = "flat"
    action_mask: bool | None = None  # None: on for behaviour actions
    finished: str = "remove"
    max_cycles: int | None = None  # decisions per episode
    max_episode_s: float | None = None  # simulated seconds per episode (at most the scenario's limit)
    reward: str = "fitness"
    reward_weights: Mapping[str, float] | None = None
    decision_hz: float | None = None
    action_repeat: int | None = None
    start: Any = None
    normalize_obs: bool = False
    normalize_actions: bool = False
    weights: dict[str, float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.action_type not in ACTION_TYPES:
            raise ValueError(f"action_type must be 'behaviour' or 'wheels', got {self.action_type!r}")
        if self.obs_type not in OBS_TYPES:
            raise ValueError(f"obs_type must be 'flat' or 'dict', got {self.obs_type!r}")
        if self.finished not in FINISHED:
            raise ValueError(f"finished must be 'remove' or 'keep', got {self.finished!r}")
        mask = self.action_type == "behaviour" if self.action_mask is None else bool(self.action_mask)
        if mask and self.action_type != "behaviour":
            raise ValueError("action_mask=True needs action_type='behaviour' (wheel speeds are never masked)")
        if self.normalize_actions and self.action_type != "wheels":
            raise ValueError("normalize_actions=True needs action_type='wheels' (behaviours are discrete)")
        object.__setattr__(self, "action_mask", mask)
        object.__setattr__(self, "max_cycles", _whole("max_cycles", self.max_cycles))
        object.__setattr__(self, "action_repeat", _whole("action_repeat", self.action_repeat))
        object.__setattr__(self, "max_episode_s", _seconds("max_episode_s", self.max_episode_s))
        hz = self.decision_hz
        if hz is not None and (isinstance(hz, bool) or not isinstance(hz, (int, float)) or not 0 < hz < math.inf):
            raise ValueError(f"decision_hz must be a finite number of decisions per second > 0, got {hz!r}")
        if self.decision_hz is not None and self.action_repeat is not None:
            raise ValueError(
                f"give decision_hz or action_repeat, not both (got {self.decision_hz!r} and {self.action_repeat!r})"
            )
        if self.reward not in REWARDS:
            raise ValueError(f"reward must be one of {', '.join(map(repr, REWARDS))}, got {self.reward!r}")
        object.__setattr__(self, "weights", reward_weights(self.reward, self.reward_weights))
        object.__setattr__(self, "start", check_start(self.start))


def sim_config(config: SimConfig | None, motion: str | None, gui: bool) -> SimConfig:
    """The simulation's config: ``config`` (default ``SimConfig()``) with the ``motion`` and GUI overrides."""
    if config is not None and not isinstance(config, SimConfig):
        raise TypeError(f"config must be a SimConfig, got {type(config).__name__}")
    cfg = config or SimConfig()
    if motion is not None:
        cfg = replace(cfg, world=replace(cfg.world, motion=motion))  # type: ignore[arg-type]  # checked by WorldConfig
    if gui:
        cfg = replace(cfg, world=replace(cfg.world, gui=True))
    return cfg


def action_repeat_for(opts: EnvOptions, control_hz: float) -> int:
    """Control periods per decision: ``action_repeat``, or the control rate over ``decision_hz`` (a whole
    number, checked), or 1."""
    if opts.action_repeat is not None:
        return opts.action_repeat
    if opts.decision_hz is None:
        return 1
    ratio = control_hz / opts.decision_hz
    k = round(ratio)
    if k < 1 or abs(ratio - k) > 1e-9 * ratio:
        raise ValueError(
            f"decision_hz must divide the control rate ({control_hz:g} Hz) a whole number of times, "
            f"got {opts.decision_hz:g} (e.g. {', '.join(f'{control_hz / n:g}' for n in (1, 2, 5, 10))})"
        )
    return k


def sim_keywords() -> frozenset[str]:
    """The simulation's named settings an env takes as keywords (``laser_noise=0.02``, ``time_limit=40``, ...):
    the command line's flags, from the fields' own metadata (:func:`~immunav.framework.runner.sim_options.
    sim_options`), less the run protocol (``cycles``, ``budget_s``: an env's episodes are set by ``max_cycles``
    and ``max_episode_s``) and ``motion`` (a keyword of its own)."""
    from ..runner.sim_options import sim_options

    return frozenset(o.keyword for o in sim_options()) - {"cycles", "budget_s", "motion"}


def with_settings(cfg: SimConfig, settings: dict[str, Any]) -> SimConfig:
    """``cfg`` with the named settings, each checked against its bounds (a bad one is a ``ValueError`` naming it)."""
    if not settings:
        return cfg
    from ..errors import InputError
    from ..runner.sim_options import sim_config as named

    try:
        return named(cfg, **settings)
    except InputError as exc:
        raise ValueError(str(exc)) from None


def env_options(options: dict[str, Any]) -> EnvOptions:
    """The learner's keyword options as :class:`EnvOptions`; an unknown one is an error listing all."""
    valid = [f for f in EnvOptions.__dataclass_fields__ if f != "weights"]
    unknown = sorted(set(options) - set(valid))
    if unknown:
        raise TypeError(
            f"unknown env option(s) {unknown}; valid: scenario_options, config, motion, render_size, {', '.join(valid)}"
            f"; the simulation's settings {', '.join(sorted(sim_keywords()))}"
        )
    return EnvOptions(**options)
