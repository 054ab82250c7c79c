"""Every registered plugin passes the conformance checks that ship in immunav.framework.testing; the checks
themselves catch the mistakes they are for."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from immunav.framework import (
    Arbiter,
    Arena,
    Rect,
    Scenario,
    SimConfig,
    Simulation,
    WorldConfig,
    arbiters,
    enclosure_walls,
    scenarios,
)
from immunav.framework.testing import ConformanceError, check_arbiter, check_scenario


@pytest.mark.parametrize("plugin_id", arbiters().ids())
def test_registered_arbiter_conforms(plugin_id):
    room = scenarios().create("one-door-v0")
    report = check_arbiter(arbiters().get(plugin_id), plugin_id=plugin_id, scenario=room, seconds=8.0)
    # the check went through the whole episode: as many decisions as the episode has, the same choices
    sim = Simulation(room, 1, SimConfig(world=WorldConfig(motion="kinematic"), time_limit=8.0))
    try:
        arb = arbiters().create(plugin_id)
        arb.setup(sim.arbiter_context)
        sim.reset(0)
        arb.reset(sim.arbiter_rng(0))
        choices = []
        while not sim.done():
            choices.append(int(arb.decide(sim.observation(0))))
            sim.step(behaviours={0: choices[-1]})
    finally:
        sim.close()
    assert report == {"decisions": len(choices), "behaviours_used": sorted(set(choices))}


@pytest.mark.parametrize("plugin_id", scenarios().ids())
def test_registered_scenario_conforms(plugin_id):
    report = check_scenario(scenarios().get(plugin_id), plugin_id=plugin_id)
    scen = scenarios().create(plugin_id)
    last = scen.make_arena(np.random.default_rng(2))  # the check's seeds are 0, 1, 2: it went through all three
    assert report == {
        "seeds": [0, 1, 2],
        "max_robots": scen.max_robots,
        "bodies": len(last.boxes) + len(last.cylinders),
    }


def test_no_registered_plugin_failed_to_load():
    assert [e.error for e in arbiters().errors() + scenarios().errors()] == []


# ---------------------------------------------------------------------------------------------- negative cases
class Forward(Arbiter):
    description = "forward"

    def decide(self, obs):
        return 3


class OutOfRange(Forward):
    def decide(self, obs):
        return 12


class ReturnsFloat(Forward):
    def decide(self, obs):
        return 3.0


class GlobalRandom(Forward):
    def decide(self, obs):
        return int(np.random.default_rng().integers(12))  # not the generator given to reset()


class Leaky(Forward):
    """Keeps state across episodes because it does not reset it."""

    count = 0

    def decide(self, obs):
        type(self).count += 1
        return 3 if type(self).count < 50 else 7


class BadTrace(Forward):
    def trace(self):
        return {"arr": np.zeros(2)}


class NoDescription(Forward):
    description = ""


@pytest.mark.parametrize(
    "cls, message",
    [
        (OutOfRange, "outside 0..11"),
        (ReturnsFloat, "must return an int"),
        (GlobalRandom, "diverge"),
        (Leaky, r"reset\(\) must clear"),
        (BadTrace, "JSON-serialisable"),
        (NoDescription, "description"),
    ],
    ids=lambda v: v if isinstance(v, str) else v.__name__,
)
def test_check_arbiter_catches(cls, message):
    with pytest.raises(ConformanceError, match=message):
        check_arbiter(cls, seconds=2.0)


def test_check_arbiter_checks_the_version_against_the_id():
    with pytest.raises(ConformanceError, match=r"the id says version 1 but Forward\.version is 0"):
        check_arbiter(Forward, plugin_id="forward-v1", seconds=1.0)
    assert check_arbiter(Forward(), plugin_id="forward-v0", seconds=1.0)["behaviours_used"] == [3]


@dataclass(frozen=True)
class RoomConfig:
    door_width: float = 0.22


class Room(Scenario):
    Config = RoomConfig
    description = "a test room"

    def __init__(self, config=None):
        super().__init__(config)
        self.door_width = 0.22

    def make_arena(self, rng):
        w = self.config.door_width
        return Arena(
            boxes=enclosure_walls(1.0, 1.0, doors={"north": [(0.0, w)]}),
            start_regions=(Rect(-0.5, -0.5, 0.5, 0.0),),
            goals=(Rect(-0.5, 0.52, 0.5, 1.0),),
            doors=((0.0, 0.51, w, np.pi / 2),),
            bounds=Rect(-0.52, -0.52, 0.52, 1.0),
        )


class NarrowDoor(Room):
    def make_arena(self, rng):
        return Room(RoomConfig(door_width=0.1)).make_arena(rng)


class Shuffled(Room):
    def make_arena(self, rng):
        arena = super().make_arena(rng)
        return Arena(
            arena.boxes,
            start_regions=(Rect(-0.5, -0.5, float(np.random.default_rng().uniform(0, 0.4)), 0.0),),
            goals=arena.goals,
            doors=arena.doors,
            bounds=arena.bounds,
        )


class Crowded(Room):
    max_robots = 500


def test_check_scenario_passes_a_good_room():
    assert check_scenario(Room, plugin_id="room-v0")["max_robots"] == 1


@pytest.mark.parametrize(
    "cls, message",
    [
        (NarrowDoor, "cannot reach goal 0"),
        (Shuffled, "two different arenas for seed 0"),
        (Crowded, "cannot start max_robots = 500 robots: Crowded: no room to start robot"),
    ],
    ids=lambda v: v if isinstance(v, str) else v.__name__,
)
def test_check_scenario_catches(cls, message):
    with pytest.raises(ConformanceError, match=message):
        check_scenario(cls, seeds=(0,))
