"""``policy-v0``: a policy sees as an arbiter exactly what it sees in the env, so it decides the same episode."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from immunav.agents.policy import MlpPolicy, PolicyArbiter, PolicyConfig, PolicyFileError
from immunav.framework import (
    Behaviour,
    ConfigError,
    LaserSpec,
    SimConfig,
    WorldConfig,
    arbiters,
    cli,
    parallel_env,
    run_episode,
    scenarios,
)
from immunav.framework.envs.spaces import FLAT_LAYOUT

KIN = SimConfig(world=WorldConfig(motion="kinematic"), time_limit=30.0)


def door_policy(obs) -> int:
    """A callable policy on the env's observation (masked flat), found by ``policy=test_policy_arbiter:door_policy``."""
    return int(Behaviour.REACH_TARGET if obs["observation"][FLAT_LAYOUT["door"]][0] > 0.5 else Behaviour.SEARCH)


def _net(seed: int = 0, **meta) -> MlpPolicy:
    rng = np.random.default_rng(seed)
    sizes = [12 + 202, 32, 32, 12]
    weights = [(rng.normal(0, 0.3, (b, a)), rng.normal(0, 0.1, b)) for a, b in itertools.pairwise(sizes)]
    base = {"activation": "tanh", "keys": ["action_mask", "observation"], "obs_type": "flat", "action_mask": True}
    return MlpPolicy(weights, {**base, "n_laser": 181, "n_sonar": 8, "behaviour_set": "primitive", **meta})


def test_a_policy_file_round_trips(tmp_path):
    net = _net()
    net.save(tmp_path / "p.npz")
    back = MlpPolicy.load(tmp_path / "p.npz")
    x = {"action_mask": np.ones(12, np.int8), "observation": np.linspace(0, 1, 202, dtype=np.float32)}
    assert np.array_equal(net.logits(x), back.logits(x)) and back.meta["n_laser"] == 181
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(PolicyFileError, match="cannot read policy file"):
        MlpPolicy.load(tmp_path / "bad.npz")


def test_the_arbiter_plays_the_episode_the_env_plays():
    """The same network through the env (its observation, its mask) and as an arbiter: one trajectory."""
    net = _net(3)
    env = parallel_env(n_robots=1, motion="kinematic", config=KIN)
    obs, _ = env.reset(seed=11)
    chosen = []
    while env.agents:
        a = int(np.argmax(net.logits(obs["robot_0"])))
        chosen.append(a)
        obs, *_ = env.step({"robot_0": a})
    env_metrics = env.metrics("robot_0")
    env.close()
    res = run_episode(scenarios().create("one-door-v0"), PolicyArbiter(policy=net), 11, KIN, record=True)
    assert [b[0] for b in res.behaviours] == chosen and len(chosen) > 50
    assert res.metrics == env_metrics


def test_a_callable_policy_by_name_passes_the_door():
    arb = arbiters().create("policy", {"policy": "test_policy_arbiter:door_policy"})
    res = run_episode(scenarios().create("one-door-v0"), arb, 0, KIN)
    assert res.metrics.passed and arb.trace()["policy_choice"] in (6, 7)


def test_sampling_is_reproducible_by_seed():
    net = _net(1)
    runs = [
        run_episode(
            scenarios().create("one-door-v0"),
            PolicyArbiter(PolicyConfig(deterministic=False), net),
            5,
            KIN,
            record=True,
        ).behaviours
        for _ in range(2)
    ]
    greedy = run_episode(scenarios().create("one-door-v0"), PolicyArbiter(policy=net), 5, KIN, record=True).behaviours
    assert runs[0] == runs[1] and runs[0] != greedy


@pytest.mark.parametrize(
    "options,match",
    [
        ({"model": "a.npz", "policy": "m:f"}, "not both"),
        ({"policy": "no_colon"}, "must be 'module:attr'"),
        ({"policy": "no_such_module_x:f"}, "cannot load policy"),
        ({"model": "missing.npz"}, "no policy file"),
        ({"model": __file__}, r"a \.npz \(exported\) or a \.zip"),
    ],
    ids=["both", "colon", "module", "missing", "suffix"],
)
def test_bad_options_are_clear_errors(options, match):
    with pytest.raises(ConfigError, match=match):
        arbiters().create("policy", options)


def test_a_policy_for_another_simulation_is_refused():
    scen = scenarios().create("one-door-v0")
    with pytest.raises(ConfigError, match="trained with the 'assisted' behaviour set"):
        run_episode(scen, PolicyArbiter(policy=_net(behaviour_set="assisted")), 0, KIN)
    wide = SimConfig(world=WorldConfig(motion="kinematic", laser=LaserSpec(beams=361)), time_limit=5.0)
    with pytest.raises(ConfigError, match=r"trained with 181 laser beams .* this simulation has 361"):
        run_episode(scen, PolicyArbiter(policy=_net()), 0, wide)


def test_the_shipped_policy_says_how_it_was_trained():
    arb = arbiters().create("policy")
    training = arb.net.meta["training"]
    assert training["steps"] > 0 and training["wall_s"] > 0 and training["simulated_robot_s"] > 0
    assert arb.net.n_inputs == 202  # the RL id's flat observation, no mask
    assert arb.net.meta["normalize_obs"] is True and arb.net.meta["action_mask"] is False
    assert training["train_seeds_from"] >= 1000 and training["env_options"]["reward"] == "progress"


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_shipped_policy_passes_the_door_without_collision(seed):
    res = run_episode(scenarios().create("one-door-v0"), arbiters().create("policy"), seed, SimConfig(time_limit=60.0))
    assert res.metrics.passed and res.metrics.collisions == 0 and res.metrics.time_s < 30


def test_immunav_run_plays_a_policy_file(tmp_path, capsys):
    _net(2).save(tmp_path / "p.npz")
    model = f"model={tmp_path / 'p.npz'}"
    code = cli.main(
        ["run", "--arbiter", "policy", "--arbiter-opt", model, "--time-limit", "5", "--motion", "kinematic", "--json"]
    )
    assert code == 0
    row = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert row["arbiter"] == "policy" and row["time_s"] == pytest.approx(5.0)


def test_immunav_bench_runs_the_shipped_policy_on_workers(tmp_path, capsys):
    db = str(tmp_path / "r.sqlite")
    args = ["--seeds", "2", "--workers", "1", "--db", db, "--motion", "kinematic", "--time-limit", "5", "--no-progress"]
    assert cli.main(["bench", "--arbiters", "policy,subsumption", *args]) == 0
    capsys.readouterr()
    assert cli.main(["bench", "--summary-only", "--db", db, "--json"]) == 0
    summary = {g["arbiter"]: g for g in json.loads(capsys.readouterr().out)["summary"]}
    assert summary["policy-v0"]["runs"] == 2 and summary["subsumption-v0"]["runs"] == 2


def test_the_shipped_models_by_name():
    """``model=one-door`` is the default model, ``model=random-room`` the one trained in the random-room family;
    an unknown name is an error that lists the shipped ones."""
    assert arbiters().create("policy", {"model": "one-door"}).net.meta == arbiters().create("policy").net.meta
    arb = arbiters().create("policy", {"model": "random-room"})
    assert arb.net.meta["training"]["scenario"] == "random-room-v0"
    res = run_episode(scenarios().create("random-room-v0"), arb, 0, SimConfig(time_limit=100.0))
    assert res.metrics.passed
    shared = arbiters().create("policy", {"model": "one-door-4robots"}).net.meta["training"]
    assert shared["robots_per_arena"] == 4 and shared["via"] == "supersuit"
    with pytest.raises(ConfigError, match="a shipped one: one-door, random-room, one-door-4robots"):
        arbiters().create("policy", {"model": "no-such-model"})
