"""The settings of a :class:`~.simulation.SimConfig` that a user sets by name, read from the fields' own
metadata (:func:`~immunav.framework.validation.option`: name, help, bounds), so the command-line flags
(``--laser-noise``, ``--time-limit``, ...) and the flat keywords of :func:`sim_config` are one list, never
mapped by hand.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, replace
from functools import cache
from typing import Any

from ..errors import InputError
from ..validation import OptionSpec
from .simulation import SimConfig

__all__ = ["SimOption", "sim_options", "sim_config"]


@dataclass(frozen=True)
class SimOption:
    """One named setting: its :class:`~immunav.framework.validation.OptionSpec`, where it is in a SimConfig
    (``("world", "laser", "noise_std")``) and its default."""

    spec: OptionSpec
    path: tuple[str, ...]
    default: Any

    @property
    def keyword(self) -> str:
        return self.spec.keyword


def _walk(cls: type, prefix: tuple[str, ...]) -> list[SimOption]:
    out: list[SimOption] = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        hint = hints.get(f.name)
        if isinstance(hint, type) and dataclasses.is_dataclass(hint):
            out += _walk(hint, (*prefix, f.name))
        elif "option" in f.metadata:
            out.append(SimOption(f.metadata["option"], (*prefix, f.name), f.default))
    return out


@cache
def _options() -> tuple[SimOption, ...]:
    found = _walk(SimConfig, ())
    order = {"behaviours": 0, "cycles": 1, "budget-s": 2}  # the protocol first, as ``immunav run --help`` had it
    return tuple(sorted(found, key=lambda o: order.get(o.spec.name, 3)))


def sim_options() -> list[SimOption]:
    """Every named setting, in the order ``--help`` lists them."""
    return list(_options())


def _set(obj: Any, path: tuple[str, ...], value: Any) -> Any:
    if len(path) == 1:
        return replace(obj, **{path[0]: value})
    return replace(obj, **{path[0]: _set(getattr(obj, path[0]), path[1:], value)})


def sim_config(base: SimConfig | None = None, **overrides: Any) -> SimConfig:
    """``base`` (default: ``SimConfig()``) with the named settings of ``overrides`` (``laser_noise=0.02``,
    ``time_limit=40``, ``motion="kinematic"``, ``behaviours="assisted"``; :func:`sim_options` lists them, each
    checked against its bounds); a None value leaves a setting as it is. An unknown name or a bad value is an
    :class:`~immunav.framework.errors.InputError` naming it and what is allowed."""
    by_name = {o.keyword: o for o in _options()}
    unknown = sorted(set(overrides) - set(by_name))
    if unknown:
        raise InputError(f"no setting(s) {', '.join(unknown)}; valid: {', '.join(sorted(by_name))}")
    cfg = base or SimConfig()
    try:
        for name, value in overrides.items():
            if value is not None:
                cfg = _set(cfg, by_name[name].path, by_name[name].spec.check(value))
    except ValueError as exc:  # a setting the others do not allow (a budget under one control period)
        raise InputError(str(exc)) from None
    return cfg
