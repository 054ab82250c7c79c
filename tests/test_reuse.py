"""What makes many short episodes fast without changing them: a world's bodies reused from episode to episode
(replays stay bit-identical) and the compiled idiotypic network (equal to its numpy specification)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from immunav.agents.idiotypic import Dynamics, Network
from immunav.framework import SimConfig, Simulation, WorldConfig, arbiters, scenarios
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
        ("arena-v0", "kinematic", "random", 3),
    ],
    ids=lambda v: str(v),
)
def test_a_seed_replays_bit_identically_after_fifty_other_seeds(scenario, motion, arbiter, robots):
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
    np.testing.assert_array_equal(first[0], fresh[seeds[0]][0])
    for s in seeds:
        np.testing.assert_array_equal(again[s][0], fresh[s][0])  # every pose of every robot at every step
        assert again[s][1] == fresh[s][1]
    if arbiter == "random":
        assert sum(fresh[s][1] for s in seeds) > 0  # the replays did include collisions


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
    for call in (lambda: net.advance(net.c, y), lambda: net.advance_pair(net.c, y)):
        with pytest.raises(ValueError, match="finite"):
            call()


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
