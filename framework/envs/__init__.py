"""The learner-facing envs: PettingZoo (:mod:`.pz_env`), Gymnasium (:mod:`.gym_wrapper`), the vector env
(:mod:`.vector`), ids (:mod:`.registration`), observations (:mod:`.spaces`), rewards (:mod:`.rewards`), starts (:mod:`.starts`) and the
Stable-Baselines3 adapter (:mod:`.sb3`). Names load on first use, so importing this package imports neither
Gymnasium, PettingZoo nor Stable-Baselines3.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "ImmunavParallelEnv",
    "SingleRobotEnv",
    "ImmunavVectorEnv",
    "TruncationPenalty",
    "parallel_env",
    "env",
    "raw_env",
    "gym_env",
    "ObservationEncoder",
    "RewardFunction",
    "EnvOptions",
    "SB3VecEnv",
    "make_sb3_vec",
    "env_id",
    "env_ids",
    "register_ids",
    "REWARDS",
    "DEFAULT_WEIGHTS",
    "RL_DEFAULTS",
]

_LAZY = {
    "ImmunavParallelEnv": ".pz_env",
    "parallel_env": ".pz_env",
    "env": ".pz_env",
    "raw_env": ".pz_env",
    "SingleRobotEnv": ".gym_wrapper",
    "gym_env": ".gym_wrapper",
    "TruncationPenalty": ".gym_wrapper",
    "ImmunavVectorEnv": ".vector",
    "ObservationEncoder": ".spaces",
    "RewardFunction": ".rewards",
    "REWARDS": ".rewards",
    "DEFAULT_WEIGHTS": ".rewards",
    "EnvOptions": ".options",
    "SB3VecEnv": ".sb3",
    "make_sb3_vec": ".sb3",
    "env_id": ".registration",
    "env_ids": ".registration",
    "register_ids": ".registration",
    "RL_DEFAULTS": ".registration",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
