"""One robot through Gymnasium's single-agent API: a thin wrapper over the PettingZoo env.

    from immunav.framework import gym_env
    env = gym_env("one-door-v0")          # or gymnasium.make("immunav/OneDoor-v0") after register_envs()

Spaces, rewards and infos are the PettingZoo env's for its one agent (see :mod:`.pz_env`): an episode ends
(``terminated``) when the robot passes, and is truncated at the scenario's time limit.
"""

from __future__ import annotations

from typing import Any

import gymnasium

from .pz_env import ImmunavParallelEnv

__all__ = ["SingleRobotEnv", "gym_env", "register_envs"]


class SingleRobotEnv(gymnasium.Env):
    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 10}  # noqa: RUF012 - gymnasium.Env declares it so

    def __init__(self, scenario: str = "one-door-v0", render_mode: str | None = None, **options: Any) -> None:
        self._env = ImmunavParallelEnv(scenario, 1, render_mode, **options)
        self._agent = self._env.possible_agents[0]
        self.observation_space = self._env.observation_space(self._agent)
        self.action_space = self._env.action_space(self._agent)
        self.render_mode = render_mode

    @property
    def parallel(self) -> ImmunavParallelEnv:
        """The underlying one-robot PettingZoo env."""
        return self._env

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs, infos = self._env.reset(seed=seed, options=options)
        return obs[self._agent], infos[self._agent]

    def step(self, action):
        obs, rew, term, trunc, info = self._env.step({self._agent: action})
        a = self._agent
        return obs[a], float(rew[a]), bool(term[a]), bool(trunc[a]), info[a]

    def render(self):
        return self._env.render()

    def close(self) -> None:
        self._env.close()


def gym_env(scenario: str = "one-door-v0", render_mode: str | None = None, **options: Any) -> SingleRobotEnv:
    """A single-robot ``gymnasium.Env`` for ``scenario``."""
    return SingleRobotEnv(scenario, render_mode, **options)


def register_envs() -> None:
    """Register ``immunav/OneDoor-v0`` (and ``immunav/Scenario-v0`` taking ``scenario=``) with Gymnasium."""
    for env_id, kwargs in (("immunav/OneDoor-v0", {"scenario": "one-door-v0"}), ("immunav/Scenario-v0", {})):
        if env_id not in gymnasium.registry:
            gymnasium.register(
                env_id,
                entry_point="immunav.framework.envs.gym_wrapper:SingleRobotEnv",
                kwargs=kwargs,
                disable_env_checker=False,
            )
