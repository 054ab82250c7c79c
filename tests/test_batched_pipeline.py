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


class _ReferenceStuck:
    """The stuck detector robot by robot in plain Python (:mod:`~immunav.framework.nav.antigens`' rule): in contact
    for ``stuck_contact_s``, or driven for the whole window with the scan moving less than ``stuck_scan_m``."""

    def __init__(self, params, control_hz: float) -> None:
        from collections import deque

        window = max(1, round(params.stuck_window_s * control_hz))
        self.p, self.scans, self.speeds = params, deque(maxlen=window + 1), deque(maxlen=window)
        self.speed_sum, self.since = 0.0, None

    def commanded(self, left: float, right: float, wheel_radius: float) -> None:
        v = abs(left + right) * 0.5 * wheel_radius
        if len(self.speeds) == self.speeds.maxlen:
            self.speed_sum -= self.speeds[0]
        self.speeds.append(v)
        self.speed_sum += v

    def flag(self, laser: np.ndarray, in_contact: bool, t: float) -> bool:
        self.since = (t if self.since is None else self.since) if in_contact else None
        self.scans.append(laser.copy())
        if self.since is not None and t - self.since >= self.p.stuck_contact_s:
            return True
        full = len(self.scans) == self.scans.maxlen and len(self.speeds) == self.speeds.maxlen
        if not full or self.speed_sum / len(self.speeds) <= 0.05:
            return False
        return float(np.mean(np.abs(self.scans[-1] - self.scans[0]))) < self.p.stuck_scan_m


@pytest.mark.parametrize("motion", ["kinematic", "dynamic"])
def test_stuck_flags_equal_the_per_robot_rule(motion):
    """Robots driven on fixed wheel speeds into walls and each other: the compiled stuck detector flags exactly
    when the plain rule does, by contact and by a scan that stops moving, and counts the same time stuck."""
    robots = 3
    config = SimConfig(world=replace(WorldConfig(), motion=motion), protocol=Protocol(time_limit=30.0))
    sim = Simulation(scenarios().create("one-door-v0"), robots, config)
    refs = [_ReferenceStuck(config.antigens, config.world.control_hz) for _ in range(robots)]
    rng = np.random.default_rng(4)
    wr, top = config.world.robot.wheel_radius, config.world.robot.max_wheel_speed
    stuck_steps, contact = [0] * robots, 0
    sim.reset(1)
    try:
        while not sim.done():
            for i in sim.active():
                obs = sim.observation(i)
                assert obs.stuck == refs[i].flag(obs.readings.laser, obs.in_contact, obs.time), (i, obs.time)
                stuck_steps[i] += obs.stuck and obs.time > 0
                contact += obs.in_contact
            wheels = {}
            for i in sim.active():  # mostly full ahead (into walls), now and then a spin or a stop
                k = int(sim.world._steps // 15 + i) % 4
                w = [(top, top), (top, top), (-top, top), (0.0, 0.0)][k] if rng.random() > 0.1 else (top, -top)
                wheels[i] = np.array(w)
                refs[i].commanded(*w, wr)
            sim.step(wheels=wheels)
        for i in sim.active():  # the last observation's
            obs = sim.observation(i)
            assert obs.stuck == refs[i].flag(obs.readings.laser, obs.in_contact, obs.time), (i, obs.time)
            stuck_steps[i] += obs.stuck and obs.time > 0
        for i in range(robots):
            assert sim.metrics(i).stuck_s == pytest.approx(stuck_steps[i] * config.world.control_dt, abs=1e-9)
    finally:
        sim.close()
    assert sum(stuck_steps) > 20 and contact > 20, (stuck_steps, contact)
