"""The subsumption arbiter: each layer fires when its table row says and suppresses the layers below; on the
paper's task it passes every seed tried, without collisions."""

from __future__ import annotations

import numpy as np
import pytest

from immunav.agents.subsumption import LAYERS, SubsumptionArbiter, SubsumptionConfig
from immunav.framework import (
    N_ANTIGENS,
    Antigen,
    Behaviour,
    ConfigError,
    Observation,
    Readings,
    SimConfig,
    TrackedDoor,
    WorldConfig,
    arbiters,
    run_episode,
    scenarios,
)

B = Behaviour


def observe(
    *present: Antigen,
    door: TrackedDoor | None = None,
    left_open: bool = True,
    odom=(0.0, 0.0, 0.0),
    running: Behaviour | None = None,
    preemptible: bool = True,
    new_collision: bool = False,
    stuck: bool = False,
) -> Observation:
    laser = np.full(181, 0.5)
    laser[91:] = 1.5 if left_open else 0.3  # beams run right to left
    a = np.zeros(N_ANTIGENS, dtype=bool)
    for p in present:
        a[p] = True
    if stuck:
        a[Antigen.STUCK] = True
    return Observation(
        readings=Readings(laser, np.full(8, 1.0), np.linspace(-np.pi / 2, np.pi / 2, 181), 0.4),
        antigens=a,
        door=door,
        sighting=None,
        odom=np.array(odom, float),
        time=0.0,
        running=running,
        running_since=0.0,
        running_done=False,
        preemptible=preemptible,
        in_contact=stuck,
        new_collision=new_collision,
        collisions=0,
        stuck=stuck,
        door_width=0.22,
    )


@pytest.fixture
def arb():
    a = SubsumptionArbiter()
    a.reset(np.random.default_rng(0))
    return a


DOOR = TrackedDoor(0.0, 0.5, 0.0, 1.0, 0.22, 0.0)  # ahead, normal pointing through it (+y)


def test_explore_when_nothing_fires(arb):
    assert arb.decide(observe(Antigen.OPEN_SPACE)) == B.SEARCH
    assert arb.trace()["layer"] == "explore"


def test_pass_door_suppresses_explore(arb):
    assert arb.decide(observe(Antigen.TARGET_KNOWN, door=DOOR)) == B.REACH_TARGET
    assert arb.trace()["layer"] == "pass door"


@pytest.mark.parametrize(
    "present, left_open, expected",
    [
        ((Antigen.OBJECT_CENTRE,), True, B.TURN_LEFT_45),
        ((Antigen.OBJECT_CENTRE,), False, B.TURN_RIGHT_45),
        ((Antigen.OBJECT_LEFT,), True, B.FORWARD_RIGHT_25),
        ((Antigen.OBJECT_RIGHT,), True, B.FORWARD_LEFT_25),
    ],
    ids=["centre-left-open", "centre-right-open", "left", "right"],
)
def test_avoid_suppresses_the_door_and_explore(arb, present, left_open, expected):
    assert arb.decide(observe(*present, door=DOOR, left_open=left_open)) == expected
    assert arb.trace()["layer"] == "avoid"


def test_escape_reverses_then_turns_to_the_open_side_and_runs_to_completion(arb):
    hit = observe(Antigen.OBJECT_CENTRE, door=DOOR, new_collision=True, left_open=False)
    assert arb.decide(hit) == B.REVERSE and arb.trace()["layer"] == "escape"
    # while reverse runs (not pre-emptible) the escape layer keeps it, whatever the lower layers would say
    assert arb.decide(observe(Antigen.OBJECT_CENTRE, door=DOOR, running=B.REVERSE, preemptible=False)) == B.REVERSE
    # reverse done: the turn towards the open side (right, as seen at the hit)
    assert arb.decide(observe(door=DOOR, running=B.REVERSE, preemptible=True)) == B.TURN_RIGHT_45
    assert arb.decide(observe(door=DOOR, running=B.TURN_RIGHT_45, preemptible=False)) == B.TURN_RIGHT_45
    # turn done: the plan is over and the door layer takes over again
    assert arb.decide(observe(Antigen.TARGET_KNOWN, door=DOOR, running=B.TURN_RIGHT_45)) == B.REACH_TARGET


def test_stuck_starts_an_escape(arb):
    assert arb.decide(observe(stuck=True)) == B.REVERSE


def test_a_passed_door_is_not_taken_again_until_the_robot_is_back_before_it(arb):
    beyond = (0.0, 0.6, np.pi / 2)  # 0.1 m through the door
    assert arb.decide(observe(door=DOOR, odom=beyond)) == B.SEARCH  # passed now: remembered
    seen_from_behind = TrackedDoor(0.0, 0.5, 0.0, -1.0, 0.22, 1.0)
    assert arb.decide(observe(door=seen_from_behind, odom=(0.2, 0.9, -np.pi / 2))) == B.SEARCH
    assert arb.trace()["doors_passed"] == 1
    # pushed back into the first room: the door is worth passing again
    assert arb.decide(observe(door=DOOR, odom=(0.0, 0.2, np.pi / 2))) == B.REACH_TARGET
    no_memory = SubsumptionArbiter(SubsumptionConfig(remember_passed=False))
    no_memory.reset(np.random.default_rng(0))
    assert no_memory.decide(observe(door=seen_from_behind, odom=(0.2, 0.9, -np.pi / 2))) == B.REACH_TARGET


def test_layer_table_is_documented():
    import immunav.agents.subsumption as mod

    for layer in LAYERS:
        assert f"| {LAYERS.index(layer) + 1} {layer} |" in mod.__doc__


def test_config_is_checked():
    with pytest.raises(ConfigError, match="escape_turn_deg must be 25 or 45, got 30"):
        arbiters().create("subsumption", {"escape_turn_deg": "30"})


def test_passes_the_papers_task_on_every_seed_without_collisions():
    scen = scenarios().create("one-door-v0")
    cfg = SimConfig(world=WorldConfig(motion="kinematic"), time_limit=100.0)
    results = [run_episode(scen, SubsumptionArbiter(), seed, cfg).metrics for seed in range(10)]
    assert all(m.passed for m in results), [m.as_dict() for m in results]
    assert sum(m.collisions for m in results) == 0
    assert np.mean([m.time_s for m in results]) < 30.0
