"""Farmer's dynamics (paper eq. 2) and the default mapping's antigen-only behaviour."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from immunav.agents.idiotypic import Dynamics, Network, default_mapping
from immunav.framework import Antigen, Behaviour

A = Antigen


def _step(net: Network, y, idiotope: bool = True) -> int:
    """One decision: integrate and return the winner (what the arbiter does)."""
    net.c = net.advance(net.c, y, idiotope=idiotope)
    return int(np.argmax(net.c))


def _net(P, M=None, **dyn):
    P = np.asarray(P, dtype=float)
    M = np.zeros((P.shape[0], P.shape[0])) if M is None else M
    return Network(P, M, Dynamics(**dyn))


def test_without_stimulation_concentration_decays_at_rate_k2():
    net = _net(np.zeros((3, 2)), k2=0.3, c_min=1e-6, c_total=3.0)
    c0 = np.array([0.5, 0.2, 0.1])
    c = net.advance(c0, np.zeros(2), time=2.0)
    np.testing.assert_allclose(c, c0 * math.exp(-0.3 * 2.0), rtol=1e-9)
    np.testing.assert_allclose(c0 * net.rates(c0, np.zeros(2)), -0.3 * c0)  # dc/dt = -k2 c


def test_suppression_lowers_and_stimulation_raises():
    # antibody 0 recognises antibody 1 (idiotope[1, 0] > 0): 0 is stimulated by 1, 1 is suppressed by 0.
    M = np.zeros((2, 2))
    M[1, 0] = 0.5
    net = _net(np.zeros((2, 1)), M, k2=0.0, c_min=1e-6)
    c0 = np.array([0.3, 0.3])
    d = c0 * net.rates(c0, [0.0])
    assert d[0] > 0 and d[1] < 0
    none = c0 * _net(np.zeros((2, 1)), k2=0.0, c_min=1e-6).rates(c0, [0.0])
    assert d[0] > none[0] and d[1] < none[1]
    # an antigen with positive affinity raises its antibody, a negative one lowers it
    net2 = _net([[1.0], [-1.0]], k2=0.0, c_min=1e-6)
    d2 = c0 * net2.rates(c0, [1.0])
    assert d2[0] > 0 > d2[1]


@pytest.mark.parametrize("seed", range(5))
def test_concentrations_stay_finite_and_non_negative_for_any_input(seed):
    rng = np.random.default_rng(seed)
    P = rng.normal(0, 50, (12, 9))
    M = rng.normal(0, 50, (12, 12))
    net = Network(P, M, Dynamics(time_scale=20.0, substeps=2, k1=3.0))
    for _ in range(50):
        _step(net, rng.uniform(0, 10, 9))
        assert np.isfinite(net.c).all() and (net.c >= net.dynamics.c_min - 1e-12).all()
        assert net.c.sum() <= net.dynamics.c_total + 1e-9
    with pytest.raises(ValueError, match="finite"):
        net.advance(net.c, np.full(9, np.nan))
    with pytest.raises(ValueError, match="k2"):
        Dynamics(k2=-1.0)


def test_at_equilibrium_the_best_matching_antibody_wins():
    P = np.array([[1.0, 0.0], [0.4, 0.9], [0.0, 0.5]])
    net = _net(P)
    for _ in range(30):
        w = _step(net, [1.0, 0.0])
    assert w == 0 and net.c[0] > 0.9
    for _ in range(30):
        w = _step(net, [0.0, 1.0])
    assert w == 1


def _reference_assisted(a: set[Antigen]) -> set[Behaviour]:
    """What a careful reactive controller does with the assisted set (the design target of its paratope)."""
    B = Behaviour
    if A.STUCK in a:
        return {B.REVERSE} if A.OBSTACLE_BEHIND not in a else {B.TURN_LEFT_45, B.TURN_RIGHT_45}
    if A.OBJECT_CENTRE in a:
        if A.OBJECT_LEFT in a and A.OBJECT_RIGHT not in a:
            return {B.TURN_RIGHT_45}
        return {B.TURN_LEFT_45}
    if A.OBJECT_LEFT in a:
        return {B.FORWARD_RIGHT_25}
    if A.OBJECT_RIGHT in a:
        return {B.FORWARD_LEFT_25}
    return {B.REACH_TARGET} if A.TARGET_KNOWN in a else {B.SEARCH}


def _reference_primitive(a: set[Antigen]) -> set[Behaviour]:
    """The design target of the primitive set's paratope (``primitive_mapping.json``, docs/idiotypic.md §2)."""
    B = Behaviour
    if A.STUCK in a:
        return {B.REVERSE} if A.OBSTACLE_BEHIND not in a else {B.TURN_LEFT_45, B.TURN_RIGHT_45}
    known = A.TARGET_KNOWN in a
    if A.OBJECT_CENTRE in a:  # near a known door a small turn, else a 45° one, towards the free side
        if A.OBJECT_LEFT in a and A.OBJECT_RIGHT not in a:
            return {B.TURN_RIGHT_25} if known else {B.TURN_RIGHT_45}
        return {B.TURN_LEFT_25} if known else {B.TURN_LEFT_45}
    clutter, behind = A.CLUTTERED in a, A.OBSTACLE_BEHIND in a
    away = {B.FORWARD, B.REACH_TARGET} if behind else set()  # driving on also leaves what is behind
    if A.OBJECT_LEFT in a:
        return ({B.FORWARD_RIGHT_45} if clutter else {B.FORWARD_RIGHT_25}) | away
    if A.OBJECT_RIGHT in a:
        return ({B.FORWARD_LEFT_45} if clutter else {B.FORWARD_LEFT_25}) | away
    if behind:
        return {B.REACH_TARGET} if known else {B.FORWARD}
    return {B.REACH_TARGET} if known else {B.SEARCH}


def _situations():
    for known, open_, left, centre, right, stuck, behind in itertools.product([0, 1], repeat=7):
        a = {A.TARGET_KNOWN if known else A.TARGET_UNKNOWN, A.OPEN_SPACE if open_ else A.CLUTTERED}
        a |= {
            x
            for x, on in (
                (A.OBJECT_LEFT, left),
                (A.OBJECT_CENTRE, centre),
                (A.OBJECT_RIGHT, right),
                (A.STUCK, stuck),
                (A.OBSTACLE_BEHIND, behind),
            )
            if on
        }
        yield a


def _winners(behaviour_set: str):
    """(antigens present, antigen-only equilibrium winner) over the 128 consistent antigen combinations."""
    m = default_mapping(behaviour_set)
    net = Network(m.paratope, np.zeros_like(m.idiotope))
    for a in _situations():
        y = np.zeros(9)
        y[list(a)] = 1.0
        net.reset()
        for _ in range(20):
            w = _step(net, y, idiotope=False)
        yield a, Behaviour(w)


@pytest.mark.parametrize(
    "behaviour_set,reference", [("primitive", _reference_primitive), ("assisted", _reference_assisted)]
)
def test_default_paratope_alone_encodes_the_reactive_priorities(behaviour_set, reference):
    """In every one of the 128 consistent antigen combinations, the antigen-only equilibrium winner is the
    behaviour the mapping was designed to pick there."""
    bad = [(sorted(x.name for x in a), w.name) for a, w in _winners(behaviour_set) if w not in reference(a)]
    assert not bad, bad


def test_every_antibody_of_the_primitive_mapping_wins_somewhere():
    won = {w for _a, w in _winners("primitive")}
    assert won == set(Behaviour), sorted(b.name for b in set(Behaviour) - won)


def test_the_assisted_mapping_never_selects_five_antibodies():
    """Documented in docs/idiotypic.md §2: its planners leave no situation to forward, the small turns and the
    sharp arcs (forward can only win through the idiotope)."""
    won = {w for _a, w in _winners("assisted")}
    assert set(Behaviour) - won == {
        Behaviour.FORWARD,
        Behaviour.TURN_RIGHT_25,
        Behaviour.TURN_LEFT_25,
        Behaviour.FORWARD_RIGHT_45,
        Behaviour.FORWARD_LEFT_45,
    }
