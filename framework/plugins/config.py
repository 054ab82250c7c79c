"""Plugin configuration: frozen dataclasses built from user options, with unknown keys and bad types rejected.

A float field takes only a finite number (``nan``, ``inf`` are refused here, before the plugin's own checks
could be fooled by them), an int field only a whole number (``3.7``, ``"3.0"`` and ``true`` are refused), a
bool field only a boolean word; the plugin's ``__post_init__`` then checks ranges.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

from ..validation import InputError, bounded_int, describe, finite_float

__all__ = ["make_config", "parse_options", "ConfigError", "coerce_field"]

T = TypeVar("T")


class ConfigError(InputError):
    """An option that a plugin's configuration does not accept."""


def parse_options(pairs: list[str] | None) -> dict[str, str]:
    """``["k=v", ...]`` (from the command line) into a dict; a pair without ``=`` is an error."""
    out: dict[str, str] = {}
    for pair in pairs or []:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"option {pair!r} is not of the form key=value")
        out[key.strip()] = value.strip()
    return out


def make_config(cls: type[T], options: Mapping[str, Any] | None, *, owner: str = "") -> T:
    """Build the frozen dataclass ``cls`` from ``options``; strings are converted to the field's type.

    An unknown key or a value of the wrong type raises :class:`ConfigError` naming the key, the bad value and
    what is allowed.
    """
    options = dict(options or {})
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls!r} is not a dataclass")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    where = f" for {owner}" if owner else ""
    unknown = sorted(set(options) - set(fields))
    if unknown:
        raise ConfigError(
            f"unknown option(s) {', '.join(unknown)}{where}; valid options: {', '.join(sorted(fields)) or '(none)'}"
        )
    hints = _hints(cls)
    values = {k: _coerce(k, v, hints.get(k, Any), where) for k, v in options.items()}
    try:
        return cls(**values)
    except (TypeError, ValueError, ArithmeticError) as exc:  # the plugin's own checks (__post_init__)
        raise ConfigError(f"bad option{where}: {exc}") from None


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    """``typing.get_type_hints(cls)``, once per class (it evaluates every annotation: ~0.2 ms)."""
    return typing.get_type_hints(cls)


def coerce_field(key: str, value: Any, hint: Any, where: str = "") -> Any:
    """``value`` for a field of type ``hint`` (int, float, bool, str, a Literal, Optional of one), converted
    from text as :func:`make_config` does; a :class:`ConfigError` naming ``key`` if it does not fit."""
    return _coerce(key, value, hint, where)


def _coerce(key: str, value: Any, hint: Any, where: str) -> Any:
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if hint is Any:
        return value
    if origin is typing.Union or (origin is not None and type(None) in args):
        non_none = [a for a in args if a is not type(None)]
        if value is None or (isinstance(value, str) and value.lower() == "none"):
            return None
        return _coerce(key, value, non_none[0], where)
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f"option {key}={describe(value)}{where} must be one of {', '.join(map(repr, args))}")
        return value
    if hint is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "1", "yes", "on", "false", "0", "no", "off"):
            return value.lower() in ("true", "1", "yes", "on")
        raise ConfigError(f"option {key}={describe(value)}{where} must be a boolean (true/false)")
    if hint is int:
        try:
            return bounded_int(value, "")
        except InputError:
            raise ConfigError(f"option {key}={describe(value)}{where} must be a whole number") from None
    if hint is float:
        try:
            return finite_float(value, "")
        except InputError as exc:
            kind = "a finite number" if "finite" in str(exc) else "a number"
            raise ConfigError(f"option {key}={describe(value)}{where} must be {kind}") from None
    if hint is str:
        if isinstance(value, os.PathLike):  # a path given from Python
            value = os.fspath(value)
        if not isinstance(value, str):
            raise ConfigError(f"option {key}={describe(value)}{where} must be a string")
        return value
    return value
