"""Options shared by the commands that run simulations (``run``, ``bench``) and turning them into objects.

Every number is parsed with its bounds (:func:`int_option`, :func:`float_option`, built on
:mod:`immunav.framework.validation`), so a bad value is one line and exit code 2. The upper bounds are there so
that a typo cannot ask for years of work or all the memory (:mod:`immunav.framework.validation`); they are
listed in ``docs/cli.md`` (Bounds), which a test checks against the parsers. The simulation settings' flags are generated from :class:`SimConfig`'s fields
(:func:`add_world_arguments`).
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..plugins.config import parse_options
from ..plugins.registry import arbiters, scenarios
from ..runner.sim_options import SimOption, sim_config, sim_options
from ..runner.simulation import SimConfig, Simulation
from ..validation import (
    MAX_COUNT,
    MAX_CYCLES,
    MAX_LASER_BEAMS,
    MAX_NOISE,
    MAX_SEED,
    MAX_SIM_S,
    MAX_WHEEL_NOISE,
    InputError,
    OptionSpec,
    bounded_int,
    check_seed,
    finite_float,
)
from . import UsageError

__all__ = [
    "bounded",
    "int_option",
    "float_option",
    "positive_int",
    "positive_float",
    "non_negative_float",
    "seed_number",
    "file_path",
    "add_sim_arguments",
    "add_world_arguments",
    "sim_config_from_args",
    "make_plugins",
    "make_simulation",
    "split_specs",
    "MAX_CYCLES",
    "MAX_SIM_S",
    "MAX_COUNT",
    "MAX_LASER_BEAMS",
    "MAX_NOISE",
    "MAX_WHEEL_NOISE",
]


def int_option(minimum: int, maximum: int | None = None) -> Callable[[str], int]:
    """An argparse type: a whole number within [``minimum``, ``maximum``]."""

    def parse(text: str) -> int:
        try:
            return bounded_int(text, "the value", minimum=minimum, maximum=maximum)
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc).removeprefix("the value ")) from None

    parse.bounds = ("int", minimum, maximum)  # type: ignore[attr-defined]  # read by the fuzz strategies (immunav.framework.testing.strategies)
    return parse


def float_option(minimum: float, maximum: float | None = None, *, strict: bool = False) -> Callable[[str], float]:
    """An argparse type: a finite number within [``minimum``, ``maximum``] (``> minimum`` if ``strict``)."""

    def parse(text: str) -> float:
        try:
            return finite_float(text, "the value", minimum=minimum, maximum=maximum, strict_minimum=strict)
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc).removeprefix("the value ")) from None

    parse.bounds = ("float", minimum, maximum)  # type: ignore[attr-defined]
    return parse


def bounded(convert: Callable[[str], float], minimum: float, *, maximum: float | None = None) -> Callable[[str], Any]:
    """An argparse type: ``convert`` is ``int`` or ``float``; the value must be within [``minimum``, ``maximum``]
    (floats finite); the error says the allowed range."""
    if convert is int:
        return int_option(int(minimum), None if maximum is None else int(maximum))
    return float_option(minimum, maximum)


def file_path(text: str) -> Path:
    """An argparse type: a path that names a file (not empty, not ``.``, not ending in a separator)."""
    path = Path(text)
    if not text.strip() or text.endswith(("/", os.sep)) or path.name in ("", ".", ".."):
        raise argparse.ArgumentTypeError(f"must name a file, got {text!r}")
    return path


file_path.path = True  # type: ignore[attr-defined]  # for the fuzz strategies (immunav.framework.testing.strategies): a path option


def seed_number(text: str) -> int:
    """An argparse type: a seed, 0 .. 2^63 - 1."""
    try:
        return check_seed(text, "the value")
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("the value: ")) from None


seed_number.bounds = ("int", 0, MAX_SEED)  # type: ignore[attr-defined]
positive_int = int_option(1, MAX_COUNT)
positive_float = float_option(0.0, MAX_SIM_S, strict=True)
non_negative_float = float_option(0.0, MAX_NOISE)  # public: bench uses it too


def add_sim_arguments(ap: argparse.ArgumentParser) -> None:
    """The options that choose a scenario, an arbiter and simulation settings (shared by run and bench)."""
    ap.add_argument(
        "--scenario", default="one-door-v0", help="scenario id, or a scenario file (.yaml) (default: %(default)s)"
    )
    ap.add_argument("--arbiter", default="random", help="arbiter id (default: %(default)s)")
    ap.add_argument(
        "--scenario-opt", action="append", metavar="KEY=VALUE", default=[], help="set a scenario option (repeatable)"
    )
    ap.add_argument(
        "--arbiter-opt", action="append", metavar="KEY=VALUE", default=[], help="set an arbiter option (repeatable)"
    )
    add_world_arguments(ap)


def _choice(spec: OptionSpec) -> Callable[[str], str]:
    """An argparse type: one of ``spec.choices`` (the error says which are valid)."""

    def parse(text: str) -> str:
        try:
            return str(spec.check(text))
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    parse.values = spec.choices  # type: ignore[attr-defined]  # for the fuzz strategies (immunav.framework.testing)
    parse.__name__ = spec.keyword
    return parse


def _flag(ap: argparse.ArgumentParser | argparse._ArgumentGroup, opt: SimOption) -> None:
    spec = opt.spec
    if spec.kind == "choice":
        kind: Callable[[str], Any] = _choice(spec)
        default, shown = opt.default, " (default: %(default)s)"
    else:
        lo = spec.minimum or 0
        if spec.kind == "int":
            kind = int_option(int(lo), _int(spec.maximum))
        else:
            kind = float_option(lo, spec.maximum, strict=spec.strict)
        default, shown = None, "" if opt.default is None else f" (default: {opt.default:g})"
    metavar = spec.metavar or "{" + ",".join(spec.choices) + "}"
    ap.add_argument(f"--{spec.name}", type=kind, default=default, metavar=metavar, help=spec.help + shown)


def _int(x: float | None) -> int | None:
    return None if x is None else int(x)


def add_world_arguments(ap: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """Behaviours, protocol, motion, sensing, noise and time limit: one flag per named setting of
    :class:`SimConfig` (:func:`~immunav.framework.runner.sim_options.sim_options`, from the fields' metadata),
    what :func:`sim_config_from_args` reads (run, bench, train)."""
    for opt in sim_options():
        _flag(ap, opt)


def sim_config_from_args(a: argparse.Namespace) -> SimConfig:
    """A :class:`SimConfig` from the shared options; invalid values raise :class:`UsageError`."""
    try:
        cfg = sim_config(**{o.keyword: getattr(a, o.keyword) for o in sim_options()})
        return replace(cfg, world=replace(cfg.world, gui=getattr(a, "gui", False)))
    except (ValueError, TypeError) as exc:
        raise UsageError(str(exc)) from None


def make_plugins(a: argparse.Namespace) -> tuple[Any, Any]:
    """(scenario, arbiter) instances from the shared options."""
    scen = scenarios().create(a.scenario, parse_options(a.scenario_opt))
    arb = arbiters().create(a.arbiter, parse_options(a.arbiter_opt))
    return scen, arb


def make_simulation(scenario: Any, config: SimConfig, n_robots: int = 1) -> Simulation:
    """A :class:`Simulation`; settings it cannot run (say, a laser with no beam in a sector) are a usage error."""
    try:
        return Simulation(scenario, n_robots, config)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def split_specs(values: list[str]) -> list[str]:
    """``["idiotypic:idiotope=false,b=1,random"]`` -> ``["idiotypic:idiotope=false,b=1", "random"]``."""
    specs: list[str] = []
    for value in values:
        for piece in value.split(","):
            piece = piece.strip()
            if not piece:
                continue
            if "=" in piece and ":" not in piece and specs and ":" in specs[-1]:
                specs[-1] += "," + piece  # another option of the previous spec
            else:
                specs.append(piece)
    return specs
