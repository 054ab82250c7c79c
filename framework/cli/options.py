"""Options shared by the commands that run simulations (``run``, ``bench``) and turning them into objects.

Every number is parsed with its bounds (:func:`int_option`, :func:`float_option`, built on
:mod:`immunav.framework.validation`), so a bad value is one line and exit code 2. The upper bounds are there so
that a typo cannot ask for years of work or all the memory; they are listed in ``docs/batch.md``.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..nav.behaviours import BEHAVIOUR_SETS
from ..plugins.config import parse_options
from ..plugins.registry import arbiters, scenarios
from ..runner.simulation import SimConfig, Simulation
from ..sim.sensors import LaserSpec, SonarSpec
from ..sim.world import WorldConfig
from ..validation import MAX_SEED, InputError, bounded_int, check_seed, finite_float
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

MAX_CYCLES = 10_000  # cycles in one run (the longest measured learning run has 1,000)
MAX_SIM_S = 1_000_000.0  # simulated seconds: a time limit, a budget (the paper's limit is 1,000 s)
MAX_COUNT = 1_000_000  # episodes, seeds, generations, ...: any count of runs
MAX_LASER_BEAMS = 3601  # ten times the paper's 361
MAX_NOISE = 10.0  # a sensor's noise standard deviation, m
MAX_WHEEL_NOISE = 0.99  # the wheels' noise std, a fraction of the speed (WorldConfig takes [0, 1))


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


def bounded(
    convert: Callable[[str], float], minimum: float, below: str = "", maximum: float | None = None
) -> Callable[[str], Any]:
    """An argparse type: ``convert`` is ``int`` or ``float``; the value must be within [``minimum``, ``maximum``]
    (floats finite). ``below`` is kept for older callers; the message now always says the allowed range."""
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


def _behaviour_set(text: str) -> str:
    if text not in BEHAVIOUR_SETS:
        raise argparse.ArgumentTypeError(f"unknown behaviour set {text!r}; valid: {', '.join(BEHAVIOUR_SETS)}")
    return text


_behaviour_set.values = BEHAVIOUR_SETS  # type: ignore[attr-defined]  # for the fuzz strategies (immunav.framework.testing.strategies)


def add_world_arguments(ap: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """Behaviours, protocol, motion, sensing, noise and time limit: what :func:`sim_config_from_args` reads (run
    and bench)."""
    ap.add_argument(
        "--behaviours",
        type=_behaviour_set,
        default="primitive",
        metavar="SET",
        help="behaviour set: primitive (reach target steers by eq. 7, search turns on the spot) or "
        "assisted (the two are planners) (default: %(default)s)",
    )
    ap.add_argument(
        "--cycles",
        type=int_option(1, MAX_CYCLES),
        default=None,
        metavar="K",
        help=f"a run of K cycles (1 .. {MAX_CYCLES}), each from a fresh start pose, learning carried across "
        "(default: 1, or as many as --budget-s allows)",
    )
    ap.add_argument(
        "--budget-s",
        type=positive_float,
        default=None,
        metavar="T",
        help=f"end the run after T simulated seconds in all (the paper's fixed time; at most {MAX_SIM_S:g})",
    )
    ap.add_argument(
        "--motion",
        choices=["dynamic", "kinematic"],
        default="dynamic",
        help="wheel dynamics or kinematic unicycle motion (default: %(default)s)",
    )
    ap.add_argument(
        "--sensing",
        choices=["planar", "pybullet"],
        default="planar",
        help="planar ray caster or PyBullet rayTestBatch (default: %(default)s)",
    )
    ap.add_argument(
        "--laser-noise",
        type=non_negative_float,
        default=None,
        metavar="SIGMA",
        help=f"laser noise std, m, 0 .. {MAX_NOISE:g} (default: {LaserSpec().noise_std})",
    )
    ap.add_argument(
        "--sonar-noise",
        type=non_negative_float,
        default=None,
        metavar="SIGMA",
        help=f"sonar noise std, m, 0 .. {MAX_NOISE:g} (default: {SonarSpec().noise_std})",
    )
    ap.add_argument(
        "--wheel-noise",
        type=float_option(0.0, MAX_WHEEL_NOISE),
        default=None,
        metavar="FRACTION",
        help=f"wheel speed noise std as a fraction, 0 .. {MAX_WHEEL_NOISE:g} (default: {WorldConfig().wheel_noise})",
    )
    ap.add_argument(
        "--laser-beams",
        type=int_option(3, MAX_LASER_BEAMS),
        default=None,
        metavar="N",
        help=f"laser beams over its field of view, 3 .. {MAX_LASER_BEAMS} (default: {LaserSpec().beams}; the "
        "paper's is 361)",
    )
    ap.add_argument(
        "--time-limit",
        type=positive_float,
        default=None,
        metavar="S",
        help=f"one cycle's time limit, simulated seconds, > 0 and <= {MAX_SIM_S:g} (default: the scenario's; there is no unlimited)",
    )


def sim_config_from_args(a: argparse.Namespace) -> SimConfig:
    """A :class:`SimConfig` from the shared options; invalid values raise :class:`UsageError`."""
    try:
        laser, sonar = LaserSpec(), SonarSpec()
        if a.laser_noise is not None:
            laser = replace(laser, noise_std=a.laser_noise)
        if a.laser_beams is not None:
            laser = replace(laser, beams=a.laser_beams)
        if a.sonar_noise is not None:
            sonar = replace(sonar, noise_std=a.sonar_noise)
        world = WorldConfig(
            motion=a.motion,
            sensing=a.sensing,
            laser=laser,
            sonar=sonar,
            gui=getattr(a, "gui", False),
            **({"wheel_noise": a.wheel_noise} if a.wheel_noise is not None else {}),
        )
        return SimConfig(
            world=world,
            time_limit=a.time_limit,
            behaviour_set=a.behaviours,
            cycles=a.cycles,
            budget_s=a.budget_s,
        )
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
