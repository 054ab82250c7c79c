"""The PettingZoo env passes PettingZoo's and Gymnasium's own checks, and ours."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, parallel_seed_test, render_test, seed_test

import immunav.framework.envs.pz_env as pz
from immunav.framework import ScenarioError, gym_env, parallel_env
from immunav.framework.envs.pz_env import FLAT_LAYOUT, ImmunavParallelEnv

KIN = {"motion": "kinematic"}  # PettingZoo's tests sample random actions for hundreds of steps: keep them quick


@pytest.mark.parametrize("n", [1, 4])
def test_pettingzoo_parallel_api(n) -> None:
    env = parallel_env(n_robots=n, **KIN)
    parallel_api_test(env, num_cycles=400)
    env.close()


@pytest.mark.parametrize("n", [1, 4])
def test_pettingzoo_aec_api(n) -> None:
    env = pz.env(n_robots=n, **KIN)
    api_test(env, num_cycles=400)
    env.close()


@pytest.mark.parametrize("n", [1, 4])
def test_pettingzoo_seed_tests(n) -> None:
    parallel_seed_test(lambda: parallel_env(n_robots=n, **KIN), num_cycles=300)
    seed_test(lambda: pz.env(n_robots=n, **KIN), num_cycles=300)


def test_pettingzoo_render_test(monkeypatch) -> None:
    # "human" needs a display (the PyBullet GUI); headless, only rgb_array applies.
    monkeypatch.setattr(ImmunavParallelEnv, "metadata", {**ImmunavParallelEnv.metadata, "render_modes": ["rgb_array"]})
    render_test(lambda render_mode=None: pz.env(n_robots=2, render_mode=render_mode, **KIN))


def test_pettingzoo_max_cycles_test() -> None:
    max_cycles_test(pz)


def test_gymnasium_env_checker(monkeypatch) -> None:
    import gymnasium

    from immunav.framework.envs.gym_wrapper import SingleRobotEnv

    # made through its registered id, so the checker also makes it anew in each render mode; headless: rgb_array
    monkeypatch.setattr(SingleRobotEnv, "metadata", {**SingleRobotEnv.metadata, "render_modes": ["rgb_array"]})
    env = gymnasium.make("immunav/OneDoor-v0", **KIN)
    check_env(env.unwrapped, skip_render_check=False)
    env.close()
    plain = gym_env(action_mask=False, **KIN)
    check_env(plain, skip_render_check=True)
    plain.close()


@pytest.mark.parametrize("motion", ["dynamic", "kinematic"])
def test_two_envs_one_seed_same_actions_identical_at_every_step(motion) -> None:
    a, b = parallel_env(n_robots=4, motion=motion), parallel_env(n_robots=4, motion=motion)
    rng = np.random.default_rng(1)
    try:
        oa, _ = a.reset(seed=11)
        ob, _ = b.reset(seed=11)
        steps = 0
        while a.agents and steps < 500:
            assert a.agents == b.agents
            for agent in a.agents:
                assert np.array_equal(oa[agent]["observation"], ob[agent]["observation"])
                assert np.array_equal(oa[agent]["action_mask"], ob[agent]["action_mask"])
            acts = {ag: int(rng.integers(12)) for ag in a.agents}
            oa, ra, ta, tra, _ = a.step(acts)
            ob, rb, tb, trb, _ = b.step(acts)
            assert ra == rb and ta == tb and tra == trb
            steps += 1
        assert steps == 500
        assert np.array_equal(a.state(), b.state())
    finally:
        a.close()
        b.close()


def test_flat_observation_layout_matches_the_documented_slices() -> None:
    env = parallel_env(n_robots=1, action_mask=False, **KIN)
    obs, _ = env.reset(seed=0)
    o = obs["robot_0"]
    full = env.observation_of("robot_0")
    assert o.shape == (202,) and env.observation_space("robot_0").contains(o)
    assert np.allclose(o[FLAT_LAYOUT["laser"]], full.readings.laser, atol=1e-6)
    assert np.allclose(o[FLAT_LAYOUT["sonar"]], full.readings.sonar, atol=1e-6)
    assert np.array_equal(o[FLAT_LAYOUT["antigens"]], full.antigens.astype(np.float32))
    env.close()


def test_dict_observations_and_wheel_actions() -> None:
    env = parallel_env(n_robots=2, obs_type="dict", action_type="wheels", **KIN)
    obs, _ = env.reset(seed=0)
    assert set(obs["robot_0"]) == {"laser", "sonar", "antigens", "door", "contact"}
    assert env.observation_space("robot_0").contains(obs["robot_0"])
    start = env.state().reshape(2, 4)[:, :2].copy()
    for _ in range(5):
        obs, *_ = env.step({"robot_0": np.array([4.0, 4.0], np.float32), "robot_1": np.zeros(2, np.float32)})
    moved = np.hypot(*(env.state().reshape(2, 4)[:, :2] - start).T)
    assert moved[0] == pytest.approx(0.05, rel=0.15) and moved[1] < 1e-9
    env.close()


def test_episode_return_ranks_runs_as_the_papers_fitness() -> None:
    env = parallel_env(n_robots=4, **KIN)
    env.reset(seed=3)
    from immunav.framework import ArbiterPolicy

    pols = {a: ArbiterPolicy("subsumption") for a in env.possible_agents}
    for a, pol in pols.items():
        pol.reset(env, a)
    ret = dict.fromkeys(env.possible_agents, 0.0)
    while env.agents:
        _, rew, _, _, _ = env.step({a: pols[a].act(env, a) for a in env.agents})
        for a, r in rew.items():
            ret[a] += r
    for a in env.possible_agents:
        assert ret[a] == pytest.approx(-1.0 / (1000.0 * env.metrics(a).fitness), abs=1e-9)
    env.close()


def test_a_robot_that_passes_terminates_and_leaves_agents() -> None:
    env = parallel_env(n_robots=2, **KIN)
    env.reset(seed=0)
    from immunav.framework import ArbiterPolicy

    pols = {a: ArbiterPolicy("subsumption") for a in env.possible_agents}
    for a, pol in pols.items():
        pol.reset(env, a)
    finished = []
    while env.agents:
        _, _, term, trunc, infos = env.step({a: pols[a].act(env, a) for a in env.agents})
        for a in term:
            if term[a]:
                assert infos[a]["passed"] and a not in env.agents
                finished.append(a)
            assert not trunc[a]
    assert sorted(finished) == ["robot_0", "robot_1"]
    env.close()


def test_time_limit_truncates() -> None:
    env = parallel_env(n_robots=2, max_cycles=7, **KIN)
    env.reset(seed=0)
    for _k in range(7):
        _, rew, term, trunc, _ = env.step({a: 1 for a in env.agents})  # turning in place never passes
    assert all(trunc.values()) and not any(term.values()) and env.agents == []
    assert all(r == pytest.approx(-(0.1 + 800) / 1000) for r in rew.values())
    env.close()


def test_robot_robot_contact_is_a_collision_for_both() -> None:
    for motion in ("dynamic", "kinematic"):
        env = parallel_env(n_robots=2, motion=motion, action_type="wheels")
        env.reset(seed=0, options={"start_poses": [(-0.2, -0.25, 0.0), (0.05, -0.25, math.pi)]})
        w = env.sim.world
        for _ in range(20):  # drive at each other
            env.step({a: np.array([6.0, 6.0], np.float32) for a in env.agents})
        hits = [[c.other for c in r.collisions] for r in w.robots]
        assert hits[0][:1] == ["robot_1"] and hits[1][:1] == ["robot_0"], (motion, hits)
        env.close()


def test_start_poses_never_overlap() -> None:
    env = parallel_env("arena-v0", n_robots=16, **KIN)
    for seed in range(10):
        env.reset(seed=seed)
        xy = env.state().reshape(16, 4)[:, :2]
        d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
        np.fill_diagonal(d, np.inf)
        assert d.min() >= 0.12
    env.close()


def test_more_robots_than_the_scenario_holds_is_a_clear_error() -> None:
    with pytest.raises(ScenarioError, match="holds at most 4 robot"):
        parallel_env("one-door-v0", n_robots=5)
    with pytest.raises(ValueError, match="action_type must be"):
        parallel_env(action_type="torque")


def test_rgb_array_frames_are_headless_images() -> None:
    env = parallel_env(n_robots=2, render_mode="rgb_array", **KIN)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8 and frame.std() > 10
    env.close()
    env.close()  # safe twice


def test_mixed_team_example_runs_every_robot_through_the_door() -> None:
    path = Path(__file__).resolve().parents[1] / "examples" / "mixed_team.py"
    spec = importlib.util.spec_from_file_location("mixed_team", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    res = mod.run(seed=0, motion="kinematic")
    assert [m["arbiter"] for m in res.values()] == ["idiotypic", "idiotypic", "subsumption", "subsumption"]
    assert all(m["passed"] for m in res.values())


def _general_path(env: ImmunavParallelEnv, active_s: list[float]):
    """What ``ImmunavParallelEnv._going_on`` replaces: every agent's outcome by the general path."""
    rewards, infos = {}, {}
    for a in env.agents:
        rewards[a], term, trunc, infos[a] = env._outcome(env._index[a], True, active_s, False, False)
        assert not (term or trunc)
    return rewards, infos


@pytest.mark.parametrize(
    ("scenario", "opts"),
    [
        ("cluttered-v0", {}),
        ("one-door-v0", {"reward": "success", "obs_type": "dict"}),
        ("one-door-v0", {"reward_weights": {"collision": -2.0, "truncation": -0.1}, "max_cycles": 120}),
        ("one-door-v0", {"reward": "progress", "finished": "keep"}),
    ],
)
def test_the_common_team_step_gives_what_the_general_path_gives(scenario, opts, monkeypatch) -> None:
    """Steps in which every agent goes on take a shortcut for their rewards and infos; the same values, types
    and keys as the robot-by-robot path, through collisions, passes and truncation."""

    def run(shortcut: bool) -> list:
        if not shortcut:
            monkeypatch.setattr(ImmunavParallelEnv, "_going_on", _general_path)
        env = parallel_env(scenario, n_robots=4, **KIN, **opts)
        rng = np.random.default_rng(5)
        env.reset(seed=3)
        out, steps = [], 0
        while env.agents and steps < 250:
            step = env.step({a: int(rng.integers(12)) for a in env.agents})
            out.append([{a: (repr(v), type(v)) for a, v in part.items()} for part in step[1:]])
            steps += 1
        env.close()
        monkeypatch.undo()
        return out

    fast, general = run(True), run(False)
    assert fast == general
    infos = [r for step in general for r, _ in step[3].values()]
    assert any("'collisions': 0" not in r for r in infos)  # the cases reach a collision


def test_a_quiet_decisions_parts_are_parts_of_and_fresh() -> None:
    from immunav.framework.envs.rewards import REWARDS, RewardFunction

    for name in REWARDS:
        fn = RewardFunction(name, {"truncation": -0.3})
        for dt in (0.1, 0.5, 0.1):
            parts, reward = fn.quiet(dt)
            want = fn.parts_of(dt, 0, False, 0.0, False, None, 1000.0)
            assert parts == want and reward == sum(want.values())
            parts["time"] = 99.0  # the caller's own dict
            assert fn.quiet(dt)[0] == want
