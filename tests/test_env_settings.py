"""The simulation's named settings (the command line's flags, from the fields' metadata) are env keywords too:
``gymnasium.make(id, laser_noise=0.0)`` plays as the env built on the equivalent ``SimConfig``."""

from __future__ import annotations

from dataclasses import replace

import gymnasium
import numpy as np
import pytest

import immunav.framework  # noqa: F401  (registers the ids)
from immunav.framework import SimConfig, WorldConfig


def _rollout(env, seed: int, steps: int = 40) -> list:
    obs, _ = env.reset(seed=seed)
    out = [np.asarray(obs["observation"]).copy()]
    for _ in range(steps):
        obs, reward, term, trunc, _ = env.step(1)
        out.append((np.asarray(obs["observation"]).copy(), reward, term, trunc))
        if term or trunc:
            break
    return out


def test_sim_settings_as_env_keywords_equal_the_same_simconfig():
    world = WorldConfig(motion="kinematic")
    laser = replace(world.laser, noise_std=0.0, beams=61)
    cfg = SimConfig(world=replace(world, laser=laser, wheel_noise=0.0))
    by_name = gymnasium.make("immunav/OneDoor-v0", motion="kinematic", laser_noise=0.0, laser_beams=61, wheel_noise=0)
    by_config = gymnasium.make("immunav/OneDoor-v0", config=cfg)
    try:
        a, b = _rollout(by_name, 5), _rollout(by_config, 5)
        assert len(a) == len(b) and np.array_equal(a[0], b[0])
        for x, y in zip(a[1:], b[1:]):
            assert np.array_equal(x[0], y[0]) and x[1:] == y[1:]
        assert by_name.unwrapped.parallel.sim.config.world.laser.beams == 61
    finally:
        by_name.close()
        by_config.close()


def test_a_bad_or_unknown_setting_is_refused_naming_it():
    with pytest.raises(ValueError, match="laser_noise"):
        gymnasium.make("immunav/OneDoor-v0", laser_noise=-1.0)
    with pytest.raises(TypeError, match="laser_noise"):  # the unknown option's message lists the settings
        gymnasium.make("immunav/OneDoor-v0", laser_nois=0.1)
