"""The behaviours turn and drive as documented (framework/nav/behaviours.py), under wheel dynamics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from immunav.framework import Behaviour, LaserSpec, SimConfig, Simulation, SonarSpec, WorldConfig, scenarios


def _sim(motion: str = "dynamic") -> Simulation:
    cfg = SimConfig(
        world=WorldConfig(
            motion=motion, wheel_noise=0.0, laser=LaserSpec(noise_std=0.0), sonar=SonarSpec(noise_std=0.0)
        )
    )
    return Simulation(scenarios().create("one-door-v0"), 1, cfg)


def _run(sim: Simulation, b: Behaviour, pose, max_steps: int = 60) -> tuple[np.ndarray, np.ndarray, int]:
    """Put the robot at ``pose``, run behaviour b until it is done; (start pose, end pose, steps)."""
    sim.reset(0)
    w = sim.world
    sim.place(np.array([pose]))
    start = w.robots[0].pose.copy()
    for n in range(1, max_steps + 1):  # noqa: B007 - n is the result
        sim.step(behaviours={0: int(b)})
        if sim.observations[0].running_done:
            break
    for _ in range(5):  # let it come to rest
        sim.step(wheels={0: np.zeros(2)})
    return start, w.robots[0].pose.copy(), n


@pytest.mark.parametrize("motion", ["dynamic", "kinematic"])
@pytest.mark.parametrize(
    "b,angle",
    [
        (Behaviour.TURN_RIGHT_25, -25),
        (Behaviour.TURN_LEFT_25, 25),
        (Behaviour.TURN_RIGHT_45, -45),
        (Behaviour.TURN_LEFT_45, 45),
    ],
    ids=lambda v: getattr(v, "name", str(v)),
)
def test_turns_in_place_turn_by_their_angle(motion, b, angle) -> None:
    sim = _sim(motion)
    try:
        start, end, steps = _run(sim, b, (0.0, -0.2, 0.3))
    finally:
        sim.close()
    turned = math.degrees(math.remainder(end[2] - start[2], 2 * math.pi))
    assert turned == pytest.approx(angle, abs=4.0)  # documented tolerance 3°, plus coasting after the stop
    assert np.hypot(*(end[:2] - start[:2])) < 0.01  # in place
    assert steps < 15


@pytest.mark.parametrize("motion", ["dynamic", "kinematic"])
def test_forward_drives_0_2_m_in_one_second(motion) -> None:
    sim = _sim(motion)
    try:
        start, end, steps = _run(sim, Behaviour.FORWARD, (0.0, -0.3, math.pi / 2))
    finally:
        sim.close()
    assert steps == 10
    assert end[1] - start[1] == pytest.approx(0.2, rel=0.08)
    assert abs(end[0] - start[0]) < 0.01


def test_reverse_backs_off_5_cm() -> None:
    sim = _sim()
    try:
        start, end, _ = _run(sim, Behaviour.REVERSE, (0.0, 0.0, math.pi / 2))
    finally:
        sim.close()
    assert end[1] - start[1] == pytest.approx(-0.05, abs=0.01)


@pytest.mark.parametrize(
    "b,angle",
    [(Behaviour.FORWARD_LEFT_25, 25), (Behaviour.FORWARD_RIGHT_45, -45)],
    ids=lambda v: getattr(v, "name", str(v)),
)
def test_forward_arcs_turn_while_driving(b, angle) -> None:
    sim = _sim()
    try:
        start, end, _ = _run(sim, b, (0.0, -0.3, math.pi / 2))
    finally:
        sim.close()
    turned = math.degrees(math.remainder(end[2] - start[2], 2 * math.pi))
    assert turned == pytest.approx(angle, abs=6.0)
    assert np.hypot(*(end[:2] - start[:2])) > 0.08


def test_turn_in_place_is_not_preempted_but_forward_is() -> None:
    sim = _sim()
    try:
        sim.reset(0)
        sim.step(behaviours={0: Behaviour.TURN_LEFT_45})
        sim.step(behaviours={0: Behaviour.FORWARD})
        assert sim.running(0) == Behaviour.TURN_LEFT_45  # still turning
        for _ in range(20):
            sim.step(behaviours={0: Behaviour.FORWARD})
        assert sim.running(0) == Behaviour.FORWARD
        sim.step(behaviours={0: Behaviour.SEARCH})
        assert sim.running(0) == Behaviour.SEARCH  # forward gave way at once
    finally:
        sim.close()


@pytest.mark.parametrize("seed", range(4))
def test_search_then_reach_target_passes_the_door_without_touching(seed) -> None:
    """The shared door behaviours alone: spin to find the door, then approach along its axis and pass."""
    sim = Simulation(scenarios().create("one-door-v0"), 1, SimConfig(time_limit=60))
    try:
        sim.reset(seed)
        while not sim.done():
            obs = sim.observations[0]
            sim.step(behaviours={0: Behaviour.REACH_TARGET if obs.door is not None else Behaviour.SEARCH})
        m = sim.metrics(0)
    finally:
        sim.close()
    assert m.passed and m.collisions == 0 and m.time_s < 20
