"""Sub-envs stepped together (``LockstepArenas``) against the same sub-envs stepped one by one: identical play.

Every observation, reward, termination, truncation, info (values, dtypes and masks) and action mask of the native
vector env with ``lockstep=True`` equals ``lockstep=False``'s, step by step through autoresets, for the options
that change what a step does; and N simulations stepped together equal the same simulations stepped alone.
Speeds are measured by ``benchmarks/envs.py``, never here.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from immunav.framework import SimConfig, Simulation, WorldConfig, arbiters, scenarios
from immunav.framework.envs.vector import ImmunavVectorEnv
from immunav.framework.runner.lockstep import LockstepArenas, lockstep_unsupported


def _same(a, b, where: str) -> None:
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for key in a:
            _same(a[key], b[key], f"{where}.{key}")
        return
    assert type(a) is type(b), where
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, where
        if a.dtype == object:
            for u, v in zip(a.ravel(), b.ravel()):
                _same(u, v, where)
        else:
            assert np.array_equal(a, b), where
    else:
        assert a == b, where


def _decider(n: int, seed: int):
    """Actions for n sub-envs: an idiotypic arbiter on sub-env k's observation for odd k (so doors are passed
    and episodes terminate), a seeded random behaviour for even k."""
    rng = np.random.default_rng(seed)
    arbs = []
    for _ in range(n):
        a = arbiters().create("idiotypic")
        arbs.append(a)
    ready = [False] * n

    def act(vec: ImmunavVectorEnv) -> np.ndarray:
        out = rng.integers(0, 12, n)
        for k in range(1, n, 2):
            par = vec.envs[k].parallel
            obs = par.observation_of(par.possible_agents[0])
            if obs is None:
                continue
            if not ready[k]:
                arbs[k].setup(par.sim.arbiter_context)
                arbs[k].reset(par.sim.arbiter_rng(0))
                ready[k] = True
            out[k] = arbs[k].decide(obs)
        return out

    return act


CASES = {  # options, steps, whether a door must have been passed
    "flat-masked": ({"max_episode_s": 40.0}, 700, True),
    "same-step-limit": ({"action_mask": False, "max_episode_steps": 25, "autoreset_mode": AutoresetMode.SAME_STEP},
                        120, False),
    "dict-normalised": ({"obs_type": "dict", "normalize_obs": True, "max_episode_s": 5.0}, 120, False),
    "progress-repeat": ({"reward": "progress", "decision_hz": 5, "max_episode_s": 40.0}, 350, True),
    "success-two-door": ({"scenario": "two-door-v0", "reward": "success", "max_episode_s": 8.0}, 200, False),
    "random-room": ({"scenario": "random-room-v0", "max_episode_s": 4.0}, 120, False),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(CASES))
def test_sub_envs_stepped_together_play_as_stepped_one_by_one(case):
    options, steps, must_pass = CASES[case]
    kw = {"motion": "kinematic", **options}
    n = 4
    vecs = [ImmunavVectorEnv(n, lockstep=mode, **kw) for mode in (True, False)]
    together, alone = vecs
    try:
        assert together.lockstep_off is None and alone.lockstep_off == "lockstep=False"
        first = [v.reset(seed=[3000 + k for k in range(n)]) for v in vecs]
        _same(first[0][0], first[1][0], "reset obs")
        _same(first[0][1], first[1][1], "reset infos")
        act = _decider(n, 5)
        ends = passes = 0
        for t in range(steps):
            acts = act(together)
            a, b = together.step(acts), alone.step(acts)
            for name, x, y in zip(("obs", "rewards", "terms", "truncs", "infos"), a, b):
                _same(x, y, f"step {t} {name}")
            _same(together.action_masks(), alone.action_masks(), f"step {t} masks")
            ends += int((a[2] | a[3]).sum())
            passes += int(a[2].sum())
        assert ends >= 2  # autoresets were taken
        assert passes >= must_pass  # and, where the episodes are long enough, doors passed
        for k in range(n):
            m1, m2 = together.envs[k].parallel.metrics("robot_0"), alone.envs[k].parallel.metrics("robot_0")
            assert m1 == m2
    finally:
        for v in vecs:
            v.close()


def test_wheel_actions_stepped_together():
    kw = {"motion": "kinematic", "action_type": "wheels", "normalize_actions": True, "max_episode_s": 3.0}
    vecs = [ImmunavVectorEnv(3, lockstep=mode, **kw) for mode in (True, False)]
    try:
        for v in vecs:
            v.reset(seed=40)
        rng = np.random.default_rng(2)
        for t in range(60):
            acts = rng.uniform(-1.2, 1.2, (3, 2)).astype(np.float32)  # beyond the bounds: clipped alike
            for name, x, y in zip(("obs", "rew", "term", "trunc", "infos"), vecs[0].step(acts), vecs[1].step(acts)):
                _same(x, y, f"step {t} {name}")
        with pytest.raises(ValueError, match="NaN"):
            vecs[0].step(np.full((3, 2), np.nan))
    finally:
        for v in vecs:
            v.close()


def test_a_sub_env_stepped_alone_or_reset_by_call_stays_in_step():
    """A sub-env reset or stepped through its own API (``call``, ``envs[k]``) is taken back as it is."""
    kw = {"motion": "kinematic", "max_episode_s": 20.0}
    vecs = [ImmunavVectorEnv(2, lockstep=mode, **kw) for mode in (True, False)]
    try:
        for v in vecs:
            v.reset(seed=9)
            for _ in range(5):
                v.step(np.array([3, 8]))
            v.envs[1].step(2)  # sub-env 1 alone, on its bound arrays
            v.envs[0].reset(seed=77)  # sub-env 0 reset by its own code
        for t in range(30):
            acts = np.array([t % 12, (5 * t) % 12])
            for name, x, y in zip(("obs", "rew", "term", "trunc", "infos"), vecs[0].step(acts), vecs[1].step(acts)):
                _same(x, y, f"step {t} {name}")
    finally:
        for v in vecs:
            v.close()


def test_what_cannot_be_stepped_together_says_why():
    dyn = ImmunavVectorEnv(2, motion="dynamic")
    try:
        assert "dynamic" in dyn.lockstep_off
    finally:
        dyn.close()
    with pytest.raises(ValueError, match="cannot be stepped together: motion='dynamic'"):
        ImmunavVectorEnv(2, motion="dynamic", lockstep=True)
    with pytest.raises(ValueError, match="lockstep must be"):
        ImmunavVectorEnv(2, lockstep="yes")
    cfg = SimConfig(world=replace(WorldConfig(), motion="kinematic"))
    sims = [Simulation(scenarios().create("one-door"), n, cfg) for n in (1, 2, 1)]
    try:
        assert "2 robots" in lockstep_unsupported(sims)
        with pytest.raises(ValueError, match="2 robots"):
            LockstepArenas(sims)
        sims[0].reset(1)
        with pytest.raises(ValueError, match="simulation 1 has not been reset"):
            LockstepArenas([sims[0], sims[2]])
    finally:
        for s in sims:
            s.close()


@pytest.mark.parametrize("scenario", ["one-door", "two-door", "cluttered"])
def test_simulations_stepped_together_equal_each_stepped_alone(scenario):
    """Observations, poses, collisions and metrics of N one-robot simulations stepped together equal the same
    simulations stepped alone, through resets (which the lockstep takes back by itself)."""
    n, cfg = 4, SimConfig(world=replace(WorldConfig(), motion="kinematic"))
    alone = [Simulation(scenarios().create(scenario), 1, cfg) for _ in range(n)]
    together = [Simulation(scenarios().create(scenario), 1, cfg) for _ in range(n)]
    seeds = iter(range(5000, 6000))
    arbs: dict = {}

    def reset(k: int) -> None:
        s = next(seeds)
        for tag, sims in (("a", alone), ("b", together)):
            sims[k].reset(s)
            arb = arbiters().create("idiotypic" if k % 2 else "random")
            arb.setup(sims[k].arbiter_context)
            arb.reset(sims[k].arbiter_rng(0))
            arbs[tag, k] = arb

    for k in range(n):
        reset(k)
    lock = LockstepArenas(together)
    passed = collided = 0
    try:
        for t in range(500):
            for k in range(n):
                if alone[k].done():
                    passed += alone[k].metrics(0).passed
                    reset(k)
            live = [k for k in range(n) if not together[k].done()]
            beh: list[int | None] = [None] * n
            for k in live:
                alone[k].step(behaviours={0: arbs["a", k].decide(alone[k].observations[0])})
                beh[k] = arbs["b", k].decide(together[k].observations[0])
            lock.step(live, beh)
            for k in range(n):
                oa, ob = alone[k].observations[0], together[k].observations[0]
                assert (oa is None) == (ob is None), (t, k)
                if oa is not None:
                    assert np.array_equal(oa.readings.laser, ob.readings.laser), (t, k)
                    assert np.array_equal(oa.readings.sonar, ob.readings.sonar), (t, k)
                    assert oa.readings.clearance == ob.readings.clearance
                    assert np.array_equal(oa.antigens, ob.antigens) and np.array_equal(oa.odom, ob.odom), (t, k)
                    assert (oa.door, oa.sighting, oa.time, oa.stuck, oa.new_collision, oa.running) == (
                        ob.door, ob.sighting, ob.time, ob.stuck, ob.new_collision, ob.running), (t, k)  # fmt: skip
                ra, rb = alone[k].world.robots[0], together[k].world.robots[0]
                assert np.array_equal(ra.pose, rb.pose) and ra.collisions == rb.collisions, (t, k)
                assert alone[k].metrics(0) == together[k].metrics(0), (t, k)
        collided = sum(len(s.world.robots[0].collisions) for s in alone)
        assert passed >= 2 and collided >= 1  # the cases that matter were met
    finally:
        for s in alone + together:
            s.close()


@pytest.mark.parametrize(
    "options",
    [
        {"max_episode_s": 30.0},
        {"action_type": "wheels", "normalize_actions": True, "max_episode_s": 3.0},
        {"reward": "progress", "obs_type": "dict", "max_episode_s": 5.0},
    ],
)
def test_the_single_env_step_equals_the_parallel_env_of_one_robot(options):
    """``SingleRobotEnv.step``'s path for one robot and one period (``_step_one``) gives what the ParallelEnv's
    own step gives its one agent: observations, rewards, ends and infos, actions None included."""
    from immunav.framework.envs.gym_wrapper import SingleRobotEnv
    from immunav.framework.envs.pz_env import ImmunavParallelEnv

    kw = {"motion": "kinematic", **options}
    single, par = SingleRobotEnv("one-door-v0", **kw), ImmunavParallelEnv("one-door-v0", 1, **kw)
    try:
        assert single.parallel._one_period
        o1, i1 = single.reset(seed=21)
        o2, i2 = par.reset(seed=21)
        _same(o1, o2["robot_0"], "reset obs")
        _same(i1, i2["robot_0"], "reset info")
        rng = np.random.default_rng(3)
        arb = arbiters().create("idiotypic")
        arb.setup(par.sim.arbiter_context)
        arb.reset(par.sim.arbiter_rng(0))
        wheels = options.get("action_type") == "wheels"
        ends = 0
        for t in range(400):
            if t % 17 == 5:
                act = None
            elif wheels:
                act = rng.uniform(-1, 1, 2)
            else:
                act = int(arb.decide(par.observation_of("robot_0")))
            a = single.step(act)
            obs, rew, term, trunc, info = par.step({"robot_0": act})
            b = (obs["robot_0"], rew["robot_0"], term["robot_0"], trunc["robot_0"], info["robot_0"])
            for name, x, y in zip(("obs", "rew", "term", "trunc", "info"), a, b):
                _same(x, y, f"step {t} {name}")
            if a[2] or a[3]:
                ends += 1
                seed = 100 + t
                single.reset(seed=seed)
                par.reset(seed=seed)
                arb.reset(par.sim.arbiter_rng(0))
        assert ends >= 1
    finally:
        single.close()
        par.close()


@pytest.mark.parametrize("reward", ["fitness", "success", "progress"])
def test_rewards_of_decisions_going_on_equal_each_decisions_parts(reward):
    from immunav.framework.envs.rewards import RewardFunction

    fn = RewardFunction(reward, {"collision": -0.25, "pass": 2.0})
    rng = np.random.default_rng(0)
    time_s = rng.choice([0.1, 0.2, 0.30000000000000004, 0.0], 64)
    collisions = rng.integers(0, 3, 64)
    got = fn.parts_going_on(time_s, collisions)
    if reward == "progress":
        assert got is None  # the distance to a door is per robot: each decision's own parts
        return
    for k in range(64):
        want = fn.parts(time_s=float(time_s[k]), collisions=int(collisions[k]), truncated=False, progress_m=0.0,
                        passed=False, pass_time_s=None, time_limit_s=100.0)  # fmt: skip
        assert list(want) == list(got)
        for key, v in want.items():
            assert got[key][k] == v and np.signbit(got[key][k]) == np.signbit(v), (key, k)


def test_an_agents_info_has_the_documented_keys_in_order():
    """The vector env batches infos by position (``INFO_KEYS``): each agent's info keeps that order."""
    from immunav.framework.envs.pz_env import INFO_KEYS, ImmunavParallelEnv

    env = ImmunavParallelEnv("one-door-v0", 2, motion="kinematic")
    try:
        _, infos = env.reset(seed=0)
        assert all(tuple(info) == INFO_KEYS for info in infos.values())
        _, _, _, _, infos = env.step({a: 3 for a in env.agents})
        assert all(tuple(info) == (*INFO_KEYS, "reward_parts") for info in infos.values())
    finally:
        env.close()
