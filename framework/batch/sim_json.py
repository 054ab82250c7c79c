"""A :class:`~immunav.framework.runner.simulation.SimConfig` as plain JSON and back, the form a batch records and
hashes into its keys (:mod:`.jobs`).

The JSON has SimConfig's groups (``world``, ``behaviours``, ``antigens``, ``behaviour_set``, ``protocol``,
``door``) and leaves out what does not change a run (``world.gui``: how it is watched). Configurations
recorded before the groups existed had ``time_limit``, ``cycles``, ``budget_s``, ``door_tol``, ``door_bias_k``
and ``door_confirm`` at the top and ``world.gui`` in them: :func:`current_sim_dict` reads them in today's form
and :func:`legacy_sim_dict` gives a today's configuration in that form (the key it had then, so a results
file written before resumes, :meth:`~.jobs.Job.legacy_key`).
"""

from __future__ import annotations

import dataclasses
import json
import typing
from typing import Any

from ..plugins.config import ConfigError, coerce_field
from ..runner.simulation import FLAT_NAMES, SimConfig
from ..validation import describe

__all__ = ["canonical", "sim_config_to_dict", "sim_config_from_dict", "current_sim_dict", "legacy_sim_dict"]


def canonical(obj: Any) -> str:
    """The one JSON text of ``obj``: sorted keys, no spaces (what keys are hashed from)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)


def _recorded(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {
            f.name: _recorded(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.metadata.get("recorded", True)
        }
    return obj


def sim_config_to_dict(cfg: SimConfig) -> dict[str, Any]:
    """The recorded JSON of ``cfg`` (every field but those that do not change a run, such as ``world.gui``)."""
    return json.loads(canonical(_recorded(cfg)))


def current_sim_dict(data: dict[str, Any]) -> dict[str, Any]:
    """A recorded configuration in today's form: the flat names of before moved into their groups, a door band
    recorded before its bias term existed given none (``door.bias_k`` 0), ``world.gui`` left out. A dict
    already in today's form is returned as it is."""
    world = data.get("world")
    if not any(k in data for k in FLAT_NAMES) and not (isinstance(world, dict) and "gui" in world):
        return data
    out = {k: v for k, v in data.items() if k not in FLAT_NAMES}
    flat = any(k in data for k in FLAT_NAMES)
    for name, (group, attr) in FLAT_NAMES.items():
        if name in data:
            before = out.get(group)
            out[group] = {**(before if isinstance(before, dict) else {}), attr: data[name]}
    if flat and "door_bias_k" not in data:  # recorded before the bias term: none
        out["door"] = {**out.get("door", {}), "bias_k": 0.0}
    if isinstance(world, dict):
        out["world"] = {k: v for k, v in world.items() if k != "gui"}
    return out


def legacy_sim_dict(data: dict[str, Any]) -> dict[str, Any]:
    """Today's recorded configuration in the flat form of before the groups, ``world.gui`` false."""
    out = {k: v for k, v in data.items() if k not in ("protocol", "door")}
    for name, (group, attr) in FLAT_NAMES.items():
        values = data.get(group)
        out[name] = values.get(attr) if isinstance(values, dict) else None
    if isinstance(out.get("world"), dict):
        out["world"] = {**out["world"], "gui": False}
    return out


# What a SimConfig recorded before a field existed meant: the behaviour set was the assisted one.
_LEGACY = {"behaviour_set": "assisted"}


def sim_config_from_dict(data: dict[str, Any], cls: type = SimConfig) -> Any:
    """Rebuild a (nested, frozen) dataclass from :func:`sim_config_to_dict` (or a configuration recorded in an
    earlier form, :func:`current_sim_dict`); unknown fields are an error.

    A :class:`SimConfig` recorded before a field existed gets the value that reproduces it (``_LEGACY``).
    """
    if cls is SimConfig:
        if not isinstance(data, dict):
            raise ConfigError(f"a recorded SimConfig must be an object, got {describe(data)}")
        data = current_sim_dict(data)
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
