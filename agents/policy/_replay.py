"""What the PPO checkpoints of :mod:`.ppo` and :mod:`.ppo_shared` share: the bound on the actions replayed, and a
batched observation as named arrays."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["MAX_REPLAY", "obs_parts"]

MAX_REPLAY = 1_000_000  # decisions replayed per arena (an episode is at most a few thousand)


def obs_parts(obs: Any, prefix: str = "") -> dict[str, np.ndarray]:
    """A batched observation (an array, or a dict of them for ``obs_type="dict"``) as named arrays."""
    if not isinstance(obs, dict):
        return {prefix or "obs": np.asarray(obs)}
    out: dict[str, np.ndarray] = {}
    for k, v in obs.items():
        out.update(obs_parts(v, f"{prefix}{k}/"))
    return {k.rstrip("/"): v for k, v in out.items()}
