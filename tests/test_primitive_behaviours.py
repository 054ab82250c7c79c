"""The primitive set's reach target (steers by the paper's μ, eq. 7) and search (a full turn on the spot)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from immunav.framework import Behaviour, LaserSpec, SimConfig, Simulation, SonarSpec, WorldConfig, scenarios


@pytest.fixture
def sim():
    cfg = SimConfig(world=WorldConfig(wheel_noise=0.0, laser=LaserSpec(noise_std=0.0), sonar=SonarSpec(noise_std=0.0)))
    s = Simulation(scenarios().create("one-door-v0"), 1, cfg)
    s.reset(0)
    yield s
    s.close()


def _bearing_to_door(pose) -> float:
    return math.remainder(math.atan2(0.5 - pose[1], 0.0 - pose[0]) - pose[2], 2 * math.pi)


@pytest.mark.parametrize("x,yaw", [(-0.3, math.radians(80)), (0.3, math.radians(100))], ids=["door-right", "door-left"])
def test_reach_target_turns_towards_the_door_while_driving(sim, x, yaw):
    sim.place(np.array([[x, -0.2, yaw]]))
    start = sim.world.robots[0].pose.copy()
    b0 = _bearing_to_door(start)
    for _ in range(15):
        sim.step(behaviours={0: int(Behaviour.REACH_TARGET)})
    end = sim.world.robots[0].pose.copy()
    assert sim.observations[0].door is not None  # the door was recognised on the way
    assert abs(_bearing_to_door(end)) < 0.3 * abs(b0)  # now heading (nearly) at the door
    assert math.copysign(1, math.remainder(end[2] - start[2], 2 * math.pi)) == math.copysign(1, b0)  # its way
    assert end[1] - start[1] > 0.15  # and it drove forward meanwhile


def test_reach_target_without_a_door_drives_straight(sim):
    sim.place(np.array([[0.0, -0.2, -math.pi / 2]]))  # facing the south wall: no door in view
    start = sim.world.robots[0].pose.copy()
    for _ in range(5):
        sim.step(behaviours={0: int(Behaviour.REACH_TARGET)})
        assert sim.observations[0].door is None
    end = sim.world.robots[0].pose.copy()
    assert abs(math.remainder(end[2] - start[2], 2 * math.pi)) < math.radians(1)
    assert start[1] - end[1] == pytest.approx(0.15 * 0.5, rel=0.15)  # 0.15 m/s for 0.5 s


def _search(sim, steps: int = 80) -> tuple[float, int, np.ndarray]:
    """Run search until it ends; (signed total turn, steps, displacement)."""
    start = sim.world.robots[0].pose.copy()
    turned, last = 0.0, start[2]
    for n in range(1, steps + 1):  # noqa: B007 - n is the result
        sim.step(behaviours={0: int(Behaviour.SEARCH)})
        yaw = sim.world.robots[0].pose[2]
        turned += math.remainder(yaw - last, 2 * math.pi)
        last = yaw
        if sim.observations[0].running_done:
            break
    return turned, n, sim.world.robots[0].pose[:2] - start[:2]


def test_search_turns_a_full_circle_on_the_spot_then_ends(sim):
    sim.place(np.array([[0.0, -0.2, -math.pi / 2]]))
    turned, steps, moved = _search(sim)
    assert sim.observations[0].running_done
    assert math.degrees(turned) == pytest.approx(360, abs=8)  # anticlockwise: left first
    assert np.hypot(*moved) < 0.01
    assert steps == pytest.approx(2 * math.pi / 1.2 / 0.1, abs=4)  # at the slow turn speed, 1.2 rad/s


def test_search_keeps_turning_the_way_the_robot_last_turned(sim):
    sim.place(np.array([[0.0, -0.2, -math.pi / 2]]))
    for _ in range(12):  # a right turn first
        sim.step(behaviours={0: int(Behaviour.TURN_RIGHT_45)})
        if sim.observations[0].running_done:
            break
    turned, _steps, _moved = _search(sim)
    assert math.degrees(turned) == pytest.approx(-360, abs=8)
