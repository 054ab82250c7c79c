"""Env inputs that are not what the spaces say are refused, never absorbed into the state."""

from __future__ import annotations

import numpy as np
import pytest

from immunav.framework import parallel_env
from immunav.framework.sim.render import top_down


@pytest.fixture
def behaviour_env():
    env = parallel_env("one-door-v0", n_robots=1, motion="kinematic")
    env.reset(seed=0)
    yield env
    env.close()


@pytest.mark.parametrize("act", [3.7, 3.0, "3", True, np.float32(2.0), np.array([1, 2]), 12, -1], ids=repr)
def test_a_behaviour_that_is_not_an_integer_0_to_11_is_refused_and_the_state_is_unchanged(behaviour_env, act):
    before = behaviour_env.state().copy()
    with pytest.raises(ValueError, match="behaviour action of robot_0 must be"):
        behaviour_env.step({"robot_0": act})
    assert np.array_equal(behaviour_env.state(), before)


@pytest.mark.parametrize("act", [3, np.int64(3), np.array(3), np.array([3])], ids=repr)
def test_integer_behaviours_of_any_integer_type_are_taken(behaviour_env, act):
    behaviour_env.step({"robot_0": act})
    assert behaviour_env.sim.running(0) is not None and int(behaviour_env.sim.running(0)) == 3


def test_nan_wheels_are_refused_and_infinite_ones_are_clipped_to_the_wheels_top_speed():
    env = parallel_env("one-door-v0", n_robots=1, action_type="wheels", motion="kinematic")
    env.reset(seed=0)
    before = env.state().copy()
    for bad in ([np.nan, 1.0], [1.0, -np.nan], [1.0, 2.0, 3.0], "ab"):
        with pytest.raises(ValueError, match="wheel action of robot_0 must"):
            env.step({"robot_0": bad})
        assert np.array_equal(env.state(), before)
    twin = parallel_env("one-door-v0", n_robots=1, action_type="wheels", motion="kinematic")
    twin.reset(seed=0)
    vmax = env.sim.config.world.robot.max_wheel_speed
    for _ in range(5):  # +-inf drives exactly as the top speed does, and the state stays finite
        env.step({"robot_0": [np.inf, -np.inf]})
        twin.step({"robot_0": [vmax, -vmax]})
    assert np.isfinite(env.state()).all() and np.allclose(env.state(), twin.state())
    env.close()
    twin.close()


@pytest.mark.parametrize("size", [(0, 0), (320, 0), (-1, 240), (3.5, 240), (True, 240), (5000, 240), (320,)], ids=repr)
def test_a_render_size_that_cannot_be_drawn_is_refused_at_construction(size):
    with pytest.raises(ValueError, match="render_size must be"):
        parallel_env("one-door-v0", n_robots=1, render_mode="rgb_array", render_size=size)


def test_top_down_refuses_a_zero_size_frame(behaviour_env):
    with pytest.raises(ValueError, match="render_size must be"):
        top_down(behaviour_env.sim.world, 0, 0)
    assert top_down(behaviour_env.sim.world, 8, 6).shape == (6, 8, 3)
