"""The simulation's per-step pipeline, batched over robots in compiled calls, equals the per-robot Python parts
(:class:`DoorTracker`, :func:`compute_antigens`) bit for bit."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from immunav.framework import Protocol, SimConfig, Simulation, WorldConfig, arbiters, scenarios
from immunav.framework.nav.antigens import compute_antigens
from immunav.framework.nav.door import DOOR_BIAS_K, DOOR_TOL, DoorTracker, DoorTrackers


def test_compiled_hypot_is_cpythons_bit_for_bit():
    from immunav.framework.sim import kernels

    rng = np.random.default_rng(3)
    for scale in (1e-300, 1e-6, 1e-3, 1.0, 3.0, 1e3, 1e300):
        xs = rng.normal(size=20_000) * scale
        ys = rng.normal(size=20_000) * scale * rng.choice([1.0, 1e-3, 1e-8, 0.0], 20_000)
        for x, y in zip(xs.tolist(), ys.tolist()):
            assert kernels.hypot_py(x, y) == math.hypot(x, y), (x, y)
    assert kernels.hypot_py(3.0, 4.0) == 5.0 and kernels.hypot_py(0.0, -0.0) == 0.0
    assert math.isinf(kernels.hypot_py(math.inf, math.nan)) and math.isnan(kernels.hypot_py(1.0, math.nan))


@pytest.mark.parametrize(
    "scenario, robots, arbiter, motion, seconds",
    [
        ("two-room-v0", 1, "idiotypic", "kinematic", 200.0),  # two doors passed: the far-side rule
        ("one-door-v0", 4, "idiotypic", "kinematic", 120.0),
        ("one-door-v0", 3, "random", "dynamic", 40.0),  # collisions: trackers forget
        ("swarm-v0", 16, "random", "kinematic", 20.0),
    ],
)
def test_observations_equal_the_per_robot_tracker_and_antigens(scenario, robots, arbiter, motion, seconds):
    config = SimConfig(world=replace(WorldConfig(), motion=motion), protocol=Protocol(time_limit=seconds))
    sim = Simulation(scenarios().create(scenario), robots, config)
    arbs = [arbiters().create(arbiter) for _ in range(robots)]
    for a in arbs:
        a.setup(sim.arbiter_context)
    sim.reset(2)
    for k, a in enumerate(arbs):
        a.reset(sim.arbiter_rng(k))
    d = config.door
    refs = [DoorTracker(sim.scenario.door_width, d.tol, d.confirm, bias_k=d.bias_k) for _ in range(robots)]
    radius, params = config.world.robot.radius, config.antigens
    seen = {"door": 0, "sighting": 0, "collision": 0, "passed": 0}
    try:
        while not sim.done():
            for i in sim.active():
                obs = sim.observation(i)
                door = refs[i].update(obs.odom.tolist(), obs.readings.laser, obs.readings.laser_angles, obs.time,
                                      obs.new_collision)  # fmt: skip
                assert obs.door == door and obs.sighting == refs[i].last_sighting
                dist = door.distance(obs.odom.tolist()) if door is not None else None
                want = compute_antigens(obs.readings, radius, params, door is not None, dist, obs.stuck)
                np.testing.assert_array_equal(obs.antigens, want)
                seen["door"] += door is not None
                seen["sighting"] += obs.sighting is not None
                seen["collision"] += obs.new_collision
            sim.step(behaviours={i: arbs[i].decide(sim.observation(i)) for i in sim.active()})
        seen["passed"] = sum(len(r.passed) for r in refs)
    finally:
        sim.close()
    assert seen["door"] > 0 and seen["sighting"] > 0, seen
    if scenario == "two-room-v0":
        assert seen["passed"] >= 1, seen
    if arbiter == "random" and motion == "dynamic":
        assert seen["collision"] > 0, seen


def test_batched_trackers_make_room_for_more_doors_passed():
    trackers = DoorTrackers(2, 0.22, DOOR_TOL, 3, bias_k=DOOR_BIAS_K)
    room = trackers.passed.shape[1]
    trackers.state[1, 3] = room  # robot 1 has filled its room
    trackers.passed[1, :, 0] = np.arange(room)
    scans = np.full((2, 181), 2.0)
    trackers.update(np.array([0, 1]), scans, np.radians(np.linspace(-90, 90, 181)), np.zeros((2, 3)), 0.0,
                    np.zeros(2, dtype=bool))  # fmt: skip
    assert trackers.passed.shape[1] > room
    assert [p.cx for p in trackers.passed_doors(1)] == list(range(room))
    assert trackers.door_of(0) is None and trackers.sighting(0) is None
