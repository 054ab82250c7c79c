"""The env path against the internal loop, and the native vector env against single envs: identical play.

Speeds are measured by ``benchmarks/envs.py``, never here.
"""

from __future__ import annotations

import importlib.util
from dataclasses import replace
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import immunav.framework  # noqa: F401 - registers the ids
from immunav.framework import SimConfig, Simulation, WorldConfig, arbiters, scenarios
from immunav.framework.envs.policies import ArbiterPolicy
from immunav.framework.envs.spaces import DOOR_MAX_M, ObservationEncoder
from immunav.framework.envs.vector import ImmunavVectorEnv

ROOT = Path(__file__).resolve().parent.parent


def _internal_poses(motion: str, seed: int) -> np.ndarray:
    sim = Simulation(scenarios().create("one-door"), 1, SimConfig(world=replace(WorldConfig(), motion=motion)))
    arb = arbiters().create("idiotypic")
    arb.setup(sim.arbiter_context)
    sim.reset(seed)
    arb.reset(sim.arbiter_rng(0))
    poses = [sim.world.robots[0].pose.copy()]
    while not sim.done():
        sim.step(behaviours={0: arb.decide(sim.observations[0])})
        poses.append(sim.world.robots[0].pose.copy())
    sim.close()
    return np.array(poses)


def _env_poses(motion: str, seed: int) -> np.ndarray:
    env = gymnasium.make("immunav/OneDoor-v0", motion=motion)
    par = env.unwrapped.parallel
    pol = ArbiterPolicy("idiotypic")
    env.reset(seed=seed)
    pol.reset(par, "robot_0")
    poses, done = [par.sim.world.robots[0].pose.copy()], False
    while not done:
        _, _, term, trunc, _ = env.step(pol.act(par, "robot_0"))
        poses.append(par.sim.world.robots[0].pose.copy())
        done = term or trunc
    env.close()
    return np.array(poses)


@pytest.mark.parametrize("motion", ["kinematic", "dynamic"])
def test_env_and_internal_loop_give_bit_identical_trajectories(motion):
    a, b = _internal_poses(motion, 3), _env_poses(motion, 3)
    assert len(a) > 10 and a.shape == b.shape
    assert np.array_equal(a, b)  # bit for bit, every step


def _reference(enc: ObservationEncoder, o) -> np.ndarray:
    """The flat observation as first written: concatenated in float64, cast once."""
    laser, sonar = o.readings.laser, o.readings.sonar
    door = np.zeros(3, np.float32)
    if o.door is not None:
        bearing, dist = o.door.bearing_distance(o.odom)
        scale = DOOR_MAX_M if enc.normalize else 1.0
        door[:] = (1.0, bearing / np.pi, min(dist, DOOR_MAX_M) / scale)
    if enc.normalize:
        laser, sonar = laser / enc.scales["laser"], sonar / enc.scales["sonar"]
    return np.concatenate([laser, sonar, o.antigens, door, (float(o.in_contact),)]).astype(np.float32)


@pytest.mark.parametrize("normalize", [False, True])
def test_flat_encoding_equals_the_reference_concatenation(normalize):
    env = gymnasium.make("immunav/OneDoorFlat-v0", motion="kinematic", normalize_obs=normalize)
    par = env.unwrapped.parallel
    pol = ArbiterPolicy("idiotypic")
    env.reset(seed=5)
    pol.reset(par, "robot_0")
    seen_door = False
    for _ in range(40):
        o = par.observation_of("robot_0")
        if o is None:
            break
        seen_door |= o.door is not None
        got = par.encoder.encode(o)
        assert got.dtype == np.float32 and np.array_equal(got, _reference(par.encoder, o))
        if env.step(pol.act(par, "robot_0"))[2]:
            break
    assert seen_door  # the door part was exercised
    env.close()


def _single_rollout(env_id: str, seeds: list[int], actions: np.ndarray, **kw) -> list[list[tuple]]:
    """Each seed's single env stepped with its column of ``actions``, reset after an episode's end as NEXT_STEP
    autoreset does (the next action ignored)."""
    out = []
    for k, seed in enumerate(seeds):
        env = gymnasium.make(env_id, **kw)
        o, _ = env.reset(seed=seed)
        rows, ended = [], False
        for t in range(len(actions)):
            if ended:
                o, _ = env.reset()
                rows.append((o, 0.0, False, False, env.unwrapped.action_masks()))
                ended = False
                continue
            o, r, term, trunc, _ = env.step(int(actions[t, k]))
            rows.append((o, r, term, trunc, env.unwrapped.action_masks()))
            ended = term or trunc
        out.append(rows)
        env.close()
    return out


def test_vector_env_sub_envs_play_as_single_envs_through_autoreset():
    kw = {"motion": "kinematic", "max_episode_s": 1.5}  # episodes of 15 decisions: several autoresets
    vec = gymnasium.make_vec("immunav/OneDoorFlat-v0", 3, vectorization_mode="vector_entry_point", **kw)
    assert isinstance(vec, gymnasium.vector.VectorEnv) and vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    actions = np.random.default_rng(0).integers(0, 12, (40, 3))
    single = _single_rollout("immunav/OneDoorFlat-v0", [10, 11, 12], actions, **kw)
    obs, _ = vec.reset(seed=10)
    assert np.array_equal(obs[0], gymnasium.make("immunav/OneDoorFlat-v0", **kw).reset(seed=10)[0])
    ends, ended = 0, np.zeros(3, bool)
    for t in range(len(actions)):
        obs, rew, term, trunc, infos = vec.step(actions[t])
        masks = vec.action_masks()
        for k in range(3):
            o, r, te, tr, m = single[k][t]
            assert np.array_equal(obs[k], o) and rew[k] == r and term[k] == te and trunc[k] == tr
            assert np.array_equal(masks[k], m)
        ends += int((term | trunc).sum())
        assert set(infos) >= {"collisions", "_collisions", "time"}
        assert ("reward_parts" in infos) == (not ended.all())  # a sub-env that was reset has no reward parts
        assert np.array_equal(infos["reward_parts"]["_time"], ~ended) if not ended.all() else True
        ended = term | trunc
    assert ends >= 3
    vec.close()


def test_vector_env_same_step_autoreset_and_its_time_limit():
    vec = ImmunavVectorEnv(
        2, "one-door-v0", motion="kinematic", action_mask=False, max_episode_steps=5,
        autoreset_mode=AutoresetMode.SAME_STEP,
    )  # fmt: skip
    single = gymnasium.make("immunav/OneDoorFlat-v0", motion="kinematic", max_episode_steps=5)
    vec.reset(seed=[7, 8])
    o_single, _ = single.reset(seed=7)
    for _t in range(5):
        o_single, r_single, *_ = single.step(2)
        obs, rew, term, trunc, infos = vec.step(np.array([2, 2]))
    assert trunc.all() and not term.any()
    assert np.array_equal(infos["final_obs"][0], o_single) and infos["_final_obs"].all()
    assert infos["final_info"]["reward_parts"]["truncation"][0] == -0.8  # the TimeLimit's penalty, applied here
    assert rew[0] == pytest.approx(r_single)  # as the single env made with the same limit, which applies it itself
    assert (infos["time"] == 0.0).all() and obs.shape == (2, 202)  # the new episodes' first observations
    with pytest.raises(ValueError, match="num_envs"):
        ImmunavVectorEnv(0)
    with pytest.raises(ValueError, match="autoreset_mode"):
        ImmunavVectorEnv(1, autoreset_mode="sometimes")
    vec.close()


def test_dict_observations_and_masks_are_batched():
    vec = gymnasium.make_vec("immunav/OneDoor-v0", 2, motion="kinematic")
    obs, _infos = vec.reset(seed=0)
    assert obs["observation"].shape == (2, 202) and obs["action_mask"].shape == (2, 12)
    assert vec.observation_space.contains(obs)
    assert np.array_equal(vec.action_masks(), obs["action_mask"].astype(bool))
    assert vec.call("action_masks")[1].dtype == bool
    vec.close()


def test_sb3_trains_on_the_native_vector_env():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from immunav.framework.envs import make_sb3_vec

    venv = make_sb3_vec("immunav/OneDoorRL-v0", 2, seed=1000, motion="kinematic", max_episode_s=2.0)
    assert isinstance(venv.venv, ImmunavVectorEnv)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(96)
    assert model.num_timesteps >= 96
    dones = 0
    venv.reset()
    for _ in range(25):  # 2 s episodes: every sub-env ends at least once
        _, _, done, infos = venv.step(np.array([2, 2]))
        for i in np.flatnonzero(done):
            assert infos[i]["terminal_observation"].shape == (202,) and "TimeLimit.truncated" in infos[i]
            dones += 1
    assert dones >= 2
    assert len(venv.env_method("action_masks")) == 2
    venv.close()


@pytest.mark.slow
def test_envs_benchmark_reports_its_figures():
    spec = importlib.util.spec_from_file_location("bench_envs", ROOT / "benchmarks" / "envs.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    res = mod.run(seeds=1, repeats=1, vector_steps=4, n_envs=2)
    for key in ("env_ratio_kinematic", "env_ratio_dynamic", "pz4_ratio_kinematic", "vector_speedup_2"):
        assert res[key] > 0
    table = mod._table(res)
    for suffix, steps, ratio in (("_kinematic", "env_steps_per_s_kinematic", "env_ratio_kinematic"),
                                 ("_dynamic", "env_steps_per_s_dynamic", "env_ratio_dynamic"),
                                 ("_pz4_kinematic", "pz4_steps_per_s_kinematic", "pz4_ratio_kinematic")):  # fmt: skip
        step, over, slack = res[f"internal_us{suffix}"], res[f"overhead_us{suffix}"], res[f"slack_us{suffix}"]
        assert step + over == pytest.approx(1e6 / res[steps], rel=0.01)  # the env's step: the internal one and more
        assert slack == pytest.approx(step - 4 * over, abs=0.6)  # 0.8 / (1 - 0.8) = 4 (each rounded to 0.1)
        if abs(res[ratio] - 0.8) > 3e-3:  # (not within the rounding of the target)
            assert (slack >= 0) == (res[ratio] >= 0.8)  # no slack: the ratio is off target
        assert f"| {step:.1f} | {over:.1f} | {slack:.1f} |" in table  # in the table's columns, in that order


def _same_batch(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key, x in a.items():
        y = b[key]
        if isinstance(x, dict):
            _same_batch(x, y)
            continue
        assert type(x) is type(y) and x.dtype == y.dtype and x.shape == y.shape, key
        for u, v in zip(x.ravel(), y.ravel()):
            assert np.array_equal(u, v) if isinstance(u, np.ndarray) else u == v, key


def test_batched_infos_fast_path_equals_the_general_one(monkeypatch):
    """Infos whose sub-envs share their keys are batched at once; the arrays, types and masks are the general
    path's (Gymnasium's layout), for real steps and for values of mixed types, shapes and nesting."""
    from immunav.framework.envs import vector

    def general(infos, n):
        with monkeypatch.context() as m:
            m.setattr(vector, "_batch_same_keys", lambda infos, n: None)
            return vector._batch_infos(infos, n)

    vec = ImmunavVectorEnv(4, motion="kinematic")
    try:
        vec.reset(seed=0)
        rng = np.random.default_rng(1000)
        for _ in range(60):
            vec.step(rng.integers(0, 12, 4))
            infos = [env.parallel._info(0) | {"reward_parts": {"time": -0.1, "collision": -1.0}} for env in vec.envs]
            _same_batch(vector._batch_infos(infos, 4), general(infos, 4))
    finally:
        vec.close()
    cases = [
        [{"a": 1, "b": [1, 2], "c": np.zeros(3, np.float32), "d": {"x": 1.0}}, {"a": 2, "b": [], "c": np.ones(3, np.float32), "d": {"x": 2.0}}],
        [{"a": 1}, {"a": 2.5}],  # int then float: the general path's int array
        [{"c": np.zeros(2)}, {"c": np.zeros(3)}],
        [{"a": True, "n": np.int64(3)}, {"a": False, "n": np.int64(4)}],
    ]  # fmt: skip
    for infos in cases:
        try:
            want = general(infos, 2)
        except ValueError:  # shapes the general path cannot batch either
            continue
        _same_batch(vector._batch_infos(infos, 2), want)
