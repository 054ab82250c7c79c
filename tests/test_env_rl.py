"""What a learner needs from the envs as shipped: reward options whose parts sum to the reward, one truncation
penalty however the limit is set, decision rates, curriculum starts, normalised spaces, action masks that agree
with the observation's, the flat and RL ids under ``check_env``, and the deprecated aliases."""

from __future__ import annotations

import copy
import math
import warnings

import gymnasium
import numpy as np
import pytest

import immunav.framework  # noqa: F401 - registers the ids
from immunav.framework import gym_env, parallel_env
from immunav.framework.envs.gym_wrapper import TruncationPenalty
from immunav.framework.envs.registration import RL_DEFAULTS
from immunav.framework.envs.rewards import DEFAULT_WEIGHTS, PARTS, REWARDS, reward_weights
from immunav.framework.envs.starts import door_distance

KIN = {"motion": "kinematic"}


def _rollout(env, seed: int, steps: int, rng: np.random.Generator):
    env.reset(seed=seed)
    out = []
    for _ in range(steps):
        mask = env.unwrapped.action_masks().astype(np.int8)
        _obs, r, term, trunc, info = env.step(int(rng.choice(np.flatnonzero(mask))))
        out.append((r, info, term, trunc))
        if term or trunc:
            break
    return out


@pytest.mark.parametrize("reward", REWARDS)
def test_each_reward_options_parts_sum_to_the_reward(reward):
    env = gym_env(reward=reward, max_episode_s=20.0, **KIN)
    rng = np.random.default_rng(1000)
    steps = _rollout(env, 1000, 400, rng)
    assert steps, "no step taken"
    for r, info, *_ in steps:
        parts = info["reward_parts"]
        assert set(parts) <= set(PARTS)
        assert r == pytest.approx(sum(parts.values()), abs=1e-12)
    used = {k for _, info, *_ in steps for k in info["reward_parts"]}
    assert used == {k for k, w in reward_weights(reward).items() if w != 0}
    env.close()


def test_progress_is_the_decrease_of_the_true_door_distance_and_a_pass_pays_the_bonus():
    env = gym_env(reward="progress", **KIN)
    env.reset(seed=3, options={"start_poses": (0.0, 0.3, math.pi / 2)})  # below the door, facing it
    sim = env.unwrapped.parallel.sim
    d0 = door_distance(sim.arena, *sim.world.robots[0].pose[:2])
    total_progress, passed = 0.0, False
    for _ in range(200):
        _, _r, term, _trunc, info = env.step(3)  # forward
        total_progress += info["reward_parts"].get("progress", 0.0)
        if term:
            passed = True
            assert info["reward_parts"]["pass"] == DEFAULT_WEIGHTS["progress"]["pass"]
            break
    assert passed and info["passed"]
    assert total_progress == pytest.approx(5.0 * d0, rel=1e-9)  # 5 per metre, down to 0 on passing
    env.close()


def test_success_reward_is_one_minus_point_nine_t_over_T_on_passing_and_zero_otherwise():
    env = gym_env(reward="success", max_episode_s=50.0, **KIN)
    env.reset(seed=3, options={"start_poses": (0.0, 0.3, math.pi / 2)})
    ret = 0.0
    while True:
        _, r, term, trunc, info = env.step(3)
        ret += r
        if term or trunc:
            break
    assert term and ret == pytest.approx(1 - 0.9 * info["time"] / 50.0)
    env.reset(seed=3, options={"start_poses": (0.0, -0.3, -math.pi / 2)})  # facing away, standing still
    rets = []
    while True:
        _, r, term, trunc, info = env.step(7)  # search
        rets.append(r)
        if term or trunc:
            break
    assert trunc or sum(rets) > 0
    if trunc:
        assert sum(rets) == 0.0
    env.close()


def test_the_fitness_option_still_ranks_runs_as_l_f():
    env = parallel_env(n_robots=2, reward="fitness", max_episode_s=None, **KIN)
    env.reset(seed=5)
    ret = dict.fromkeys(env.possible_agents, 0.0)
    rng = np.random.default_rng(1001)
    while env.agents:
        acts = {a: int(rng.choice(np.flatnonzero(env.action_mask_of(a)))) for a in env.agents}
        _, rew, *_ = env.step(acts)
        for a, r in rew.items():
            ret[a] += r
        if env.sim.time > 60:  # the paper's fitness needs the scenario's own limit: stop a long one by passing
            break
    for a in env.possible_agents:
        m = env.metrics(a)
        if m.passed:
            assert ret[a] == pytest.approx(-1.0 / (1000.0 * m.fitness), abs=1e-9)
    env.close()


def _limited(how: str):
    """One-door (fitness reward) whose episodes are cut at 30 decisions, the limit set as ``how`` says."""
    if how == "max_cycles":
        return gymnasium.make("immunav/OneDoor-v0", max_cycles=30, **KIN)
    if how == "max_episode_s":
        return gymnasium.make("immunav/OneDoor-v0", max_episode_s=3.0, **KIN)
    if how == "make":  # Gymnasium's TimeLimit, shorter than the env's own limit
        return gymnasium.make("immunav/OneDoor-v0", max_episode_steps=30, **KIN)
    if how == "make-and-max_cycles":  # the smaller of the two
        return gymnasium.make("immunav/OneDoor-v0", max_episode_steps=30, max_cycles=500, **KIN)
    if how == "spec":  # the spec's own max_episode_steps
        spec = copy.deepcopy(gymnasium.spec("immunav/OneDoor-v0"))
        spec.max_episode_steps = 30
        return gymnasium.make(spec, **KIN)
    if how == "make-and-wrapper":  # TruncationPenalty over it adds nothing more
        return TruncationPenalty(gymnasium.make("immunav/OneDoor-v0", max_episode_steps=30, **KIN))
    vec = "vector_entry_point" if how == "make_vec" else "sync"
    return gymnasium.make_vec("immunav/OneDoor-v0", 1, vectorization_mode=vec, max_episode_steps=30, **KIN)


_HOWS = ["max_cycles", "max_episode_s", "make", "make-and-max_cycles", "spec", "make-and-wrapper", "make_vec"]


@pytest.mark.parametrize("how", [*_HOWS, "make_vec-sync"])
def test_the_same_truncation_penalty_however_the_limit_is_set(how):
    env = _limited(how)
    vector = how.startswith("make_vec")
    start = {"start_poses": (0.0, -0.3, -math.pi / 2)}
    env.reset(seed=0, options=start)
    n = 0
    while True:
        n += 1
        _, r, term, trunc, info = env.step(np.array([7]) if vector else 7)
        if vector:
            r, term, trunc = float(r[0]), bool(term[0]), bool(trunc[0])
            info = {"reward_parts": {k: v[0] for k, v in info["reward_parts"].items() if not k.startswith("_")}}
        if term or trunc:
            break
    assert trunc and not term and n == 30
    assert info["reward_parts"]["truncation"] == -0.8 and r == pytest.approx(-0.8 - 0.1 / 1000)
    env.close()


def test_a_make_limit_longer_than_the_envs_own_or_none_leaves_the_envs_own():
    assert gymnasium.make("immunav/OneDoorRL-v0", max_episode_steps=-1, **KIN).unwrapped.parallel.max_cycles is None
    long = gymnasium.make("immunav/OneDoorRL-v0", max_episode_steps=5000, max_cycles=40, **KIN)
    assert long.unwrapped.parallel.max_cycles == 40
    assert gym_env(**KIN).parallel.max_cycles is None  # not made by gymnasium.make: no limit read


def test_decision_hz_repeats_each_action_over_whole_control_periods():
    env = gym_env(decision_hz=2, **KIN)
    assert env.unwrapped.parallel.action_repeat == 5 and env.metadata["render_fps"] == 2
    env.reset(seed=0)
    _, r, *_, info = env.step(3)
    assert info["time"] == pytest.approx(0.5) and r == pytest.approx(-0.5 / 1000)
    assert gym_env(action_repeat=3, **KIN).unwrapped.parallel.action_repeat == 3
    with pytest.raises(ValueError, match="decision_hz must divide the control rate"):
        gym_env(decision_hz=3, **KIN)
    with pytest.raises(ValueError, match="not both"):
        gym_env(decision_hz=2, action_repeat=5, **KIN)
    env.close()


def test_curriculum_starts_by_distance_and_anywhere_are_seeded_and_in_range():
    env = gym_env(start=(0.1, 0.25), **KIN)
    sim = env.unwrapped.parallel.sim
    poses = []
    for seed in range(5):
        env.reset(seed=seed)
        x, y, _ = sim.world.robots[0].pose
        assert 0.1 <= door_distance(sim.arena, x, y) <= 0.25 + 1e-6
        poses.append((x, y))
    env.reset(seed=0)
    assert tuple(sim.world.robots[0].pose[:2]) == pytest.approx(poses[0])  # one seed, one start
    env.reset(seed=0, options={"start": "anywhere"})
    assert sim.world.robots[0].pose[1] > -0.5
    env.reset(seed=0, options={"start": "scenario"})
    assert sim.world.robots[0].pose[1] < 0  # region B
    with pytest.raises(ValueError, match="start must be"):
        env.reset(seed=0, options={"start": "near"})
    with pytest.raises(ValueError, match="no free start"):
        gym_env(start=(50.0, 60.0), **KIN).reset(seed=0)
    env.close()


def test_normalised_observations_and_wheel_actions():
    env = gym_env(normalize_obs=True, action_mask=False, **KIN)
    space = env.observation_space
    assert space.high.max() == 1.0 and space.low.min() == -1.0
    obs, _ = env.reset(seed=0)
    assert space.contains(obs)
    env.close()
    env = gym_env(action_type="wheels", normalize_actions=True, **KIN)
    assert env.action_space.low.tolist() == [-1, -1] and env.action_space.high.tolist() == [1, 1]
    env.reset(seed=0)
    before = env.unwrapped.parallel.sim.world.robots[0].pose.copy()
    env.step(np.array([1.0, 1.0], np.float32))  # full speed ahead
    moved = np.hypot(*(env.unwrapped.parallel.sim.world.robots[0].pose[:2] - before[:2]))
    assert moved > 0.005
    with pytest.raises(ValueError, match="normalize_actions=True needs action_type='wheels'"):
        gym_env(normalize_actions=True)
    env.close()


def test_action_masks_agree_with_the_observations_mask():
    env = gym_env(**KIN)
    obs, _ = env.reset(seed=2)
    rng = np.random.default_rng(1002)
    refused = 0
    for _ in range(150):
        m = env.unwrapped.action_masks()
        assert m.dtype == bool and np.array_equal(m, obs["action_mask"].astype(bool))
        refused += int(not m.all())
        obs, *_ = env.step(int(rng.choice(np.flatnonzero(m))))
    assert refused > 0  # a turn ran to its end at least once, so a mask other than all-ones was checked
    penv = parallel_env(n_robots=2, **KIN)
    obs, _ = penv.reset(seed=2)
    for a in penv.agents:
        assert np.array_equal(penv.action_mask_of(a), obs[a]["action_mask"])
    with pytest.raises(ValueError, match="behaviour actions"):
        gym_env(action_type="wheels", **KIN).action_masks()
    env.close()


@pytest.mark.parametrize("gid", ["immunav/OneDoorFlat-v0", "immunav/OneDoorRL-v0"])
def test_flat_and_rl_ids_pass_check_env_with_its_defaults_headless(gid, monkeypatch):
    from gymnasium.utils.env_checker import check_env

    monkeypatch.delenv("DISPLAY", raising=False)
    env = gymnasium.make(gid, motion="kinematic")
    assert isinstance(env.observation_space, gymnasium.spaces.Box)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the checker's advice (e.g. on float32 bounds), not failures
        check_env(env.unwrapped)  # the render check included
    env.close()


def test_rl_id_defaults_and_steps():
    env = gymnasium.make("immunav/OneDoorRL-v0")
    base = env.unwrapped.parallel
    assert base.options.reward == RL_DEFAULTS["reward"] and base.options.normalize_obs
    assert env.spec.max_episode_steps == 1000  # 100 s at 10 decisions per second
    env.close()
    env = gymnasium.make("immunav/OneDoor-v0")  # the paper's id unchanged
    assert env.unwrapped.parallel.options.reward == "fitness" and env.spec.max_episode_steps == 10_000
    env.close()


def test_bad_options_are_errors_that_name_the_value():
    with pytest.raises(ValueError, match="reward must be one of"):
        gym_env(reward="shaped")
    with pytest.raises(ValueError, match=r"unknown part\(s\) \['speed'\]"):
        gym_env(reward="progress", reward_weights={"speed": 1})
    with pytest.raises(ValueError, match="finite number"):
        gym_env(reward_weights={"pass": math.inf})
    with pytest.raises(TypeError, match="unknown env option"):
        gym_env(rewards="progress")
    with pytest.raises(ValueError, match="max_episode_s"):
        gym_env(max_episode_s=-1)


def test_reward_weights_replace_the_defaults():
    env = gym_env(reward="success", reward_weights={"collision": -0.05}, **KIN)
    assert env.unwrapped.parallel.reward_fn.weights["collision"] == -0.05
    assert env.unwrapped.parallel.reward_fn.weights["success"] == 1.0
    env.close()
