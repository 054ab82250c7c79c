"""``policy-v0``: a trained policy playing as an arbiter (:mod:`.arbiter`), and its numpy network (:mod:`.mlp`)."""

from __future__ import annotations

from .arbiter import SHIPPED_MODEL, SHIPPED_MODELS, PolicyArbiter, PolicyConfig, load_policy
from .mlp import FORMAT, MlpPolicy, PolicyFileError

__all__ = [
    "FORMAT",
    "SHIPPED_MODEL",
    "SHIPPED_MODELS",
    "MlpPolicy",
    "PolicyArbiter",
    "PolicyConfig",
    "PolicyFileError",
    "load_policy",
]
