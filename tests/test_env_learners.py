"""What learners need from the envs: action masks that say what takes effect, robots kept until the episode ends
(SuperSuit's vector chain without black_death), envs that pickle into a worker, and placed starts."""

from __future__ import annotations

import math
import pickle
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test

import immunav.framework.envs.pz_env as pz
from immunav.framework import Behaviour, SimConfig, WorldConfig, gym_env, parallel_env

KIN = {"motion": "kinematic"}


def _door_policy(obs: dict) -> int:
    """Reach the door once it is recognised, search for it before (flat observation's door flag)."""
    flat = obs["observation"] if isinstance(obs, dict) else obs
    return int(Behaviour.REACH_TARGET if flat[pz.FLAT_LAYOUT["door"]][0] > 0.5 else Behaviour.SEARCH)


# ---------------------------------------------------------------------------------------------- action masks
def test_masked_api_tests_pass_with_robots_kept_too():
    for finished in ("remove", "keep"):
        env = parallel_env(n_robots=3, finished=finished, **KIN)
        assert "action_mask" in env.observation_space("robot_0").spaces
        parallel_api_test(env, num_cycles=300)
        env.close()
        api_test(pz.env(n_robots=2, finished=finished, **KIN), num_cycles=300)


def test_the_mask_says_exactly_which_actions_take_effect():
    env = parallel_env(n_robots=2, **KIN)
    rng = np.random.default_rng(0)
    obs, infos = env.reset(seed=5)
    assert all(i["action_applied"] is None for i in infos.values())
    seen = {"locked": 0, "ignored": 0, "applied": 0}
    for _ in range(400):
        if not env.agents:
            obs, _ = env.reset()
        acts = {a: int(rng.integers(12)) for a in env.agents}
        masks = {a: obs[a]["action_mask"] for a in env.agents}
        obs, _, _, _, infos = env.step(acts)
        for a, act in acts.items():
            m = masks[a]
            assert m.dtype == np.int8 and m.sum() in (1, 12)
            seen["locked"] += int(m.sum() == 1)
            assert infos[a]["action_applied"] == bool(m[act]), (a, act, m)
            seen["ignored" if not m[act] else "applied"] += 1
    assert seen["locked"] > 20 and seen["ignored"] > 10 and seen["applied"] > 100, seen
    env.close()


def test_wheel_actions_have_no_mask_and_asking_for_one_is_an_error():
    env = parallel_env(n_robots=1, action_type="wheels", **KIN)
    assert env.observation_space("robot_0").shape == (202,)
    env.close()
    with pytest.raises(ValueError, match="action_mask=True needs action_type='behaviour'"):
        parallel_env(n_robots=1, action_type="wheels", action_mask=True)
    with pytest.raises(ValueError, match="finished must be 'remove' or 'keep'"):
        parallel_env(finished="stay")


# ---------------------------------------------------------------------------------------------- finished="keep"
def test_kept_robots_are_placeholders_until_the_whole_episode_ends():
    env = parallel_env(n_robots=3, finished="keep", max_cycles=400, **KIN)
    obs, _ = env.reset(seed=2)
    passed_at: dict[str, int] = {}
    for step in range(1, 401):
        obs, rew, term, trunc, infos = env.step({a: _door_policy(obs[a]) for a in env.agents})
        over = not env.agents
        for a in env.possible_agents:
            if infos[a]["passed"] and a not in passed_at:
                passed_at[a] = step
                assert rew[a] < 0  # its last step still costs time
            elif a in passed_at:  # a placeholder: zero observation, reward 0, every action allowed
                assert rew[a] == 0.0 and not infos[a]["active"] and not infos[a]["action_applied"]
                assert not obs[a]["observation"].any() and obs[a]["action_mask"].all()
            assert term[a] == (over and infos[a]["passed"]) and trunc[a] == (over and not infos[a]["passed"])
        if over:
            break
        assert env.agents == env.possible_agents
    assert len(passed_at) >= 2 and len(set(passed_at.values())) >= 2, passed_at  # robots finished at different steps
    env.close()


def test_returns_are_the_same_whether_robots_are_kept_or_removed():
    returns = {}
    for finished in ("remove", "keep"):
        env = parallel_env(n_robots=3, finished=finished, max_cycles=300, **KIN)
        obs, _ = env.reset(seed=4)
        ret = dict.fromkeys(env.possible_agents, 0.0)
        while env.agents:
            obs, rew, *_ = env.step({a: _door_policy(obs[a]) for a in env.agents})
            for a, r in rew.items():
                ret[a] += r
        returns[finished] = ret
        env.close()
    assert returns["remove"] == pytest.approx(returns["keep"], abs=1e-12)


def _supersuit_chain(finished: str, max_cycles: int):
    ss = pytest.importorskip("supersuit", reason="SuperSuit is not installed (pip install 'immunav[rl]')")
    env = parallel_env(n_robots=2, finished=finished, max_cycles=max_cycles, **KIN)
    vec = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(env), 2, num_cpus=0, base_class="gymnasium")
    env.close()
    return vec


def test_supersuit_vector_chain_runs_over_episode_ends_by_passing_and_by_truncation():
    vec = _supersuit_chain("keep", max_cycles=60)
    obs, _ = vec.reset(seed=0)
    ends = {"passed": 0, "truncated": 0}
    for _ in range(700):
        acts = np.array([_door_policy(obs["observation"][k]) for k in range(vec.num_envs)])
        obs, _rew, term, trunc, infos = vec.step(acts)
        assert obs["observation"].shape == (4, 202)
        for k in np.flatnonzero(term | trunc):
            assert "terminal_observation" in infos[k]
            ends["passed" if term[k] else "truncated"] += 1
    assert ends["passed"] >= 3 and ends["truncated"] >= 3, ends
    vec.close()


def test_supersuit_without_black_death_refuses_removed_robots():
    vec = _supersuit_chain("remove", max_cycles=300)
    obs, _ = vec.reset(seed=0)
    with pytest.raises(AssertionError, match=r"black_death|agent death|varying numbers"):
        for _ in range(300):
            obs, *_ = vec.step(np.array([_door_policy(obs["observation"][k]) for k in range(vec.num_envs)]))
    vec.close()


# ---------------------------------------------------------------------------------------------- pickling
def _rollout(blob: bytes, steps: int = 25) -> list[float]:
    """Unpickle an env, run ``steps`` fixed actions from seed 3, return every true pose seen (in a worker)."""
    from pettingzoo import AECEnv, ParallelEnv

    env = pickle.loads(blob)
    env.reset(seed=3)
    out: list[float] = []
    for _ in range(steps):
        if isinstance(env, ParallelEnv):
            env.step(dict.fromkeys(env.agents, 3))
            state = env.unwrapped.state()
        elif isinstance(env, AECEnv):
            env.step(None if env.terminations[env.agent_selection] else 3)
            state = env.unwrapped.state()
        else:
            env.step(3)
            state = env.unwrapped.parallel.state()
        out += state.tolist()
    env.close()
    return out


def test_an_env_pickles_and_a_worker_rebuilds_it():
    makers = {
        "parallel_env": lambda: pz.parallel_env(n_robots=2, **KIN),
        "raw_env": lambda: pz.raw_env(n_robots=2, **KIN),
        "env": lambda: pz.env(n_robots=2, finished="keep", **KIN),
        "gym_env": lambda: gym_env("two-door-v0", **KIN),
    }
    blobs = {}
    for name, make in makers.items():
        env = make()
        env.reset(seed=99)  # pickling keeps the constructor's arguments, not the state
        blobs[name] = pickle.dumps(env)
        env.close()
    with ProcessPoolExecutor(2, mp_context=get_context("spawn")) as ex:
        there = {name: ex.submit(_rollout, blob) for name, blob in blobs.items()}
        for name, blob in blobs.items():
            here = _rollout(blob)
            assert there[name].result(timeout=120) == here and len(here) > 0, name


def test_gymnasium_made_env_pickles():
    import gymnasium

    env = gymnasium.make("immunav/OneDoor-v0", motion="kinematic")
    again = pickle.loads(pickle.dumps(env))
    assert again.spec.id == "immunav/OneDoor-v0"
    a, _ = env.reset(seed=1)
    b, _ = again.reset(seed=1)
    assert np.array_equal(a["observation"], b["observation"])
    env.close()
    again.close()


def test_raw_env_is_bare_and_env_is_wrapped_as_pettingzoo_does():
    from pettingzoo.utils.wrappers import AssertOutOfBoundsWrapper, ClipOutOfBoundsWrapper, OrderEnforcingWrapper

    raw = pz.raw_env(n_robots=1, **KIN)
    assert not isinstance(raw, OrderEnforcingWrapper)
    wrapped = pz.env(n_robots=1, **KIN)
    assert isinstance(wrapped, OrderEnforcingWrapper) and isinstance(wrapped.env, AssertOutOfBoundsWrapper)
    wheels = pz.env(n_robots=1, action_type="wheels", **KIN)
    assert isinstance(wheels.env, ClipOutOfBoundsWrapper)
    for e in (raw, wrapped, wheels):
        e.close()


# ---------------------------------------------------------------------------------------------- reset options
@pytest.mark.parametrize("motion", ["dynamic", "kinematic"])
def test_reset_places_robots_exactly(motion):
    poses = np.array([(-0.3, -0.3, 0.5), (0.2, -0.1, -2.0), (0.0, 0.3, math.pi / 2)])
    env = parallel_env(n_robots=3, motion=motion)
    obs, _ = env.reset(seed=7, options={"start_poses": poses})
    assert np.array_equal(env.state().reshape(3, 4)[:, :3], poses)
    again, _ = env.reset(seed=7, options={"start_poses": {f"robot_{i}": p for i, p in enumerate(poses)}})
    for a in env.agents:
        assert np.array_equal(obs[a]["observation"], again[a]["observation"])
    env.reset(seed=7)
    assert not np.array_equal(env.state().reshape(3, 4)[:, :3], poses)
    env.close()
    one = gym_env(**KIN)
    one.reset(seed=0, options={"start_poses": (0.1, -0.2, 1.0)})
    assert np.array_equal(one.parallel.state()[:3], [0.1, -0.2, 1.0])
    one.close()


@pytest.mark.parametrize(
    "poses,match",
    [
        ([(0.0, 0.0, 0.0)], "must be 2 finite poses"),
        ([(0.0, 0.0, 0.0), (0.0, 0.0, math.nan)], "must be 2 finite poses"),
        ([(0.49, 0.0, 0.0), (0.0, -0.2, 0.0)], r"start_poses\[0\] .* overlaps a wall"),
        ([(0.0, 0.0, 0.0), (0.05, 0.0, 0.0)], r"start_poses\[1\] and start_poses\[0\] overlap"),
        ([(0.0, 0.0, 0.0), (3.0, 0.0, 0.0)], r"start_poses\[1\] .* outside the arena"),
        ({"robot_0": (0, 0, 0)}, "one pose per agent"),
    ],
    ids=["count", "nan", "wall", "overlap", "outside", "dict"],
)
def test_bad_start_poses_are_clear_errors(poses, match):
    env = parallel_env(n_robots=2, **KIN)
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0, options={"start_poses": poses})
    env.close()


def test_unknown_reset_options_are_named_in_a_warning():
    env = parallel_env(n_robots=1, **KIN)
    with pytest.warns(UserWarning, match=r"unknown option\(s\) \['start_pose'\]; valid: start_poses"):
        env.reset(seed=0, options={"start_pose": (0, 0, 0)})
    env.close()


def test_render_fps_follows_the_control_rate():
    cfg = SimConfig(world=WorldConfig(control_hz=20.0))
    assert parallel_env(n_robots=1, config=cfg).metadata["render_fps"] == 20
    assert gym_env(config=cfg).metadata["render_fps"] == 20
    assert parallel_env(n_robots=1).metadata["render_fps"] == 10
