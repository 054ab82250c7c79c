"""``examples/train_ppo.py``: Stable-Baselines3 PPO trains through both ways in over episodes that end, and what
it saves plays as ``policy-v0`` with SB3's own decisions. Skipped where the ``rl`` extra is not installed."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from immunav.agents.policy import MlpPolicy, PolicyArbiter, PolicyConfig
from immunav.framework import SimConfig, WorldConfig, parallel_env, run_episode, scenarios

# found, not imported: importing them imports torch (~3 s), which every xdist worker would pay at collection
for _name, _dist in (("stable_baselines3", "Stable-Baselines3"), ("supersuit", "SuperSuit")):
    if importlib.util.find_spec(_name) is None:
        pytest.skip(f"{_dist} is not installed (pip install 'immunav[rl]')", allow_module_level=True)

PATH = Path(__file__).resolve().parents[1] / "examples" / "train_ppo.py"
SHORT = {"n_steps": 64, "batch_size": 64, "n_epochs": 1}  # a few seconds of training, not a useful policy


@pytest.fixture(scope="module")
def train_ppo():
    spec = importlib.util.spec_from_file_location("train_ppo", PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("via", ["gym", "supersuit"])
def test_ppo_trains_over_episodes_that_end(train_ppo, via, tmp_path):
    res = train_ppo.run(
        512,
        via,
        envs=2,
        robots=2,
        max_cycles=40,
        motion="kinematic",
        ppo=SHORT,
        out=str(tmp_path / "m.zip"),
        export=str(tmp_path / "m.npz"),
    )
    assert res["steps"] == 512 and res["episodes_truncated"] >= 4
    assert res["simulated_robot_s"] == pytest.approx(51.2) and res["wall_s"] > 0
    assert (tmp_path / "m.zip").is_file() and (tmp_path / "m.npz").is_file()
    net = MlpPolicy.load(tmp_path / "m.npz")
    assert net.meta["training"]["via"] == via
    assert net.meta["action_mask"] is False and net.meta["normalize_obs"] is True  # the RL id's observation
    assert net.meta["training"]["train_seeds_from"] >= 1000  # never the evaluation seeds


def test_a_trained_model_plays_as_an_arbiter_with_sb3s_own_decisions(train_ppo, tmp_path):
    from stable_baselines3 import PPO

    train_ppo.run(256, "gym", max_cycles=30, motion="kinematic", ppo=SHORT, out=str(tmp_path / "m.zip"))
    model = PPO.load(str(tmp_path / "m.zip"), device="cpu")
    arb = PolicyArbiter(PolicyConfig(model=str(tmp_path / "m.zip")))
    env = parallel_env(n_robots=1, motion="kinematic", action_mask=False, normalize_obs=True)
    obs, _ = env.reset(seed=0)
    for _ in range(200):
        o = obs["robot_0"]
        sb3 = int(model.predict(o, deterministic=True)[0])
        assert int(np.argmax(arb.net.logits(o))) == sb3
        obs, *_ = env.step({"robot_0": sb3})
        if not env.agents:
            obs, _ = env.reset()
    env.close()
    cfg = SimConfig(world=WorldConfig(motion="kinematic"), time_limit=10.0)
    res = run_episode(scenarios().create("one-door-v0"), arb, 0, cfg)
    assert res.metrics.time_s <= 10.0


def test_the_script_reports_its_figures(train_ppo, capsys):
    assert train_ppo.main(["--steps", "128", "--n-steps", "64", "--max-cycles", "20", "--motion", "kinematic"]) == 0
    out = capsys.readouterr().out
    assert "PPO via gym on immunav/OneDoorRL-v0: 128 steps" in out and "truncated" in out


@pytest.mark.slow
def test_the_script_evaluates_the_export_and_prints_one_json_line_last(train_ppo, capsys, tmp_path):
    import json

    argv = ["--steps", "128", "--n-steps", "64", "--motion", "kinematic", "--reward", "success"]
    assert train_ppo.main([*argv, "--export", str(tmp_path / "m.npz"), "--eval-seeds", "2"]) == 0
    last = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert set(last) >= {"success_rate", "success_ci95", "mean_time_s", "collisions_per_episode"}
    assert 0 <= last["success_rate"] <= 1 and last["eval_seeds"] == "0-1"
    lo, hi = last["success_ci95"]
    assert lo <= last["success_rate"] <= hi


def test_wilson_interval(train_ppo):
    assert train_ppo.wilson(100, 100)[0] == pytest.approx(0.963, abs=1e-3)
    assert train_ppo.wilson(95, 100) == pytest.approx((0.888, 0.978), abs=1e-3)
