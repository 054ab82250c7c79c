"""Deprecated import path: the Gymnasium env is :mod:`immunav.framework.envs.gym_wrapper` (same names, and
``register_envs``, itself deprecated: the ids are registered on import)."""

from __future__ import annotations

from ._deprecation import warn_once
from .envs.gym_wrapper import *  # noqa: F403 - the same names, under the old path
from .envs.gym_wrapper import __all__ as _all
from .envs.gym_wrapper import register_envs

__all__ = [*_all, "register_envs"]

warn_once(
    "immunav.framework.gym_wrapper",
    "immunav.framework.gym_wrapper is deprecated: import immunav.framework.envs.gym_wrapper "
    "(or use immunav.framework.gym_env / gymnasium.make('immunav/OneDoor-v0'))",
)
