"""Options shared by the commands that run simulations (``run``, ``bench``) and turning them into objects.

Every number is parsed with its bounds (:func:`bounded`), so a bad value is one line and exit code 2.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from ..nav.behaviours import BEHAVIOUR_SETS
from ..plugins.config import parse_options
from ..plugins.registry import arbiters, scenarios
from ..runner.simulation import SimConfig, Simulation
from ..sim.sensors import LaserSpec, SonarSpec
from ..sim.world import WorldConfig
from . import UsageError

__all__ = [
    "bounded",
    "positive_int",
    "positive_float",
    "non_negative_float",
    "seed_number",
    "add_sim_arguments",
    "add_world_arguments",
    "sim_config_from_args",
    "make_plugins",
    "make_simulation",
    "split_specs",
]


def bounded(convert: Callable[[str], float], minimum: float, below: str) -> Callable[[str], Any]:
    """An argparse type: ``convert`` the text, refuse values under ``minimum`` with ``below`` (``{v}``: the text)."""
    noun = "whole number" if convert is int else "number"

    def parse(text: str):
        try:
            v = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a {noun}") from None
        if not minimum <= v < math.inf:  # also refuses NaN and infinity
            raise argparse.ArgumentTypeError(below.format(v=text))
        return v

    return parse


positive_int = bounded(int, 1, "must be >= 1, got {v}")
positive_float = bounded(float, 1e-300, "must be a finite number > 0, got {v}")
seed_number = bounded(int, 0, "seeds are >= 0, got {v}")
non_negative_float = bounded(float, 0.0, "must be a finite number >= 0, got {v}")  # public: bench uses it too


def add_sim_arguments(ap: argparse.ArgumentParser) -> None:
    """The options that choose a scenario, an arbiter and simulation settings (shared by run and bench)."""
    ap.add_argument("--scenario", default="one-door-v0", help="scenario id (default: %(default)s)")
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
        type=positive_int,
        default=None,
        metavar="K",
        help="a run of K cycles, each from a fresh start pose, learning carried across (default: 1, "
        "or as many as --budget-s allows)",
    )
    ap.add_argument(
        "--budget-s",
        type=positive_float,
        default=None,
        metavar="T",
        help="end the run after T simulated seconds in all (the paper's fixed time)",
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
        help=f"laser noise std, m (default: {LaserSpec().noise_std})",
    )
    ap.add_argument(
        "--sonar-noise",
        type=non_negative_float,
        default=None,
        metavar="SIGMA",
        help=f"sonar noise std, m (default: {SonarSpec().noise_std})",
    )
    ap.add_argument(
        "--wheel-noise",
        type=non_negative_float,
        default=None,
        metavar="FRACTION",
        help=f"wheel speed noise std as a fraction (default: {WorldConfig().wheel_noise})",
    )
    ap.add_argument(
        "--laser-beams",
        type=bounded(int, 3, "must be >= 3, got {v}"),
        default=None,
        metavar="N",
        help=f"laser beams over its field of view (default: {LaserSpec().beams}; the paper's is 361)",
    )
    ap.add_argument(
        "--time-limit",
        type=bounded(float, 1e-300, "must be a finite number of seconds > 0 (omit it for the scenario's), got {v}"),
        default=None,
        metavar="S",
        help="one cycle's time limit, simulated seconds > 0 (default: the scenario's; there is no unlimited)",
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
    except ValueError as exc:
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
