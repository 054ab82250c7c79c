"""``lookup``: the mapping as a table. Equals the argmax on every antigen combination; reads the stall signal."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from stall_helpers import pinned_obs

from immunav.agents.idiotypic import default_mapping
from immunav.agents.lookup import LookupArbiter, LookupConfig
from immunav.framework import ArbiterContext, Behaviour, ConfigError, arbiters, run_episode, scenarios


def test_registered_under_its_id():
    assert arbiters().resolve("lookup") == "lookup-v0"
    assert isinstance(arbiters().create("lookup"), LookupArbiter)


@pytest.mark.parametrize("behaviour_set", ["primitive", "assisted"])
def test_equals_the_argmax_of_the_paratope_stimulation_on_every_antigen_combination(behaviour_set):
    arb = LookupArbiter()
    arb.setup(ArbiterContext(behaviour_set=behaviour_set))
    arb.reset(np.random.default_rng(0))
    P = default_mapping(behaviour_set).paratope
    for flags in itertools.product((False, True), repeat=9):
        y = np.array(flags, dtype=bool)
        obs = pinned_obs(0.0, y, running=None)
        assert arb.decide(obs) == int(np.argmax(P @ y.astype(float))), flags


def test_passes_the_paper_room_without_collision():
    res = run_episode(scenarios().create("one-door-v0"), arbiters().create("lookup"), 0)
    assert res.metrics.passed and res.metrics.collisions == 0


def test_stall_signal_replaces_the_running_behaviour_once_the_window_has_passed():
    """Pinned facing a wall: the table's winner runs, makes no progress; 5 s on another wins."""
    arb = LookupArbiter(LookupConfig(stall=True))
    arb.reset(np.random.default_rng(0))
    y = _facing_wall()
    first = arb.decide(pinned_obs(0.0, y, running=None))
    switched_at = None
    for k in range(1, 80):
        t = 0.1 * k
        w = arb.decide(pinned_obs(t, y, running=Behaviour(first)))
        if w != first:
            switched_at = t
            break
    assert switched_at is not None and 5.0 - 1e-9 <= switched_at <= 5.0 + 0.1 + 1e-9


def test_whitbrook_takes_the_second_ranked_about_half_the_time_while_stalled_and_is_seeded():
    def decisions(seed: int) -> list[int]:
        arb = LookupArbiter(LookupConfig(whitbrook=True))
        arb.reset(np.random.default_rng(seed))
        y = _facing_wall()
        return [arb.decide(pinned_obs(0.1 * k, y, running=None)) for k in range(400)]

    a = decisions(1)
    assert a == decisions(1)
    order = np.argsort(-(default_mapping().paratope @ _facing_wall().astype(float)), kind="stable")
    stalled = a[51:]  # from 5 s on
    assert set(a[:50]) == {int(order[0])} and set(stalled) == {int(order[0]), int(order[1])}
    share = stalled.count(int(order[1])) / len(stalled)
    assert 0.4 < share < 0.6


def test_bad_options_are_errors_that_name_them():
    with pytest.raises(ConfigError, match="whitbrook_p"):
        arbiters().create("lookup", {"whitbrook_p": "2"})
    with pytest.raises(ConfigError, match="window_s"):
        arbiters().create("lookup", {"stall_window_s": "0"})


def _facing_wall() -> np.ndarray:
    y = np.zeros(9, dtype=bool)
    y[[2, 4, 6]] = True  # target unknown, object ahead, cluttered
    return y
