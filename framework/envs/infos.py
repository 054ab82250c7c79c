"""What the envs report per agent beside its observation: the keys of its info, its antigens' names (memoised),
and what an env tracks per robot within an episode."""

from __future__ import annotations

import numpy as np

from ..nav.antigens import N_ANTIGENS
from ..runner.simulation import antigen_names

__all__ = ["INFO_KEYS", "Episode", "antigen_names_of", "antigen_names_of_bytes"]

#: The keys of each agent's info, in order (:mod:`.pz_env`'s docstring says what each holds); a step's info adds
#: ``reward_parts``.
INFO_KEYS = ("collisions", "antigens", "behaviour", "passed", "active", "action_applied", "time")

_ANTIGEN_NAMES = antigen_names(np.ones(N_ANTIGENS))  # by index, as antigen_names gives them


class Episode:
    """What the env tracks per robot within an episode: collisions already rewarded, the true door distance
    (progress reward only), whether the last action ran."""

    def __init__(self, n: int) -> None:
        self.collisions = [0] * n
        self.distance = [0.0] * n
        self.applied: list[bool | None] = [None] * n


_NAMES_SEEN: dict[bytes, tuple[str, ...]] = {}  # antigen flags' bytes -> names (bounded: _remember)


def antigen_names_of(flags: np.ndarray) -> list[str]:
    """:func:`~immunav.framework.runner.simulation.antigen_names` of ``flags`` (a fresh list), memoised on the
    flags' bytes."""
    key = flags.tobytes()
    names = _NAMES_SEEN.get(key)
    if names is None:
        names = tuple(_ANTIGEN_NAMES[k] for k in np.flatnonzero(flags).tolist())
        _remember(key, names)
    return list(names)


def _remember(key: bytes, names: tuple[str, ...]) -> None:
    if len(_NAMES_SEEN) < 4096:  # bool flags have 2**9 patterns; flags of other values are not kept past this
        _NAMES_SEEN[key] = names


def antigen_names_of_bytes(key: bytes) -> list[str]:
    """:func:`antigen_names_of` of bool flags whose bytes (one per antigen) are ``key``."""
    names = _NAMES_SEEN.get(key)
    if names is None:
        names = tuple(_ANTIGEN_NAMES[k] for k, b in enumerate(key) if b)
        _remember(key, names)
    return list(names)
