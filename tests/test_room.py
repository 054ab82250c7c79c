"""The shared room description (RoomConfig) and impassable scenarios as errors: a door narrower than the robot
plus a margin is refused at creation, an arena whose starts cannot reach a goal at reset, and `immunav run`
says so in one line with exit code 2."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from immunav.framework import (
    Arena,
    Box,
    ConfigError,
    Rect,
    RobotSpec,
    RoomConfig,
    Scenario,
    ScenarioError,
    SimConfig,
    Simulation,
    WorldConfig,
    scenarios,
)
from immunav.framework.cli import main
from immunav.framework.plugins.scenario import DOOR_MARGIN_M, impassable, min_door_width

ROOMS = [i for i in scenarios().ids() if issubclass(scenarios().get(i).Config, RoomConfig)]


def test_min_door_width_is_the_diameter_plus_the_margin():
    assert min_door_width() == pytest.approx(2 * RobotSpec().radius + DOOR_MARGIN_M) == pytest.approx(0.14)


@pytest.mark.parametrize("scenario_id", ROOMS)
def test_every_room_refuses_a_door_narrower_than_the_robot_at_creation(scenario_id):
    with pytest.raises(ConfigError, match=r"door_width must be between 0\.14 m .*no robot can pass.*got 0\.1"):
        scenarios().create(scenario_id, {"door_width": "0.10"})


@pytest.mark.parametrize("scenario_id", ROOMS)
def test_every_room_tells_the_robots_the_width_it_is_built_with(scenario_id):
    scen = scenarios().create(scenario_id, {"door_width": "0.25"} if scenario_id != "swarm-v0" else {})
    arena = scen.make_arena(np.random.default_rng(0))
    assert scen.door_width == scen.config.door_width
    assert {w for _x, _y, w, _ in arena.doors} == {scen.door_width}
    for x, y, w, _ in arena.doors:  # the record is the opening: free for half its width around its centre
        assert arena.clearance(x, y) == pytest.approx(w / 2, abs=1e-9)


def test_a_config_without_a_door_tells_its_class_attribute_or_what_the_instance_sets():
    @dataclasses.dataclass(frozen=True)
    class Bare:
        pass

    class S(Scenario):
        Config = Bare
        told_door_width = 0.3

        def make_arena(self, rng):
            raise NotImplementedError

    s = S()
    assert s.door_width == 0.3
    s.door_width = 0.25
    assert s.door_width == 0.25 and S().door_width == 0.3


def test_doors_checked_along_their_wall_name_the_option():
    c = RoomConfig()
    c.check_doors({"a": -0.25, "b": 0.25})
    with pytest.raises(ValueError, match=r"a must be within ±0\.370 m .*got 0\.4"):
        c.check_doors({"a": 0.4})
    with pytest.raises(ValueError, match=r"b overlaps or touches a: a=0 and b=0\.1"):
        c.check_doors({"a": 0.0, "b": 0.1})
    with pytest.raises(ConfigError, match="door_offset must be within"):
        scenarios().create("one-door-v0", {"door_offset": "0.45"})
    with pytest.raises(ConfigError, match="overlaps or touches"):
        scenarios().create("two-door-v0", {"left_door_offset": "0.0", "right_door_offset": "0.1"})


def test_door_records_on_every_side_are_openings_of_the_walls():
    c = RoomConfig(width=1.2, depth=0.8)
    walls = c.walls({"north": [0.1], "south": [-0.2], "east": [0.05], "west": [0.0]})
    doors = [c.door(0.1, "north"), c.door(-0.2, "south"), c.door(0.05, "east"), c.door(0.0, "west")]
    arena = Arena(boxes=walls, start_regions=(Rect(-0.5, -0.3, 0.5, 0.3),), doors=tuple(doors))
    for x, y, w, _ in doors:
        assert arena.clearance(x, y) == pytest.approx(w / 2, abs=1e-9)
    assert [round(d[3], 6) for d in doors] == [round(v, 6) for v in (np.pi / 2, -np.pi / 2, 0.0, np.pi)]


class _CutOff(Scenario):
    """The paper's room with a wall across it: region B cannot reach the door."""

    Config = RoomConfig
    description = "a room cut in two"

    def make_arena(self, rng):
        c = self.config
        return Arena(
            boxes=(*c.walls({"north": [0.0]}), Box("across", 0.0, 0.1, 0.5, 0.01)),
            start_regions=(Rect(-0.5, -0.5, 0.5, 0.0),),
            goals=(Rect(-10.5, 0.52, 10.5, 10.52),),
            doors=(c.door(0.0),),
            bounds=Rect(-0.52, -0.52, 0.52, 1.02),
        )


def test_an_arena_whose_starts_cannot_reach_the_goal_is_refused_at_reset():
    sim = Simulation(_CutOff(), 1, SimConfig(world=WorldConfig(motion="kinematic")))
    try:
        with pytest.raises(ScenarioError, match=r"_CutOff \(seed 3\) is impassable .*cannot reach goal 0"):
            sim.reset(3)
    finally:
        sim.close()


def test_a_robot_wider_than_the_door_is_refused_at_reset():
    robot = dataclasses.replace(RobotSpec(), radius=0.11)
    sim = Simulation(
        scenarios().create("one-door-v0"), 1, SimConfig(world=WorldConfig(motion="kinematic", robot=robot))
    )
    try:
        with pytest.raises(
            ScenarioError, match=r"0\.22 m across: door 0 at \(0\.00, 0\.51\) is 0\.22 m wide, narrower"
        ):
            sim.reset(0)
    finally:
        sim.close()
    assert impassable(scenarios().create("one-door-v0").make_arena(np.random.default_rng(0)), 0.06) == []


def test_immunav_run_with_a_door_narrower_than_the_robot_exits_2_in_one_line(capsys):
    assert main(["run", "--scenario-opt", "door_width=0.10", "--time-limit", "5"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "door_width must be between 0.14 m" in err and "Traceback" not in err
