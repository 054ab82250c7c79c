"""What makes many short episodes fast without changing them: a world's bodies reused from episode to episode
(replays stay bit-identical) and the compiled idiotypic network (equal to its numpy specification)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from immunav.agents.idiotypic import Dynamics, Network
from immunav.framework import Protocol, SimConfig, Simulation, WorldConfig, arbiters, scenarios
from immunav.framework.runner.episode import run_episode


def _poses(sim: Simulation, arbiter: str, seed: int, n: int) -> tuple[np.ndarray, int]:
    arbs = [arbiters().create(arbiter) for _ in range(n)]
    r = run_episode(sim.scenario, arbs, seed, sim.config, sim=sim, record=True)
    return r.trajectory, sum(m.collisions for m in r.robots)


@pytest.mark.parametrize(
    "scenario, motion, arbiter, robots",
    [
        ("one-door", "dynamic", "random", 1),  # the random arbiter hits walls: contacts are replayed too
        ("one-door", "kinematic", "random", 1),
        ("one-door", "dynamic", "idiotypic", 1),  # passes: its body was removed and is built again
        ("one-door", "kinematic", "idiotypic", 1),  # passes: its body was parked and is moved back
        ("cluttered", "dynamic", "random", 1),  # a new layout per seed: the client is cleared and rebuilt
        ("arena-v0", "dynamic", "random", 3),
        ("one-door", "dynamic", "random", 4),  # four in 1 m x 1 m: they bump into each other
        ("arena-v0", "kinematic", "random", 3),
        ("one-door", "dynamic", "random-clear-7", 1),  # the client cleared every 7 wheeled rebuilds
    ],
    ids=lambda v: str(v),
)
def test_a_seed_replays_bit_identically_after_fifty_other_seeds(scenario, motion, arbiter, robots, monkeypatch):
    clearing = arbiter.endswith("-clear-7")
    if clearing:
        from immunav.framework.sim.physics import PhysicsClient

        monkeypatch.setattr(PhysicsClient, "clear_every", 7)
        arbiter = "random"
    cfg = SimConfig(world=replace(WorldConfig(), motion=motion), time_limit=6.0)
    sc = scenarios().create(scenario)
    seeds = (3, 7)
    fresh = {}
    for s in seeds:  # each in a world of its own, built from nothing
        with Simulation(sc, robots, cfg, reuse_bodies=False) as sim:
            fresh[s] = _poses(sim, arbiter, s, robots)
    with Simulation(sc, robots, cfg) as sim:
        first = _poses(sim, arbiter, seeds[0], robots)
        for s in range(100, 150):
            _poses(sim, arbiter, s, robots)
        again = {s: _poses(sim, arbiter, s, robots) for s in seeds}
        if clearing:  # 53 resets: cleared 7 times on the way
            assert sim.world.physics._respawns < 7
    np.testing.assert_array_equal(first[0], fresh[seeds[0]][0])
    for s in seeds:
        np.testing.assert_array_equal(again[s][0], fresh[s][0])  # every pose of every robot at every step
        assert again[s][1] == fresh[s][1]
    if arbiter == "random":
        assert sum(fresh[s][1] for s in seeds) > 0  # the replays did include collisions
    if robots == 4 and arbiter == "random":  # ... between robots too
        assert any(c.other.startswith("robot_") for st in sim.world.robots for c in st.collisions)


def test_a_wheeled_team_replays_bit_identically_after_a_team_that_passed():
    """Four wheeled robots, after four of which two passed and left in the same client: the very poses of a
    fresh client. (Their bodies removed and built again, they did not: found with this policy's seeds 5 and 4.)"""
    sc = scenarios().create("one-door-v0")
    team = [arbiters().create("policy", {"model": "one-door-4robots"}) for _ in range(4)]
    cfg = SimConfig(protocol=Protocol(time_limit=10.0))
    with Simulation(sc, 4, cfg, reuse_bodies=False) as sim:
        fresh = run_episode(sc, team, 4, cfg, sim=sim, record=True).trajectory
    with Simulation(sc, 4, cfg) as sim:
        before = run_episode(sc, team, 5, cfg, sim=sim)
        assert [r.passed for r in before.robots] == [True, False, False, True]
        again = run_episode(sc, team, 4, cfg, sim=sim, record=True).trajectory
    np.testing.assert_array_equal(again, fresh)


def _random_network(rng: np.random.Generator, idiotope_scale: float) -> Network:
    n, m = 12, 9
    dyn = Dynamics(
        b=float(rng.uniform(0.2, 3)),
        k1=float(rng.uniform(0, 2)),
        k2=float(rng.uniform(0, 1)),
        time_scale=float(rng.uniform(0.5, 6)),
        substeps=int(rng.integers(1, 12)),
        c_min=float(rng.uniform(1e-4, 0.05)),
        c_total=float(rng.uniform(1, 3)),
    )
    return Network(rng.normal(0, 2, (n, m)), rng.normal(0, idiotope_scale, (n, n)), dyn)


@pytest.mark.parametrize("idiotope_scale", [0.0, 0.5, 3.0])
def test_compiled_network_equals_the_numpy_reference(idiotope_scale):
    rng = np.random.default_rng(12)
    for _ in range(150):
        net = _random_network(rng, idiotope_scale)
        c = rng.dirichlet(np.ones(12)) * net.dynamics.c_total
        y = (rng.random(9) < 0.4).astype(float) * rng.uniform(0.5, 1.5, 9)
        for idio in (True, False):
            np.testing.assert_allclose(net.advance(c, y, idio), net.advance_reference(c, y, idio), rtol=0, atol=1e-12)
        t = float(rng.uniform(0.1, 10))
        np.testing.assert_allclose(net.advance(c, y, time=t), net.advance_reference(c, y, time=t), rtol=0, atol=1e-12)
        with_idio, alone = net.advance_pair(c, y)
        ref_alone = net.advance_reference(c, y, idiotope=False)
        np.testing.assert_allclose(with_idio, net.advance_reference(c, y), rtol=0, atol=1e-12)
        top2 = np.sort(ref_alone)[-2:]
        if top2[1] - top2[0] > 1e-9:  # no near-tie: the winner without the idiotope is the reference's
            assert alone == int(np.argmax(ref_alone))


def test_compiled_network_rejects_non_finite_antigens():
    net = _random_network(np.random.default_rng(0), 1.0)
    y = np.zeros(9)
    y[4] = np.nan
    for call in (lambda: net.advance(net.c, y), lambda: net.advance_pair(net.c, y), lambda: net.decision(y)):
        with pytest.raises(ValueError, match="finite"):
            call()


def test_one_call_decision_equals_the_pair_and_the_lookup_table_bit_for_bit():
    """Network.decision (the arbiter's one compiled call) against advance_pair, argmax of the concentrations and
    argmax(paratope @ y), from the same state: the same concentrations bit for bit and the same three winners."""
    rng = np.random.default_rng(7)
    for k in range(300):
        net = _random_network(rng, (0.0, 0.5, 3.0)[k % 3])
        net.c = rng.dirichlet(np.ones(12)) * net.dynamics.c_total
        flags = rng.random(9) < 0.4
        y = flags if k % 2 else flags.astype(float)  # the flags as they come, or as numbers
        bias = None if k % 4 < 2 else -rng.uniform(0, 3, 12) * (rng.random(12) < 0.3)
        c0 = net.c.copy()
        want_c, want_alone = net.advance_pair(c0, flags.astype(float), bias)
        winner, alone, plain = net.decision(y, bias)
        assert np.array_equal(net.c, want_c) and not np.shares_memory(net.c, c0)
        assert (winner, alone) == (int(np.argmax(want_c)), want_alone)
        assert plain == int(np.argmax(net.paratope @ flags.astype(float)))


def test_the_lookup_tables_winner_under_an_exact_tie_is_numpys_as_the_lookup_arbiter_ranks():
    """Two antibodies whose affinity sums tie exactly: the rounding of the sum picks the winner, and the one
    the network reports as the table's (its differs_argmax statistic) is the one numpy's product (and so the
    ``lookup`` arbiter) picks, not a sequential sum's."""
    from immunav.agents.idiotypic.network import Dynamics, Network

    P = np.full((12, 9), -1.0)
    P[4] = [-0.2, 0.8, -0.8, 0.6, 0.2, -0.2, 0.3, -0.5, 0.7]
    P[8] = [-0.1, 0.3, 0.4, 0.5, -0.2, -0.4, 0.8, -0.9, 0.0]
    y = np.array([0, 1, 1, 1, 1, 0, 1, 0, 1], bool)
    loop = [sum(P[i, p] * float(y[p]) for p in range(9)) for i in (4, 8)]
    numpy_sums = P @ y.astype(float)
    assert loop[0] == loop[1]  # a sequential sum keeps the tie (numpy's product may not, by its rounding)
    net = Network(P, np.zeros((12, 12)), Dynamics())
    assert net.decision(y)[2] == int(np.argmax(numpy_sums))
    with pytest.raises(ValueError, match="9 numbers"):
        net.decision(np.ones(5, bool))


def test_culled_robot_rays_equal_the_full_cast_bit_for_bit():
    """Robot-robot sensing culled by distance and angle reads exactly what testing every ray against every
    other robot reads, from sparse to touching crowds of up to 64."""
    from immunav.framework.sim import kernels
    from immunav.framework.sim.sensors import LaserSpec, SensorLayout, SonarSpec

    lay = SensorLayout(LaserSpec(), SonarSpec())
    rng = np.random.default_rng(5)
    boxes = np.array([[-1.6, -1.6, 1.6, -1.5], [-1.6, 1.5, 1.6, 1.6]])
    circles = np.array([[0.3, 0.2, 0.05]])
    blocked = 0
    for trial in range(200):
        n = int(rng.integers(2, 65))
        poses = np.column_stack([rng.uniform(-1.5, 1.5, n), rng.uniform(-1.5, 1.5, n), rng.uniform(-np.pi, np.pi, n)])
        if trial % 3 == 0:
            poses[:, :2] *= 0.15  # a crowd: discs touching and overlapping
        full = kernels.cast_rays(poses, lay.cos_off, lay.sin_off, lay.max_ranges, boxes, circles, 0.06, True)
        culled = kernels.cast_rays(poses, lay.cos_off, lay.sin_off, lay.max_ranges, boxes, circles, 0.06, False)
        static = culled.copy()
        kernels.robots_block_rays(
            culled, poses, lay.cos_off, lay.sin_off, lay.sorted_off, lay.order, 0.06, lay.cast_range
        )
        np.testing.assert_array_equal(culled, full)
        blocked += int((culled < static).sum())
    assert blocked > 10_000  # the robots did block many rays


def _cast_reference(poses, cos_off, sin_off, ray_max, boxes, circles, radius, robots_block):
    """The planar cast ray by ray in plain Python (the compiled kernel loops elements outside, rays inside)."""
    import math

    out = np.empty((len(poses), len(cos_off)))
    for i, (ox, oy, yaw) in enumerate(poses.tolist()):
        ch, sh = math.cos(yaw), math.sin(yaw)
        for k, (co, so) in enumerate(zip(cos_off.tolist(), sin_off.tolist())):
            dx, dy = ch * co - sh * so, sh * co + ch * so
            best = float(ray_max[k])
            ix = 1.0 / dx if dx != 0.0 else 1e300
            iy = 1.0 / dy if dy != 0.0 else 1e300
            for x0, y0, x1, y1 in boxes.tolist():
                t1, t2, t3, t4 = (x0 - ox) * ix, (x1 - ox) * ix, (y0 - oy) * iy, (y1 - oy) * iy
                tnear, tfar = max(min(t1, t2), min(t3, t4)), min(max(t1, t2), max(t3, t4))
                if tnear <= tfar and 0.0 < tnear < best:
                    best = tnear
            discs = [tuple(c) for c in circles.tolist()]
            if robots_block:
                discs += [(px, py, radius) for j, (px, py, _) in enumerate(poses.tolist()) if j != i]
            for cx, cy, r in discs:
                fx, fy = ox - cx, oy - cy
                bb = dx * fx + dy * fy
                disc = bb * bb - (fx * fx + fy * fy - r * r)
                if disc >= 0.0:
                    t = -bb - math.sqrt(disc)
                    if 0.0 < t < best:
                        best = t
            out[i, k] = best
    return out


def test_compiled_cast_equals_the_ray_by_ray_reference_bit_for_bit():
    """The vectorised cast reads exactly what the ray-by-ray loop reads: random boxes, circles, robots (axis-
    aligned headings included, where a ray's direction has an exact zero)."""
    from immunav.framework.sim import kernels
    from immunav.framework.sim.sensors import LaserSpec, SensorLayout, SonarSpec

    lay = SensorLayout(LaserSpec(), SonarSpec())
    rng = np.random.default_rng(8)
    hits = 0
    for trial in range(120):
        n = int(rng.integers(1, 4))
        poses = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(-4, 4, n)])
        if trial % 5 == 0:
            poses[0, 2] = 0.0
        span = 1.5 if trial % 2 else 4.0  # odd trials: elements out of every ray's reach too (skipped by the cast)
        lo = rng.uniform(-span, span, (int(rng.integers(0, 8)), 2))
        boxes = np.column_stack([lo, lo + rng.uniform(0.01, 1.0, lo.shape)])
        circles = np.column_stack([rng.uniform(-span, span, (3, 2)), rng.uniform(0.02, 0.3, 3)])
        circles = circles[: int(rng.integers(0, 4))]
        for block in (False, True):
            args = (poses, lay.cos_off, lay.sin_off, lay.max_ranges, boxes, circles, 0.1, block)
            got = kernels.cast_rays(*args)
            np.testing.assert_array_equal(got, _cast_reference(*args))
            hits += int((got < lay.max_ranges).sum())
    assert hits > 5_000  # most rays hit something


def test_start_region_draw_is_generator_choice_bit_for_bit():
    """Scenario.sample_starts picks a region with choice's own algorithm: the same index and the same generator
    state afterwards as ``Generator.choice(k, p=areas / areas.sum())``, for 1 to 5 regions of random areas."""
    meta = np.random.default_rng(3)
    for _ in range(2000):
        k = int(meta.integers(1, 6))
        areas = meta.uniform(0.01, 2.0, k)
        cdf = (areas / areas.sum()).cumsum()
        cdf /= cdf[-1]
        seed = int(meta.integers(1 << 30))
        a, b = np.random.default_rng(seed), np.random.default_rng(seed)
        assert int(cdf.searchsorted(b.random(), side="right")) == int(a.choice(k, p=areas / areas.sum()))
        assert a.bit_generator.state == b.bit_generator.state


def test_clearances_equal_the_plain_loop_bit_for_bit():
    """The robots' clearances skip far pairs by a squared-distance bound: the same values as hypot over every
    pair (compiled alike: numba's hypot is not CPython's to the last bit), for crowds, overlaps, lone robots and
    rooms without elements."""
    import math

    from numba import njit

    from immunav.framework.sim import kernels

    @njit
    def plain(poses, boxes, circles, robot_radius, active):
        n = poses.shape[0]
        out = np.empty(n)
        for i in range(n):
            best = kernels.static_clearance(poses[i, 0], poses[i, 1], boxes, circles, 0.0)
            for j in range(n):
                if j != i and active[j]:
                    d = math.hypot(poses[i, 0] - poses[j, 0], poses[i, 1] - poses[j, 1]) - robot_radius
                    if d < best:
                        best = d
            out[i] = best - robot_radius
        return out

    rng = np.random.default_rng(9)
    for trial in range(200):
        n = int(rng.integers(1, 40))
        span = (0.2, 1.0, 5.0)[trial % 3]
        poses = np.column_stack([rng.uniform(-span, span, (n, 2)), np.zeros(n)])
        lo = rng.uniform(-2, 2, (int(rng.integers(0, 5)), 2))
        boxes = np.column_stack([lo, lo + rng.uniform(0.01, 1.0, lo.shape)])
        circles = np.column_stack([rng.uniform(-2, 2, (2, 2)), rng.uniform(0.02, 0.3, 2)])[: int(rng.integers(0, 3))]
        active = rng.random(n) < 0.8
        args = (poses, boxes, circles, 0.06, active)
        np.testing.assert_array_equal(kernels.clearances(*args), plain(*args))


def test_the_window_bearing_is_within_its_stated_error():
    """The ray windows' bearing (an approximate atan2) is within 2e-6 rad of atan2 everywhere on the circle, at
    every scale, axes and zero included: far inside the windows' 1 mrad margin."""
    import math

    from immunav.framework.sim import kernels

    approx = kernels._atan2_approx.py_func
    worst = 0.0
    for t in np.linspace(-math.pi, math.pi, 20_001):
        for r in (1e-6, 0.07, 1.0, 300.0):
            y, x = r * math.sin(t), r * math.cos(t)
            worst = max(worst, abs(approx(y, x) - math.atan2(y, x)))
    for y, x in ((0.0, 1.0), (1.0, 0.0), (0.0, -1.0), (-1.0, 0.0), (0.0, 0.0)):
        worst = max(worst, abs(approx(y, x) - math.atan2(y, x)))
    assert worst < 2e-6
