"""The paper's two reinforcement rules (§2.2) as implemented: credit the behaviour that ran, ties change nothing,
a hit is never an improvement, bounded by decay towards the starting mapping."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from stall_helpers import observation

from immunav.agents.idiotypic import ReinforcementParams, Reinforcer
from immunav.framework import Antigen, Behaviour, Observation

A, B = Antigen, Behaviour


def _obs(
    t: float, running: Behaviour | None, since: float, ahead: float = 0.5, known: bool = False, collisions: int = 0
) -> Observation:
    """An object ``ahead`` metres away in the centre sector (and 1 m elsewhere)."""
    laser = np.full(181, 1.0)
    laser[60:121] = ahead
    a = np.zeros(9, dtype=bool)
    a[A.TARGET_KNOWN if known else A.TARGET_UNKNOWN] = True
    a[A.OBJECT_CENTRE] = ahead < 0.21
    return observation(laser, a, t, running, since, collisions)


def _reinforcer(**params) -> tuple[Reinforcer, np.ndarray]:
    P = np.zeros((12, 9))
    return Reinforcer(P, ReinforcementParams(**params)), P


def _episode(r: Reinforcer, ran: Behaviour, first: float, second: float, hits: int = 0, t0: float = 0.0) -> None:
    """A decision at t0 with the object ``first`` m ahead starts ``ran``; at the decision at t0 + 0.6 it has ended,
    ``second`` m ahead, having hit something ``hits`` times, and FORWARD starts. One step later FORWARD has driven
    into the object (5 cm ahead, a hit): that belongs to FORWARD, not to ``ran``."""
    r.update(_obs(t0, None, 0.0, first), A.OBJECT_CENTRE)
    r.update(_obs(t0 + 0.1, ran, t0, first), A.OBJECT_CENTRE)  # the behaviour that started at the decision
    r.update(_obs(t0 + 0.3, ran, t0, (first + second) / 2), A.OBJECT_CENTRE)
    r.update(_obs(t0 + 0.6, ran, t0, second, collisions=hits), A.OBJECT_CENTRE)  # its end: FORWARD chosen here
    r.update(_obs(t0 + 0.7, B.FORWARD, t0 + 0.6, 0.05, collisions=hits + 1), A.OBJECT_CENTRE)


def test_credit_goes_to_the_behaviour_that_ran_measured_when_it_ended():
    """Measured at the decision that ended it, not a step later when the next behaviour had already moved."""
    r, P = _reinforcer()
    _episode(r, B.TURN_LEFT_45, first=0.15, second=0.40)  # the turn cleared the object ahead
    expect = np.zeros((12, 9))
    expect[B.TURN_LEFT_45, A.OBJECT_CENTRE] = 0.02
    np.testing.assert_allclose(P, expect)
    assert r.counts["rewards"] == 1 and r.counts["penalties"] == 0


def test_worse_is_penalised_and_a_tie_changes_nothing():
    r, P = _reinforcer()
    _episode(r, B.FORWARD_LEFT_45, first=0.18, second=0.10)
    assert P[B.FORWARD_LEFT_45, A.OBJECT_CENTRE] == pytest.approx(-0.02)
    r, P = _reinforcer()
    _episode(r, B.TURN_RIGHT_25, first=0.18, second=0.182)  # within tie_tol (the laser's noise, 5 mm)
    assert not P.any() and r.counts["ties"] == 1


def test_hitting_something_is_penalised_whatever_the_measure_says():
    r, P = _reinforcer()
    _episode(r, B.FORWARD_LEFT_25, first=0.15, second=0.40, hits=1)
    assert P[B.FORWARD_LEFT_25, A.OBJECT_CENTRE] == pytest.approx(-0.02)


def test_a_behaviour_that_never_started_gets_no_credit():
    """The network's winner is not credited when the running behaviour could not be pre-empted."""
    r, P = _reinforcer()
    r.update(_obs(0.0, B.REVERSE, -0.3, 0.15), A.OBJECT_CENTRE)  # reverse started before: not from this decision
    r.update(_obs(0.2, B.REVERSE, -0.3, 0.30), A.OBJECT_CENTRE)
    r.update(_obs(0.3, B.TURN_LEFT_45, 0.2, 0.35), A.OBJECT_CENTRE)  # the turn starts from the 0.2 s decision
    r.update(_obs(1.0, B.FORWARD, 0.9, 0.60), A.OBJECT_CENTRE)
    assert P[B.REVERSE].sum() == 0  # its start was not observed: no first measure
    assert P[B.TURN_LEFT_45, A.OBJECT_CENTRE] == pytest.approx(0.02)
    assert np.count_nonzero(P) == 1


def test_rule_2_rewards_the_behaviour_running_when_the_door_is_recognised_and_keeps_the_column_total():
    r, P = _reinforcer()
    r.update(_obs(0.0, B.SEARCH, 0.0, 1.0, known=False), A.TARGET_UNKNOWN)
    r.update(_obs(0.1, B.SEARCH, 0.0, 1.0, known=True), A.TARGET_KNOWN)
    col = P[:, A.TARGET_UNKNOWN]
    assert col[B.SEARCH] == pytest.approx(0.02)
    assert np.allclose(np.delete(col, B.SEARCH), -0.02 / 11) and col.sum() == pytest.approx(0.0)
    r.update(_obs(0.2, B.SEARCH, 0.0, 1.0, known=True), A.TARGET_KNOWN)  # still known: no second reward
    assert r.counts["door_rewards"] == 1


def test_affinities_decay_towards_their_start_and_stay_within_rate_over_decay():
    params = ReinforcementParams(rate=0.05, decay=0.02)
    r, P = _reinforcer(rate=0.05, decay=0.02)
    for k in range(2000):  # always better: the affinity settles at rate / decay from its start
        _episode(r, B.TURN_LEFT_45, first=0.15, second=0.40, t0=float(k))
    m = P[B.TURN_LEFT_45, A.OBJECT_CENTRE]
    assert m <= params.bound + 1e-12 and m == pytest.approx(params.bound, rel=1e-6)
    # one credit from m: m0 + (1 - decay) (m - m0) - rate
    _episode(r, B.TURN_LEFT_45, first=0.18, second=0.10, t0=3000.0)
    assert P[B.TURN_LEFT_45, A.OBJECT_CENTRE] == pytest.approx(0.98 * m - 0.05)
    assert r.drift <= params.bound + 1e-12


def test_a_limit_the_bound_could_reach_is_refused():
    with pytest.raises(ValueError, match="limit"):
        Reinforcer(np.full((12, 9), 9.0), ReinforcementParams(rate=0.02, decay=0.01, limit=10.0))


def test_a_fresh_reinforcer_whose_first_observation_shows_the_door_does_not_crash():
    """Rule 2's edge flag is set in reset(): the first observation may already hold the door."""
    r, P = _reinforcer()
    r.update(_obs(0.0, B.SEARCH, 0.0, known=True), A.TARGET_KNOWN)
    assert r.counts["door_rewards"] == 1
    assert P[B.SEARCH, A.TARGET_UNKNOWN] > 0


def test_the_door_flag_is_cleared_between_cycles():
    """A door seen at the end of one cycle and at the start of the next is a new recognition (rule 2 again)."""
    r, _P = _reinforcer()
    r.update(_obs(0.0, B.SEARCH, 0.0, known=True), A.TARGET_KNOWN)
    r.reset()
    r.update(_obs(0.0, B.SEARCH, 0.0, known=True), A.TARGET_KNOWN)
    assert r.counts["door_rewards"] == 2


def test_learning_with_door_confirm_1_runs_seed_2():
    """The case that raised AttributeError: learning on, the door confirmed at the first sighting, seed 2."""
    from immunav.framework import SimConfig, arbiters, scenarios
    from immunav.framework.runner.episode import run_episode

    arb = arbiters().create("idiotypic", {"learn": True})
    res = run_episode(scenarios().create("one-door-v0", {}), arb, 2, SimConfig(door_confirm=1))
    assert res.metrics.passed and res.metrics.collisions == 0


def _stuck_obs(t: float, running: Behaviour | None, since: float, stuck: bool) -> Observation:
    a = np.zeros(9, dtype=bool)
    a[A.TARGET_UNKNOWN] = True
    a[A.STUCK] = stuck
    return dataclasses.replace(observation(np.full(181, 0.3), a, t, running, since), stuck=stuck)


@pytest.mark.parametrize("on", [False, True])
def test_stuck_tie_penalty_penalises_a_behaviour_that_leaves_the_robot_stopped(on):
    """Ours: "stopped" at both measures earns nothing by the paper's rule, a penalty with the option."""
    r, P = _reinforcer(stuck_tie_penalty=on)
    r.update(_stuck_obs(0.0, None, 0.0, True), A.STUCK)
    r.update(_stuck_obs(0.1, B.FORWARD_LEFT_25, 0.0, True), A.STUCK)
    r.update(_stuck_obs(0.8, B.REVERSE, 0.8, True), A.STUCK)  # it ended, the robot still stopped
    assert P[B.FORWARD_LEFT_25, A.STUCK] == pytest.approx(-0.02 if on else 0.0)
    assert r.counts["penalties" if on else "ties"] == 1
    r, P = _reinforcer(stuck_tie_penalty=on)  # freed: a reward either way
    r.update(_stuck_obs(0.0, None, 0.0, True), A.STUCK)
    r.update(_stuck_obs(0.1, B.REVERSE, 0.0, True), A.STUCK)
    r.update(_stuck_obs(0.8, B.FORWARD, 0.8, False), A.TARGET_UNKNOWN)
    assert P[B.REVERSE, A.STUCK] == pytest.approx(0.02) and np.count_nonzero(P) == 1


@pytest.mark.parametrize("interval", [0.0, 1.0])
def test_credit_interval_credits_a_behaviour_that_keeps_running(interval):
    """Ours: FORWARD keeps running towards the object ahead for 2.5 s without ending. The paper's rule judges it
    only when it ends (never, here); with credit_interval_s=1 it is penalised at 1 s and 2 s, measured afresh."""
    r, P = _reinforcer(credit_interval_s=interval)
    r.update(_obs(0.0, None, 0.0, 0.20), A.OBJECT_CENTRE)
    for k in range(1, 26):
        r.update(_obs(0.1 * k, B.FORWARD, 0.0, 0.20 - 0.005 * k), A.OBJECT_CENTRE)
    if interval:
        assert r.counts["penalties"] == 2 and P[B.FORWARD, A.OBJECT_CENTRE] == pytest.approx(-0.02 * 0.99 - 0.02)
        assert np.count_nonzero(P) == 1
    else:
        assert not P.any() and r.counts == {"rewards": 0, "penalties": 0, "ties": 0, "door_rewards": 0}


def test_the_new_reinforcement_options_are_checked():
    with pytest.raises(ValueError, match=r"credit_interval_s.*-1"):
        ReinforcementParams(credit_interval_s=-1)
    with pytest.raises(ValueError, match=r"stuck_tie_penalty.*'yes'"):
        ReinforcementParams(stuck_tie_penalty="yes")  # type: ignore[arg-type]


@pytest.mark.parametrize("stalled", [False, True])
def test_progress_credit_turns_a_reward_earned_while_stalled_into_a_penalty(stalled):
    """Ours: a turn in place that clears the object ahead improves its measure, but if the stall signal holds
    when it is judged (the robot has not got anywhere) it is penalised; without the signal it is rewarded."""
    P = np.zeros((12, 9))
    r = Reinforcer(P, ReinforcementParams(progress_credit=True))
    r.update(_obs(0.0, None, 0.0, 0.15), A.OBJECT_CENTRE, stalled)
    r.update(_obs(0.1, B.TURN_LEFT_45, 0.0, 0.15), A.OBJECT_CENTRE, stalled)
    r.update(_obs(0.6, B.FORWARD, 0.6, 0.40), A.OBJECT_CENTRE, stalled)  # it ended, the object cleared
    assert P[B.TURN_LEFT_45, A.OBJECT_CENTRE] == pytest.approx(-0.02 if stalled else 0.02)
    assert np.count_nonzero(P) == 1


def test_progress_credit_needs_the_stall_signal():
    from immunav.framework import ConfigError, arbiters

    with pytest.raises((ConfigError, ValueError), match=r"progress_credit.*stall=true"):
        arbiters().create("idiotypic", {"learn": True, "progress_credit": True, "stall": False})
