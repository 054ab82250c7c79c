"""The progress signal and the network's stall mechanisms: a pinned robot escapes; every off switch replays the
decisions of the network without them bit for bit."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
from stall_helpers import pinned_obs

from immunav.agents.idiotypic import IdiotypicArbiter, IdiotypicConfig, Network, default_mapping
from immunav.framework import Behaviour, SimConfig, arbiters, run_cycles, scenarios
from immunav.framework.nav.stall import StallMonitor, StallParams

# Decisions of the idiotypic network as it was before the stall signal and the memory switch existed, recorded
# from that code: (scenario, options, seed, cycles) -> (steps, sha256 of the behaviour chosen at every step).
RECORDED = {
    ("one-door-v0", (), 0, 1): (64, "05413bf2297f5ff472daf2078facedd51e46da79f3787fe7932bdbeeb17fdb4b"),
    ("corner-door-v0", (), 3, 1): (93, "6414229d261281afeae78b81d3982cdc70be36ae3dda12ba38b0cb611e861fa8"),
    ("dead-end-v0", (), 1000, 1): (77, "276431ad109d25cb60a698723098c940654e711d4dd85f9de9746ebf2d052da9"),
    ("one-door-v0", (("learn", True),), 1, 3): (
        228,
        "71da22a35e860cbb929f3d9e8cc141b72e30df0f6f8c718084e8c7301d1eb051",
    ),
}
OFF = {"stall": False, "memory": True, "time_scale": 3.0}  # the network as it was: every switch off


def _facing_wall() -> np.ndarray:
    y = np.zeros(9, dtype=bool)
    y[[2, 4, 6]] = True  # target unknown, object ahead, cluttered
    return y


def test_monitor_says_stalled_after_a_window_without_progress_and_not_once_moved():
    m = StallMonitor(StallParams(window_s=1.0, min_move_m=0.05))
    assert not any(m.update(0.1 * k, 0.0, 0.0) for k in range(10))
    assert m.update(1.0, 0.0, 0.0) and m.since == pytest.approx(1.0)
    assert not m.update(1.1, 0.2, 0.0)  # moved 0.2 m from where it was a window ago
    m.reset()
    assert not m.update(5.0, 0.0, 0.0)


def test_monitor_counts_shuttling_back_and_forth_as_no_progress():
    m = StallMonitor(StallParams(window_s=2.0, min_move_m=0.05))
    out = [m.update(0.1 * k, 0.1 * (k % 2), 0.0) for k in range(40)]  # 10 cm each way, every step
    assert out[-2] or out[-1]


@pytest.mark.parametrize(("key", "opts"), list(RECORDED.items()), ids=lambda v: str(v))
def test_off_switches_replay_the_network_without_them_bit_for_bit(key, opts):
    scen, extra, seed, cycles = key
    arb = arbiters().create("idiotypic", {**dict(extra), **OFF})
    res = run_cycles(scenarios().create(scen), arb, seed, SimConfig(cycles=cycles), record=True)
    seq = [b for ep in res.cycles for step in ep.behaviours for b in step]
    assert (len(seq), hashlib.sha256(bytes(seq)).hexdigest()) == opts


def test_a_zero_suppression_is_the_same_integration_bit_for_bit():
    rng = np.random.default_rng(3)
    m = default_mapping()
    net = Network(m.paratope, m.idiotope)
    for _ in range(200):
        c = rng.dirichlet(np.ones(12))
        y = (rng.random(9) < 0.4).astype(float)
        a, wa = net.advance_pair(c, y)
        b, wb = net.advance_pair(c, y, np.zeros(12))
        assert wa == wb and np.array_equal(a, b)
        assert np.array_equal(net.advance(c, y, idiotope=False), net.advance(c, y, idiotope=False, bias=np.zeros(12)))


@pytest.mark.parametrize("memory_s", [0.0, 10.0])
def test_a_pinned_robot_gets_a_different_winner_within_5_decisions_of_the_stall(memory_s):
    """Pinned facing a wall (the odometry never moves): the winner runs; once the 5 s window has shown no
    progress, another antibody wins within 5 decisions (the documented bound, docs/idiotypic.md §3.2: at the
    default time scale the suppressed concentration takes ~3 decisions to fall below the next one's)."""
    arb = IdiotypicArbiter(IdiotypicConfig(stall=True, stall_memory_s=memory_s))
    arb.reset(np.random.default_rng(0))
    y = _facing_wall()
    first = arb.decide(pinned_obs(0.0, y, running=None))
    changed = None
    for k in range(1, 80):
        if arb.decide(pinned_obs(0.1 * k, y, running=Behaviour(first))) != first:
            changed = k
            break
    assert changed is not None and 50 <= changed <= 55


def test_with_stall_memory_the_network_does_not_go_straight_back_to_the_behaviour_that_failed():
    """The table with the stall signal flips back to its first choice as soon as that stops running; the
    network with stall memory keeps it suppressed while the second choice is stalled too."""
    y = _facing_wall()

    def run(arb) -> list[int]:
        arb.reset(np.random.default_rng(0))
        running = None
        out = []
        for k in range(150):
            w = arb.decide(pinned_obs(0.1 * k, y, running=running))
            running = Behaviour(w)
            out.append(w)
        return out

    table = run(arbiters().create("lookup", {"stall": True}))
    net = run(IdiotypicArbiter(IdiotypicConfig(stall=True, stall_memory_s=10.0)))
    assert len(set(net[50:])) >= 3 > len(set(table[50:]))
