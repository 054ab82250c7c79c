"""The paper's protocol: a run of cycles in one arena, fresh starts in region B, penalties, L_f over the run."""

from __future__ import annotations

import numpy as np
import pytest

from immunav.framework import Arbiter, Behaviour, SimConfig, WorldConfig, arbiters, run_cycles, run_episode, scenarios

FAST = SimConfig(world=WorldConfig(motion="kinematic"))


class Spinner(Arbiter):
    """Turns on the spot for ever (never passes); counts what it is told."""

    def __init__(self, config=None) -> None:
        super().__init__(config)
        self.resets = 0
        self.decisions = 0

    def reset(self, rng) -> None:
        super().reset(rng)
        self.resets += 1

    def decide(self, obs) -> int:
        self.decisions += 1
        return int(Behaviour.TURN_LEFT_45)


@pytest.fixture(scope="module")
def one_door():
    return scenarios().create("one-door-v0")


def test_every_cycle_starts_afresh_in_region_b_of_the_same_arena(one_door):
    res = run_cycles(one_door, arbiters().create("idiotypic"), 3, SimConfig(world=FAST.world, cycles=4), record=True)
    starts = np.array([c.trajectory[0, 0] for c in res.cycles])
    assert len(res.cycles) == 4 and res.metrics.cycles == 4 == res.metrics.passes
    assert (starts[:, 1] < 0).all()  # region B: the half away from the door
    assert len({tuple(np.round(s, 6)) for s in starts}) == 4  # four different poses
    assert all(c.trajectory[-1, 0, 1] > 0.5 for c in res.cycles)  # each cycle ends through the door


def test_failed_cycles_cost_the_limit_plus_800_s_and_collisions_500_s(one_door):
    arb = Spinner()
    res = run_cycles(one_door, arb, 0, SimConfig(world=FAST.world, cycles=3, time_limit=5.0))
    m = res.metrics
    assert (m.cycles, m.passes, m.time_s) == (3, 0, pytest.approx(15.0))
    assert m.fitness == pytest.approx(1.0 / (3 * (5.0 + 800.0) + 500.0 * m.collisions))
    assert arb.resets == 3 and arb.decisions == 150  # reset at every cycle, the same object throughout
    assert [c["passed"] for c in m.per_cycle] == [False] * 3


def test_run_fitness_sums_times_and_penalties_over_the_cycles(one_door):
    res = run_cycles(one_door, arbiters().create("random"), 1, SimConfig(world=FAST.world, cycles=3))
    m = res.metrics
    lt = sum(c["time_s"] if c["passed"] else 1000.0 + 800.0 for c in m.per_cycle)
    assert m.collisions == sum(c["collisions"] for c in m.per_cycle) > 0
    assert m.fitness == pytest.approx(1.0 / (lt + 500.0 * m.collisions))
    assert m.time_s == pytest.approx(sum(c["time_s"] for c in m.per_cycle))


def test_a_budget_ends_the_run_and_its_cut_cycle_is_not_a_failure(one_door):
    res = run_cycles(one_door, Spinner(), 0, SimConfig(world=FAST.world, cycles=None, budget_s=12.0, time_limit=5.0))
    m = res.metrics
    assert m.cycles == 2 and len(m.per_cycle) == 3 and m.per_cycle[-1].get("cut")
    assert m.time_s == pytest.approx(12.0) and m.per_cycle[-1]["time_s"] == pytest.approx(2.0)
    assert m.fitness == pytest.approx(1.0 / (2 * 805.0 + 2.0 + 500.0 * m.collisions))
    both = run_cycles(one_door, Spinner(), 0, SimConfig(world=FAST.world, cycles=1, budget_s=12.0, time_limit=5.0))
    assert both.metrics.cycles == 1  # whichever ends first
    assert SimConfig().max_cycles == 1 and SimConfig(budget_s=5.0).max_cycles is None  # a budget alone: no K
    odd = run_cycles(one_door, Spinner(), 0, SimConfig(world=FAST.world, budget_s=10.04, time_limit=5.0))
    assert odd.metrics.time_s == pytest.approx(10.0) and len(odd.metrics.per_cycle) == 2  # whole control periods


def test_one_cycle_is_the_single_episode(one_door):
    arb = arbiters().create("idiotypic")
    run = run_cycles(one_door, arb, 5, FAST).metrics
    ep = run_episode(one_door, arbiters().create("idiotypic"), 5, FAST).metrics
    assert run.cycles == 1 and run.per_cycle[0] == ep.as_dict()
    assert (run.passes, run.time_s, run.fitness) == (int(ep.passed), ep.time_s, ep.fitness)


def test_a_run_replays_identically_from_its_seed(one_door):
    cfg = SimConfig(cycles=3)
    a = run_cycles(one_door, arbiters().create("idiotypic", {"learn": True}), 7, cfg, record=True)
    b = run_cycles(one_door, arbiters().create("idiotypic", {"learn": True}), 7, cfg, record=True)
    assert a.metrics == b.metrics
    for ca, cb in zip(a.cycles, b.cycles):
        np.testing.assert_array_equal(ca.trajectory, cb.trajectory)


def test_learnt_affinities_are_carried_from_cycle_to_cycle(one_door):
    """Within one run, every cycle starts from the affinities the previous cycles left (snapshots at each reset)."""
    from immunav.agents.idiotypic import IdiotypicArbiter, IdiotypicConfig

    class Snapshots(IdiotypicArbiter):
        def reset(self, rng) -> None:
            super().reset(rng)
            self.seen = [*getattr(self, "seen", []), self.network.paratope.copy()]

    arb = Snapshots(IdiotypicConfig(learn=True))
    start = arb.network.paratope.copy()
    res = run_cycles(one_door, arb, 2, SimConfig(world=FAST.world, cycles=3))
    assert res.metrics.passes == 3 and len(arb.seen) == 3
    np.testing.assert_array_equal(arb.seen[0], start)
    assert not np.array_equal(arb.seen[1], arb.seen[0]) and not np.array_equal(arb.seen[2], arb.seen[1])
    np.testing.assert_array_equal(arb.reinforcer.initial, start)  # and still anchored to the starting mapping


@pytest.mark.parametrize(
    "kwargs,needle",
    [
        ({"cycles": 0}, "cycles must be"),
        ({"budget_s": 0.0}, "budget_s"),
        ({"budget_s": float("inf")}, "finite"),
        ({"behaviour_set": "planner"}, "unknown behaviour set"),
    ],
)
def test_bad_protocol_settings_are_refused(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        SimConfig(**kwargs)
