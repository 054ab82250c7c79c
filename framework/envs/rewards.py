"""The envs' reward options: the paper's fitness, a dense progress reward, and a MiniGrid-style success reward.

Each option is a weighted sum of *parts*, every part a measured quantity of the decision just taken times its
weight; ``info["reward_parts"]`` holds the weighted parts, which sum to the reward. Weights are per unit:

| part | what is measured (per decision) | unit |
|---|---|---|
| ``time`` | simulated time the robot spent in the arena | s |
| ``collision`` | new collisions | count |
| ``truncation`` | the episode was truncated before the robot passed | 0 / 1 |
| ``progress`` | decrease of the true distance from the robot to the nearest door's centre (0 once passed) | m |
| ``pass`` | the robot passed (left through the door) in this decision | 0 / 1 |
| ``success`` | on passing, ``1 − 0.9·t/T`` (t the time taken, T the episode's time limit) | 0 … 1 |

The defaults (:data:`DEFAULT_WEIGHTS`):

- ``"fitness"`` (the paper's eq. 1, the default of the paper's ids): ``time −0.001``, ``collision −0.5``,
  ``truncation −0.8``. A robot's return is −(L_t + L_c)/1000 = −1/(1000·L_f) when the episode ends at the
  scenario's limit, so returns rank runs as L_f does.
- ``"progress"`` (dense): ``progress 5``, ``pass 5``, ``collision −0.5``, ``time 0``, ``truncation 0``. The
  distance is **privileged information**: it is computed from the robot's true pose and the arena's door, which
  the robot does not sense (its observation has only the door it has recognised, if any), in the manner of
  VMAS's ``pos_shaping_factor``. A learner trained with it still acts on its own observation only. In a
  scenario with several doors it is the nearest one, which after a first door may be the one behind.
- ``"success"`` (MiniGrid-style, in [0, 1] per episode): ``success 1`` and every other weight 0.

``reward_weights`` replaces any of the option's weights (an unknown part is an error naming the valid ones);
any part may be given to any option, e.g. ``reward="success", reward_weights={"collision": -0.05}``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

__all__ = ["REWARDS", "PARTS", "DEFAULT_WEIGHTS", "RewardFunction", "reward_weights"]

REWARDS = ("fitness", "progress", "success")
PARTS = ("time", "collision", "truncation", "progress", "pass", "success")
DEFAULT_WEIGHTS: dict[str, dict[str, float]] = {
    "fitness": {"time": -0.001, "collision": -0.5, "truncation": -0.8},
    "progress": {"progress": 5.0, "pass": 5.0, "collision": -0.5, "time": 0.0, "truncation": 0.0},
    "success": {"success": 1.0},
}
_WEIGHT_MAX = 1e6  # a bound on any weight, so that a config file cannot ask for inf or NaN rewards


def reward_weights(reward: str, weights: Mapping[str, Any] | None = None) -> dict[str, float]:
    """The weights of reward option ``reward`` with ``weights`` replacing its defaults; checked."""
    if reward not in REWARDS:
        raise ValueError(f"reward must be one of {', '.join(map(repr, REWARDS))}, got {reward!r}")
    out = dict.fromkeys(PARTS, 0.0) | DEFAULT_WEIGHTS[reward]
    if weights is None:
        return out
    if not isinstance(weights, Mapping):
        raise TypeError(f"reward_weights must be a dict of part -> number, got {type(weights).__name__}")
    unknown = sorted(map(str, set(weights) - set(PARTS)))
    if unknown:
        raise ValueError(f"reward_weights has unknown part(s) {unknown}; valid: {', '.join(PARTS)}")
    for k, v in weights.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or abs(v) > _WEIGHT_MAX:
            raise ValueError(f"reward_weights[{k!r}] must be a finite number within ±{_WEIGHT_MAX:g}, got {v!r}")
        out[k] = float(v)
    return out


class RewardFunction:
    """The reward of one robot's decision from what was measured in it (:meth:`parts`); one per env."""

    def __init__(self, reward: str = "fitness", weights: Mapping[str, Any] | None = None) -> None:
        self.name = reward
        # read-only: the parts used, the memo of quiet decisions and the envs' truncation penalty are read from them
        # once (a changed weight is a new RewardFunction)
        self.weights: Mapping[str, float] = MappingProxyType(reward_weights(reward, weights))
        self._used = tuple(k for k in PARTS if self.weights[k] != 0.0)
        self._quiet: dict[float, tuple[dict[str, float], float]] = {}

    @property
    def needs_distance(self) -> bool:
        """Whether the progress part is weighted (the env then tracks each robot's true distance to a door)."""
        return "progress" in self._used

    def parts(
        self,
        *,
        time_s: float,
        collisions: int,
        truncated: bool,
        progress_m: float,
        passed: bool,
        pass_time_s: float | None,
        time_limit_s: float,
    ) -> dict[str, float]:
        """The weighted parts with a non-zero weight; their sum is the reward."""
        w, out = self.weights, {}
        for k in self._used:  # + 0.0: no -0.0 parts
            if k == "time":
                v = time_s
            elif k == "collision":
                v = float(collisions)
            elif k == "truncation":
                v = float(truncated)
            elif k == "progress":
                v = progress_m
            elif k == "pass":
                v = float(passed)
            else:  # success
                won = passed and pass_time_s is not None
                v = 1.0 - 0.9 * min(pass_time_s / time_limit_s, 1.0) if won else 0.0  # type: ignore[operator]
            out[k] = w[k] * v + 0.0
        return out

    def quiet(self, time_s: float) -> tuple[dict[str, float], float]:
        """``(parts, reward)`` of a decision of ``time_s`` seconds in which nothing happened: no new collision, no
        truncation, no pass, no progress measured. The values of :meth:`parts` and of their sum, memoised per
        ``time_s`` (the envs' common step), the parts in a fresh dict each call."""
        hit = self._quiet.get(time_s)
        if hit is None:
            if len(self._quiet) >= 64:  # a handful of decision lengths in practice; bounded all the same
                self._quiet.clear()
            parts = self.parts(
                time_s=time_s,
                collisions=0,
                truncated=False,
                progress_m=0.0,
                passed=False,
                pass_time_s=None,
                time_limit_s=math.inf,
            )
            hit = self._quiet[time_s] = (parts, float(sum(parts.values())))
        return dict(hit[0]), hit[1]

    def parts_going_on(self, time_s: np.ndarray, collisions: np.ndarray) -> dict[str, np.ndarray] | None:
        """:meth:`parts` of several decisions at once, each neither truncated nor passing, with ``time_s`` and
        ``collisions`` per decision: the same values, as arrays (the native vector env's common step). None when
        the progress part is weighted (it needs each robot's distance to a door)."""
        if "progress" in self._used:
            return None
        w, out = self.weights, {}
        zeros = np.zeros(len(time_s))
        for k in self._used:  # + 0.0: no -0.0 parts, as parts
            v = time_s if k == "time" else (collisions.astype(float) if k == "collision" else zeros)
            out[k] = w[k] * v + 0.0
        return out

    @staticmethod
    def total(parts: Mapping[str, float]) -> float:
        """The reward of ``parts`` (their sum, in :data:`PARTS` order)."""
        return float(sum(parts[k] for k in PARTS if k in parts))
