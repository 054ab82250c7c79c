"""Conformance checks that plugin authors run on their own arbiters and scenarios (as ``pettingzoo.test`` does).

    from immunav.framework.testing import check_arbiter, check_scenario

    def test_my_arbiter():
        check_arbiter(MyArbiter, plugin_id="my-arbiter-v0")

Each check raises :class:`ConformanceError` (an ``AssertionError``, so pytest shows it as a failure) naming the
plugin and what is wrong; it returns a small report dict when everything holds. The checks run short headless
episodes with kinematic motion, so each takes well under a second.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..errors import PluginFailure
from ..nav.behaviours import N_BEHAVIOURS
from ..plugins.arbiter import Arbiter
from ..plugins.config import ConfigError, make_config
from ..plugins.registry import PluginError, is_frozen_dataclass, split_id
from ..plugins.scenario import Scenario, ScenarioError
from ..runner.simulation import Protocol, SimConfig, Simulation
from ..sim.geometry import Arena, Rect, enclosure_walls, unreachable_stages
from ..sim.robot import RobotSpec
from ..sim.sensors import LaserSpec, SonarSpec
from ..sim.world import WorldConfig

__all__ = ["ConformanceError", "check_arbiter", "check_scenario"]


class ConformanceError(PluginFailure, AssertionError):
    """A plugin that breaks the arbiter or scenario contract."""


def _fail(who: str, what: str) -> None:
    raise ConformanceError(f"{who}: {what}")


def _check_class(who: str, cls: Any, base: type, plugin_id: str | None) -> None:
    if not (isinstance(cls, type) and issubclass(cls, base)):
        _fail(who, f"{cls!r} is not a subclass of {base.__module__}.{base.__name__}")
    if getattr(cls, "__abstractmethods__", None):
        _fail(who, f"does not implement {', '.join(sorted(cls.__abstractmethods__))}")
    config = cls.Config
    if not (dataclasses.is_dataclass(config) and isinstance(config, type) and is_frozen_dataclass(config)):
        _fail(who, f"Config must be a frozen dataclass, got {config!r}")
    try:
        config()
    except Exception as exc:
        _fail(who, f"Config() with the defaults fails: {type(exc).__name__}: {exc}")
    try:
        make_config(config, {"no_such_option_": 1}, owner=who)
    except ConfigError as exc:
        if "no_such_option_" not in str(exc):
            _fail(who, f"the error for an unknown option does not name it: {exc}")
    else:
        _fail(who, "an unknown option was accepted")
    if not (isinstance(cls.description, str) and cls.description.strip()):
        _fail(who, "needs a one-line `description` (shown by `immunav plugins`)")
    if "\n" in cls.description.strip():
        _fail(who, "`description` must be one line")
    if not (isinstance(cls.version, int) and cls.version >= 0):
        _fail(who, f"`version` must be an int >= 0, got {cls.version!r}")
    if plugin_id is not None:
        try:
            _name, version = split_id(plugin_id)
        except PluginError as exc:
            _fail(who, str(exc))
        if version != cls.version:
            _fail(who, f"the id says version {version} but {cls.__name__}.version is {cls.version}")


def _split(obj: Any, base: type) -> tuple[Any, Any]:
    """(class, instance) from a class or an instance."""
    if isinstance(obj, type):
        return obj, None
    if isinstance(obj, base):
        return type(obj), obj
    raise ConformanceError(f"{obj!r} is neither a {base.__name__} subclass nor an instance of one")


# ---------------------------------------------------------------------------------------------- arbiters
@dataclass(frozen=True)
class _ProbeConfig:
    pass


class _ProbeRoom(Scenario):
    """The paper's room (as ``one-door-v0``), private so that the framework imports no concrete scenario."""

    Config = _ProbeConfig
    description = "probe room"

    def make_arena(self, rng: np.random.Generator) -> Arena:
        walls = enclosure_walls(1.0, 1.0, doors={"north": [(0.0, 0.22)]})
        return Arena(
            boxes=walls,
            start_regions=(Rect(-0.5, -0.5, 0.5, 0.0),),
            goals=(Rect(-10.5, 0.52, 10.5, 10.52),),
            doors=((0.0, 0.51, 0.22, math.pi / 2),),
            bounds=Rect(-0.52, -0.52, 0.52, 1.02),
        )


def _sim_config(seconds: float, **world: Any) -> SimConfig:
    return SimConfig(world=WorldConfig(motion="kinematic", **world), protocol=Protocol(time_limit=seconds))


def _rollout(who: str, arb: Arbiter, sim: Simulation, seed: int) -> list[int]:
    """Run one episode by hand, checking every decision and trace; the choices made."""
    sim.reset(seed)
    arb.reset(sim.arbiter_rng(0))
    choices: list[int] = []
    while not sim.done():
        obs = sim.observation(0)
        c = arb.decide(obs)
        if isinstance(c, bool) or not isinstance(c, (int, np.integer)):
            _fail(who, f"decide() must return an int behaviour index, got {c!r} at t={obs.time:.1f} s")
        if not 0 <= int(c) < N_BEHAVIOURS:
            _fail(who, f"decide() returned {int(c)}, outside 0..{N_BEHAVIOURS - 1}, at t={obs.time:.1f} s")
        tr = arb.trace()
        if not isinstance(tr, dict) or not all(isinstance(k, str) for k in tr):
            _fail(who, f"trace() must return a dict with str keys, got {tr!r}")
        try:
            json.dumps(tr)
        except (TypeError, ValueError) as exc:
            _fail(who, f"trace() must be JSON-serialisable (it is written by --trace): {exc}")
        choices.append(int(c))
        sim.step(behaviours={0: int(c)})
    return choices


def check_arbiter(
    arbiter: type[Arbiter] | Arbiter,
    *,
    plugin_id: str | None = None,
    scenario: Scenario | None = None,
    seconds: float = 8.0,
    seed: int = 0,
) -> dict[str, Any]:
    """Check an arbiter class (or instance) against the contract of :class:`~.arbiter.Arbiter`.

    - it subclasses ``Arbiter`` and implements ``decide``; ``Config`` is a frozen dataclass whose defaults
      build and which rejects an unknown option by name; ``description`` is one line; ``version`` matches
      ``plugin_id``'s, when given;
    - over a ``seconds``-long episode of ``scenario`` (default: the paper's room), every decision is an int
      in 0..11 and every ``trace()`` a JSON-serialisable dict;
    - two episodes from one seed give the same decisions, both on a fresh instance and on the same instance
      reset (all randomness comes from the generator passed to ``reset``; state does not leak between episodes).

    Returns ``{"decisions": n, "behaviours_used": [...]}``.
    """
    cls, inst = _split(arbiter, Arbiter)
    who = f"arbiter {plugin_id or cls.__name__}"
    _check_class(who, cls, Arbiter, plugin_id)
    config = inst.config if inst is not None else cls.Config()
    scen = scenario or _ProbeRoom()
    sim = Simulation(scen, 1, _sim_config(seconds))
    try:
        first = _rollout(who, inst or cls(config), sim, seed)
        again = _rollout(who, cls(config), sim, seed)
        if first != again:
            k = (
                next(i for i, (a, b) in enumerate(zip(first, again)) if a != b)
                if first[: len(again)] != again[: len(first)]
                else min(len(first), len(again))
            )
            _fail(
                who,
                f"two episodes from seed {seed} diverge at decision {k}: is there randomness that does "
                f"not come from the generator given to reset()?",
            )
        reused = inst or cls(config)
        _rollout(who, reused, sim, seed + 1)
        if _rollout(who, reused, sim, seed) != first:
            _fail(
                who,
                "the same instance, reset, decides differently from a fresh one: reset() must clear the "
                "state of the previous episode",
            )
    finally:
        sim.close()
    return {"decisions": len(first), "behaviours_used": sorted(set(first))}


# ---------------------------------------------------------------------------------------------- scenarios
def _arena_problems(arena: Arena, scen: Scenario, radius: float) -> list[str]:
    out = []
    b = arena.bounds
    for r in arena.start_regions:
        if not (b.xmin <= r.xmin and r.xmax <= b.xmax and b.ymin <= r.ymin and r.ymax <= b.ymax):
            out.append(f"start region {r} is not inside the bounds {b}")
    if not arena.goals:
        out.append("the arena has no goal")
    if not arena.doors:
        out.append("the arena records no door (Arena.doors)")
    elif not any(abs(w - scen.door_width) < 1e-9 for _x, _y, w, _yaw in arena.doors):
        out.append(
            f"no recorded door has the scenario's door_width {scen.door_width} (the tracker looks for that width)"
        )
    for x, y, w, _yaw in arena.doors:
        if arena.clearance(x, y) < w / 2 - 1e-6:
            out.append(f"the door recorded at ({x:.3f}, {y:.3f}) is not an opening {w} m wide")
    return out + unreachable_stages(arena, radius, start_clearance=scen.start_clearance)


def check_scenario(
    scenario: type[Scenario] | Scenario,
    *,
    plugin_id: str | None = None,
    seeds: tuple[int, ...] = (0, 1, 2),
    robot: RobotSpec | None = None,
) -> dict[str, Any]:
    """Check a scenario class (or instance) against the contract of :class:`~.scenario.Scenario`.

    - class conventions as for arbiters (frozen ``Config``, one-line ``description``, ``version``), a
      positive ``time_limit``, ``max_robots`` >= 1, ``door_width`` > 0;
    - for each seed: ``make_arena`` gives an :class:`~.geometry.Arena` and the same one for the same seed; its
      start regions lie inside its bounds; it has a goal and records a door of ``door_width``, and each
      recorded door is an opening that wide; every place a robot may start is connected through free space
      to the goals in order (:func:`~.geometry.unreachable_stages`);
    - ``max_robots`` robots can be started, each clear of everything and of each other, the same for the same
      seed, and one more is refused with :class:`~.scenario.ScenarioError`;
    - the PyBullet bodies and the planar sensing geometry built from the arena agree: noise-free laser and
      sonar from ``rayTestBatch`` match the numpy ray caster's at every start pose, and no robot starts in
      contact.

    Returns ``{"seeds": [...], "max_robots": n, "bodies": m}``.
    """
    cls, inst = _split(scenario, Scenario)
    who = f"scenario {plugin_id or cls.__name__}"
    _check_class(who, cls, Scenario, plugin_id)
    scen = inst or cls()
    if not scen.time_limit > 0:
        _fail(who, f"time_limit must be > 0 s, got {scen.time_limit!r}")
    if not (isinstance(scen.max_robots, int) and scen.max_robots >= 1):
        _fail(who, f"max_robots must be an int >= 1, got {scen.max_robots!r}")
    if not scen.door_width > 0:
        _fail(who, f"door_width must be > 0, got {scen.door_width!r}")
    robot = robot or RobotSpec()
    bodies = 0
    for seed in seeds:
        arena = scen.make_arena(np.random.default_rng(seed))
        if not isinstance(arena, Arena):
            _fail(who, f"make_arena must return an Arena, got {type(arena).__name__}")
        if scen.make_arena(np.random.default_rng(seed)) != arena:
            _fail(who, f"make_arena gives two different arenas for seed {seed}: use only the rng it is given")
        problems = _arena_problems(arena, scen, robot.radius)
        if problems:
            _fail(who, f"seed {seed}: " + "; ".join(problems))
        bodies = len(arena.boxes) + len(arena.cylinders)
        _check_starts(who, scen, arena, seed, robot.radius)
    _check_bodies_match_sensing(who, scen, seeds[0], robot)
    return {"seeds": list(seeds), "max_robots": scen.max_robots, "bodies": bodies}


def _check_starts(who: str, scen: Scenario, arena: Arena, seed: int, r: float) -> None:
    """``max_robots`` robots start clear of everything and of each other, the same for one seed; one more is
    refused."""
    n = scen.max_robots
    try:
        poses = scen.starts(arena, np.random.default_rng(seed), n, r)
    except ScenarioError as exc:
        _fail(who, f"seed {seed}: cannot start max_robots = {n} robots: {exc}")
    if np.shape(poses) != (n, 3):
        _fail(who, f"sample_starts must return an ({n}, 3) array, got shape {np.shape(poses)}")
    if not np.array_equal(poses, scen.starts(arena, np.random.default_rng(seed), n, r)):
        _fail(who, f"start poses differ for one seed ({seed}): use only the rng given to sample_starts")
    for i, (x, y, _yaw) in enumerate(poses):
        if arena.clearance(x, y) < r:
            _fail(who, f"seed {seed}: robot {i} starts overlapping something at ({x:.3f}, {y:.3f})")
        for j in range(i):
            if math.hypot(x - poses[j][0], y - poses[j][1]) < 2 * r:
                _fail(who, f"seed {seed}: robots {j} and {i} start overlapping")
    try:
        scen.starts(arena, np.random.default_rng(seed), n + 1, r)
    except ScenarioError:
        pass
    else:
        _fail(who, f"starting {n + 1} robots (more than max_robots = {n}) was not refused")


def _check_bodies_match_sensing(who: str, scen: Scenario, seed: int, robot: RobotSpec) -> None:
    """Noise-free readings from PyBullet's bodies and from the planar caster agree at a start pose.

    One robot, so that only the arena is compared. A single beam that grazes a round body tangentially may
    disagree (PyBullet's collision margin makes curved shapes a hair larger); two adjacent beams may not.
    """
    quiet = dict(
        robot=robot,
        laser=replace(LaserSpec(), noise_std=0.0),
        sonar=replace(SonarSpec(), noise_std=0.0),
        wheel_noise=0.0,
    )
    readings = {}
    for sensing in ("planar", "pybullet"):
        sim = Simulation(scen, 1, _sim_config(1.0, sensing=sensing, **quiet))
        try:
            sim.reset(seed)
            obs = sim.observation(0)
            if obs.in_contact:
                _fail(who, f"seed {seed}: the robot starts in contact with something")
            readings[sensing] = (obs.readings.laser.copy(), obs.readings.sonar.copy())
        finally:
            sim.close()
    (lp, sp), (lb, sb) = readings["planar"], readings["pybullet"]
    bad = np.abs(lp - lb) > 0.01
    if bad[1:].__and__(bad[:-1]).any() or bad.sum() > 3 or (np.abs(sp - sb) > 0.01).any():
        k = int(np.flatnonzero(bad)[0]) if bad.any() else -1
        _fail(
            who,
            f"seed {seed}: the PyBullet bodies and the planar sensing geometry disagree on {int(bad.sum())} "
            f"laser beams (e.g. beam {k}: {lp[k]:.3f} m vs {lb[k]:.3f} m) or the sonar: build both from "
            f"the Arena description only",
        )
