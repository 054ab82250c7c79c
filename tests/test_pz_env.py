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


def _exact(v):
    """A value as compared bit for bit: arrays by dtype, shape and bytes, dicts key by key, else repr and type."""
    if isinstance(v, np.ndarray):
        return v.dtype.str, v.shape, v.tobytes()
    if isinstance(v, dict):
        return {k: _exact(x) for k, x in v.items()}
    if isinstance(v, tuple):
        return tuple(_exact(x) for x in v)
    return repr(v), type(v)


@pytest.mark.parametrize(
    ("scenario", "opts", "policy"),
    [
        ("cluttered-v0", {}, "random"),
        ("one-door-v0", {"reward": "success", "obs_type": "dict"}, "idiotypic"),
        ("one-door-v0", {"reward_weights": {"collision": -2.0, "truncation": -0.1}, "max_cycles": 60}, "random"),
        ("one-door-v0", {"reward": "progress", "finished": "keep"}, "idiotypic"),
        ("two-door-v0", {"normalize_obs": True}, "idiotypic"),
    ],
)
def test_the_common_team_step_gives_what_the_general_path_gives(scenario, opts, policy) -> None:
    """A team's step in which every agent is in the arena takes a shortcut (``_step_team``); the same
    observations, rewards, ends and infos (values bit for bit, types and keys) as the general path, through
    collisions, passes and truncation."""
    from immunav.framework.envs.policies import ArbiterPolicy

    def run(shortcut: bool) -> list:
        env = parallel_env(scenario, n_robots=4, **KIN, **opts)
        env._team_quick = shortcut
        rng = np.random.default_rng(5)
        pols = {a: ArbiterPolicy("idiotypic") for a in env.possible_agents}
        out = [_exact(env.reset(seed=3))]
        for a, pol in pols.items():
            pol.reset(env, a)
        while env.agents and len(out) < 600:
            if policy == "random":
                acts = {a: int(rng.integers(12)) for a in env.agents}
            else:
                acts = {a: pols[a].act(env, a) if env.observation_of(a) else None for a in env.agents}
            out.append(_exact(env.step(acts)))
        env.close()
        return out

    fast, general = run(True), run(False)
    assert fast == general
    infos = [info for _, _, _, _, infos in general[1:] for info in infos.values()]
    if policy == "random":
        assert any(info["collisions"] != _exact(0) for info in infos)  # the case reaches a collision
    else:
        assert sum(info["passed"] == _exact(True) for info in infos) >= 1  # and passes


def test_a_quiet_decisions_parts_are_its_parts_and_fresh() -> None:
    from immunav.framework.envs.rewards import REWARDS, RewardFunction

    for name in REWARDS:
        fn = RewardFunction(name, {"truncation": -0.3})
        for dt in (0.1, 0.5, 0.1):
            parts, reward = fn.quiet(dt)
            want = fn.parts(time_s=dt, collisions=0, truncated=False, progress_m=0.0, passed=False, pass_time_s=None,
                           time_limit_s=1000.0)  # fmt: skip
            assert parts == want and reward == sum(want.values())
            parts["time"] = 99.0  # the caller's own dict
            assert fn.quiet(dt)[0] == want
        with pytest.raises(TypeError):  # read-only: a changed weight is a new RewardFunction
            fn.weights["time"] = -1.0  # type: ignore[index]


def test_antigen_names_of_any_flags() -> None:
    from immunav.framework.envs.infos import antigen_names_of
    from immunav.framework.runner.simulation import antigen_names

    for flags in (np.array([0, 1, 0, 0, 1, 0, 0, 0, 1], bool), np.array([0.0, 1, 0, 0, 1, 0, 0, 0, 1])):
        assert antigen_names_of(flags) == antigen_names(flags) == ["target_known", "object_centre", "obstacle_behind"]


@pytest.mark.parametrize(("n", "opts"), [(1, {}), (1, {"normalize_obs": True}), (3, {}), (4, {"action_mask": False})])
def test_flat_observations_the_simulation_makes_equal_the_encoders(n, opts) -> None:
    """Flat observations are made in the simulation's compiled pipeline call; bit for bit what the encoder makes of
    each robot's Observation, through door sightings and passes, and the rows come from a fresh array each step."""
    from immunav.framework.envs.policies import ArbiterPolicy

    env = parallel_env("one-door-v0", n_robots=n, **KIN, **opts)
    pols = {a: ArbiterPolicy("idiotypic") for a in env.possible_agents}
    obs, _ = env.reset(seed=11)
    for a, pol in pols.items():
        pol.reset(env, a)
    made, doors, steps, before = 0, 0, 0, None
    while env.agents and steps < 800:
        made += env.sim.encoded is not None and env.sim.encoded[0] is env.sim.observations
        for a, o in obs.items():
            want = env.encoder.encode(env.observation_of(a))
            assert _exact(o) == _exact(want)
            flat = o["observation"] if isinstance(o, dict) else o
            doors += bool(flat[FLAT_LAYOUT["door"]][0])
        if before is not None:
            assert not np.shares_memory(before, flat)
        before = flat
        obs = env.step({a: pols[a].act(env, a) for a in env.agents})[0]
        steps += 1
    assert made >= steps - 1 and doors > 0 and not env.agents  # the simulation's rows, a door seen, all passed
    env.close()
