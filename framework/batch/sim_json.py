"""A :class:`~immunav.framework.runner.simulation.SimConfig` as plain JSON and back, the form a batch records and
hashes into its keys (:mod:`.jobs`)."""

from __future__ import annotations

import dataclasses
import json
import typing
from typing import Any

from ..plugins.config import ConfigError, coerce_field
from ..runner.simulation import SimConfig
from ..validation import describe

__all__ = ["canonical", "sim_config_to_dict", "sim_config_from_dict"]


def canonical(obj: Any) -> str:
    """The one JSON text of ``obj``: sorted keys, no spaces (what keys are hashed from)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)


def sim_config_to_dict(cfg: SimConfig) -> dict[str, Any]:
    return json.loads(canonical(dataclasses.asdict(cfg)))


# What a SimConfig recorded before a field existed meant: the behaviour set was the assisted one, the door
# band had no bias term.
_LEGACY = {"behaviour_set": "assisted", "door_bias_k": 0.0}


def sim_config_from_dict(data: dict[str, Any], cls: type = SimConfig) -> Any:
    """Rebuild a (nested, frozen) dataclass from :func:`sim_config_to_dict`; unknown fields are an error.

    A :class:`SimConfig` recorded before a field existed gets the value that reproduces it (``_LEGACY``).
    """
    if cls is SimConfig:
        data = {**{k: v for k, v in _LEGACY.items() if k not in data}, **data}
    hints = typing.get_type_hints(cls)
    fields = {f.name for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - fields)
    if unknown:
        raise ConfigError(f"{cls.__name__} has no field(s) {', '.join(unknown)} (recorded by another version?)")
    values = {k: _field_value(cls, k, v, hints.get(k)) for k, v in data.items()}
    try:
        return cls(**values)
    except (TypeError, ValueError, AttributeError, ArithmeticError) as exc:
        raise ConfigError(f"a recorded {cls.__name__} that this immunav cannot run: {exc}") from None


def _field_value(cls: type, k: str, v: Any, hint: Any) -> Any:
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        if not isinstance(v, dict):
            raise ConfigError(f"{cls.__name__}.{k} must be an object of {hint.__name__} fields, got {describe(v)}")
        return sim_config_from_dict(v, hint)
    if typing.get_origin(hint) is tuple:
        if not isinstance(v, (list, tuple)) or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in v
        ):
            raise ConfigError(f"{cls.__name__}.{k} must be a list of numbers, got {describe(v)}")
        return tuple(v)
    return coerce_field(f"{cls.__name__}.{k}", v, hint)
