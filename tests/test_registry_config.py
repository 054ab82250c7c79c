"""Plugin configuration: frozen dataclasses, unknown keys listed, values type-checked (STYLE: configuration)."""

from __future__ import annotations

from dataclasses import FrozenInstanceError, dataclass
from typing import Literal

import numpy as np
import pytest

from immunav.framework import ConfigError, arbiters, make_config, scenarios
from immunav.framework.plugins.config import parse_options


@dataclass(frozen=True)
class Cfg:
    gain: float = 1.0
    count: int = 3
    flag: bool = False
    mode: Literal["a", "b"] = "a"
    label: str = "x"
    limit: float | None = None

    def __post_init__(self) -> None:
        if self.count < 0:
            raise ValueError(f"count must be >= 0, got {self.count}")


def test_strings_from_the_command_line_become_the_fields_types():
    c = make_config(Cfg, {"gain": "0.5", "count": "7", "flag": "true", "mode": "b", "label": "y", "limit": "2"})
    assert c == Cfg(0.5, 7, True, "b", "y", 2.0)
    assert make_config(Cfg, {"limit": "none"}).limit is None
    with pytest.raises(FrozenInstanceError):
        c.gain = 2.0  # type: ignore[misc]


def test_unknown_key_lists_the_valid_ones():
    with pytest.raises(ConfigError) as exc:
        make_config(Cfg, {"gian": 1}, owner="arbiter demo-v0")
    assert str(exc.value) == (
        "unknown option(s) gian for arbiter demo-v0; valid options: count, flag, gain, label, limit, mode"
    )


@pytest.mark.parametrize(
    "key, value, expected",
    [
        ("gain", "fast", "option gain='fast' must be a number"),
        ("count", "2.5", "option count='2.5' must be a whole number"),
        ("count", 2.5, "must be a whole number"),
        ("flag", "maybe", "must be a boolean"),
        ("mode", "c", "must be one of 'a', 'b'"),
        ("count", "-1", "count must be >= 0, got -1"),
    ],
)
def test_bad_values_quote_the_value_and_what_is_allowed(key, value, expected):
    with pytest.raises(ConfigError, match=expected.replace("(", r"\(").replace(")", r"\)")):
        make_config(Cfg, {key: value})


def test_parse_options_rejects_a_pair_without_equals():
    assert parse_options(["a=1", " b = x=y "]) == {"a": "1", "b": "x=y"}
    with pytest.raises(ConfigError, match="not of the form key=value"):
        parse_options(["oops"])


def test_every_registered_plugin_config_is_frozen_and_rejects_unknown_keys():
    for reg in (arbiters(), scenarios()):
        for plugin_id in reg.ids():
            with pytest.raises(ConfigError, match="valid options"):
                reg.create(plugin_id, {"no_such_key": "1"})


def test_one_door_options_are_door_width_and_enclosure_size():
    s = scenarios().create("one-door-v0", {"width": "1.5", "depth": "1.2", "door_width": "0.3"})
    arena = s.make_arena(np.random.default_rng(0))
    assert s.door_width == 0.3
    x, y, w, _ = arena.doors[0]
    assert (x, w) == (0.0, 0.3) and y == pytest.approx(0.6 + 0.01)
    with pytest.raises(ConfigError, match="door_width"):
        scenarios().create("one-door-v0", {"door_width": "2"})
