"""World invariants: rates, collisions as events, reproducibility, goals, episodes and their metrics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from immunav.framework import Behaviour, SimConfig, Simulation, WorldConfig, arbiters, fitness, run_episode, scenarios


def test_physics_rate_must_be_a_whole_multiple_of_control_rate() -> None:
    with pytest.raises(ValueError, match="whole multiple of control_hz"):
        WorldConfig(dt=1 / 60, control_hz=7)
    assert WorldConfig(dt=1 / 240, control_hz=10).substeps == 24


@pytest.mark.parametrize("motion", ["dynamic", "kinematic"])
def test_a_lasting_contact_is_one_collision(motion) -> None:
    sim = Simulation(scenarios().create("one-door-v0"), 1, SimConfig(world=WorldConfig(motion=motion)))
    try:
        sim.reset(0)
        w = sim.world
        sim.place(np.array([(0.3, -0.2, 0.0)]))  # facing the east wall
        for _ in range(40):  # 4 s pushing into the wall
            sim.step(behaviours={0: Behaviour.FORWARD})
        cols = w.robots[0].collisions
        assert len(cols) == 1
        c = cols[0]
        assert c.other == "east" and c.x == pytest.approx(0.5, abs=0.01) and c.time < 1.5
        for _ in range(15):  # back off, then hit again: a second collision
            sim.step(behaviours={0: Behaviour.REVERSE})
        for _ in range(20):
            sim.step(behaviours={0: Behaviour.FORWARD})
        assert len(w.robots[0].collisions) == 2
    finally:
        sim.close()


@pytest.mark.parametrize("motion", ["dynamic", "kinematic"])
def test_one_seed_gives_an_identical_trajectory_at_every_step(motion) -> None:
    sc = scenarios().create("one-door-v0")
    cfg = SimConfig(world=WorldConfig(motion=motion), time_limit=30)
    runs = [run_episode(sc, arbiters().create("random"), 5, cfg, record=True) for _ in range(2)]
    a, b = runs[0].trajectory, runs[1].trajectory
    assert a.shape == b.shape and len(a) > 100
    assert np.array_equal(a, b)
    assert runs[0].behaviours == runs[1].behaviours
    assert runs[0].metrics == runs[1].metrics


def test_a_robot_out_of_contacts_reach_steps_as_the_general_loop_does(monkeypatch) -> None:
    """The one-robot shortcut of a dynamic step (no contact can reach it this period) gives the general loop's
    physics bit for bit: with the reach made infinite every step takes the general loop, contacts checked."""

    def episode(everything_near: bool):
        world = WorldConfig(motion="dynamic", contact_release_s=1.02)  # ends between two checks of contacts
        sim = Simulation(scenarios().create("one-door-v0"), 1, SimConfig(world=world))
        try:
            arb = arbiters().create("random")
            arb.setup(sim.arbiter_context)
            sim.reset(11)
            arb.reset(sim.arbiter_rng(0))
            if everything_near:
                sim.world._reach_m = math.inf
            shortcut, steps = sim.world._step_dynamic_free, []
            taken = []

            def counted(*a):  # each time the shortcut is taken: whether the robot is still touching something
                taken.append(bool(sim.world.robots[0]._touching))
                return shortcut(*a)

            monkeypatch.setattr(sim.world, "_step_dynamic_free", counted)
            sim.place(np.array([(0.3, -0.2, 0.0)]))  # into the east wall, then backing off while a contact
            for b in [Behaviour.FORWARD] * 12 + [Behaviour.REVERSE] * 15:  # lasts (~1 s): out of reach, touching
                sim.step(behaviours={0: b})
                st = sim.world.robots[0]
                steps.append((*st.pose, st.in_contact, *st._touching.values()))
            while not sim.done() and len(steps) < 400:
                sim.step(behaviours={0: arb.decide(sim.observations[0])})
                st = sim.world.robots[0]
                steps.append((*st.pose, st.in_contact, *st._touching.values()))
            return steps, sim.metrics(0), taken
        finally:
            sim.close()

    (a, ma, far), (b, mb, none) = episode(False), episode(True)
    assert len(far) > 100 and not none  # the shortcut taken at most steps in one run, never in the other,
    assert any(far)  # and taken while a contact lasted (the release it then makes)
    assert ma.collisions > 0  # and the run went near walls, where the general loop checks contacts
    assert a == b and ma == mb  # poses, contact state and what is touched, at every step


def test_two_seeds_start_differently() -> None:
    sc = scenarios().create("one-door-v0")
    sim = Simulation(sc)
    try:
        starts = {tuple(sim.reset(s)[0].odom.round(6)) for s in range(5)}
    finally:
        sim.close()
    assert len(starts) == 5


def test_random_episode_ends_with_valid_metrics() -> None:
    sc = scenarios().create("one-door-v0")
    res = run_episode(sc, arbiters().create("random"), 0, SimConfig(world=WorldConfig(motion="kinematic")))
    m = res.metrics
    assert isinstance(m.passed, bool) and 0 < m.time_s <= 1000 and m.collisions >= 0 and m.path_m > 0
    assert m.collisions > 0  # a random robot hits the walls; each costs 500 s in L_f (paper §1.1):
    assert m.fitness == pytest.approx(1 / ((m.time_s if m.passed else 1800.0) + 500 * m.collisions))


def test_fitness_is_the_papers() -> None:
    assert fitness(True, 100.0, 0, 1000.0) == pytest.approx(1 / 100)
    assert fitness(True, 100.0, 2, 1000.0) == pytest.approx(1 / 1100)
    assert fitness(False, 1000.0, 1, 1000.0) == pytest.approx(1 / (1000 + 800 + 500))


def test_driving_straight_through_the_door_passes_it() -> None:
    sim = Simulation(scenarios().create("one-door-v0"))
    try:
        sim.reset(0)
        sim.place(np.array([(0.0, 0.2, math.pi / 2)]))
        while not sim.done() and sim.time < 5:
            sim.step(behaviours={0: Behaviour.FORWARD})
        m = sim.metrics(0)
        assert m.passed and m.collisions == 0 and m.time_s < 3
        assert not sim.world.robots[0].active  # a robot that has passed leaves the world
    finally:
        sim.close()


def test_close_is_safe_twice() -> None:
    sim = Simulation(scenarios().create("one-door-v0"))
    sim.reset(0)
    sim.close()
    sim.close()
    with pytest.raises(RuntimeError, match="reset"):
        _ = sim.world.client
