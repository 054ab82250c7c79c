"""Deprecated import path: the PettingZoo env is :mod:`immunav.framework.envs.pz_env` (same names)."""

from __future__ import annotations

from ._deprecation import warn_once
from .envs.pz_env import *  # noqa: F403 - the same names, under the old path
from .envs.pz_env import __all__  # noqa: F401

warn_once(
    "immunav.framework.pz_env",
    "immunav.framework.pz_env is deprecated: import immunav.framework.envs.pz_env (or use "
    "immunav.framework.parallel_env / pettingzoo.make('parallel', 'immunav/OneDoor-v0'))",
)
