"""The envs' actions checked: a behaviour index or two wheel speeds, refused with the agent's name when they are
not what the action space says (the ParallelEnv, the one-robot env and the vector env all check them here)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..nav.behaviours import N_BEHAVIOURS

__all__ = ["behaviour_action", "wheel_action"]


def behaviour_action(agent: str, act: Any) -> int:
    """A behaviour action as an int in 0..11; anything that is not an integer is refused, not truncated."""
    if type(act) is int and 0 <= act < N_BEHAVIOURS:  # the common case, at once (bool is not int here)
        return act
    arr = np.asarray(act) if not isinstance(act, (str, bytes)) else None
    if arr is None or arr.dtype.kind not in "iu" or arr.size != 1 or arr.ndim > 1:
        raise ValueError(
            f"behaviour action of {agent} must be an integer 0..{N_BEHAVIOURS - 1}, got {act!r} ({type(act).__name__})"
        )
    b = int(arr.reshape(()))
    if not 0 <= b < N_BEHAVIOURS:
        raise ValueError(f"behaviour action of {agent} must be in 0..{N_BEHAVIOURS - 1}, got {b}")
    return b


def wheel_action(agent: str, act: Any, vmax: float) -> np.ndarray:
    """Two wheel speeds as floats within ±``vmax`` (±inf clipped like any value beyond); NaN is refused."""
    try:
        arr = np.asarray(act, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"wheel action of {agent} must be two numbers (left, right), got {act!r}") from None
    if arr.shape != (2,):
        raise ValueError(f"wheel action of {agent} must be two numbers (left, right), got shape {arr.shape}")
    if np.isnan(arr).any():
        raise ValueError(f"wheel action of {agent} must not be NaN, got {arr.tolist()}")
    return np.clip(arr, -vmax, vmax)
