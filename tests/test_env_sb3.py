"""The package's Stable-Baselines3 adapter (:mod:`immunav.framework.envs.sb3`): PPO and sb3-contrib's
MaskablePPO each train a few thousand steps through it over episodes that end, with masks that agree.
Skipped where the ``rl`` extra is not installed."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

# found, not imported: importing it imports torch (~3 s), which every xdist worker would pay at collection
if importlib.util.find_spec("stable_baselines3") is None:
    pytest.skip("Stable-Baselines3 is not installed (pip install 'immunav[rl]')", allow_module_level=True)


SHORT = {"n_steps": 256, "batch_size": 128, "n_epochs": 2, "device": "cpu", "seed": 0}
KW = {"motion": "kinematic", "max_episode_s": 15.0}


def _ends():
    """A callback counting the episodes that end (and those truncated), each with its terminal observation."""
    from stable_baselines3.common.callbacks import BaseCallback

    class _Ends(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.ends = self.truncated = 0

        def _on_step(self) -> bool:
            for done, info in zip(self.locals["dones"], self.locals["infos"]):
                if done:
                    self.ends += 1
                    self.truncated += bool(info["TimeLimit.truncated"])
                    assert "terminal_observation" in info
            return True

    return _Ends()


@pytest.mark.slow
def test_ppo_trains_through_the_adapter_with_mlp_policy():
    from stable_baselines3 import PPO

    from immunav.framework.envs import make_sb3_vec

    venv = make_sb3_vec("immunav/OneDoorRL-v0", 2, seed=1000, **KW)
    assert venv.observation_space.shape == (202,)  # flat: MlpPolicy
    ends = _ends()
    model = PPO("MlpPolicy", venv, **SHORT).learn(2048, callback=ends)
    assert model.num_timesteps == 2048 and ends.ends >= 4 and ends.truncated >= 1
    venv.close()


@pytest.mark.slow
def test_maskable_ppo_trains_through_the_adapter_and_masks_agree():
    contrib = pytest.importorskip("sb3_contrib", reason="sb3-contrib is not installed")
    from sb3_contrib.common.maskable.utils import get_action_masks

    from immunav.framework.envs import make_sb3_vec

    venv = make_sb3_vec("immunav/OneDoorRL-v0", 2, seed=1000, **KW)
    obs = venv.reset()
    masks = get_action_masks(venv)
    assert masks.shape == (2, 12) and masks.dtype == bool
    base = [e.unwrapped for e in venv.venv.envs]
    for k in range(2):
        assert np.array_equal(masks[k], base[k].parallel.action_mask_of("robot_0").astype(bool))
    assert obs.shape == (2, 202)
    ends = _ends()
    model = contrib.MaskablePPO("MlpPolicy", venv, **SHORT).learn(2048, callback=ends)
    assert model.num_timesteps == 2048 and ends.ends >= 4
    venv.close()


def test_the_adapter_refuses_next_step_autoreset():
    import gymnasium

    from immunav.framework.envs import SB3VecEnv

    vec = gymnasium.make_vec("immunav/OneDoorRL-v0", num_envs=1, motion="kinematic")
    with pytest.raises(ValueError, match="same-step autoreset"):
        SB3VecEnv(vec)
    vec.close()


def test_env_method_and_get_attr_follow_sb3s_indices():
    from immunav.framework.envs import make_sb3_vec

    venv = make_sb3_vec("immunav/OneDoorRL-v0", 2, seed=1000, **KW)
    venv.reset()
    assert len(venv.env_method("action_masks", indices=[1])) == 1
    assert venv.get_attr("render_mode") == [None, None]
    venv.close()
