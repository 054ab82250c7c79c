"""One robot through Gymnasium's single-agent API: a thin wrapper over the PettingZoo env.

    import gymnasium, immunav.framework
    env = gymnasium.make("immunav/OneDoor-v0")         # one id per scenario (:mod:`.registration`)
    env = immunav.framework.gym_env("one-door-v0")      # the same env without Gymnasium's wrappers

Spaces, rewards and infos are the PettingZoo env's for its one agent (see :mod:`.pz_env` and :mod:`.spaces`):
an episode ends (``terminated``) when the robot passes, and is truncated at the scenario's time limit.
``reset(options={"start_poses": (x, y, yaw)})`` places the robot.
"""

from __future__ import annotations

from typing import Any

import gymnasium
from gymnasium.utils import EzPickle

from .pz_env import ImmunavParallelEnv

__all__ = ["SingleRobotEnv", "gym_env"]


class SingleRobotEnv(gymnasium.Env, EzPickle):
    """One robot in ``scenario``; ``options`` are :class:`~.pz_env.ImmunavParallelEnv`'s keyword arguments."""

    metadata: dict[str, Any] = {"render_modes": ["rgb_array", "human"], "render_fps": 10}  # noqa: RUF012 - as gymnasium.Env

    def __init__(self, scenario: str = "one-door-v0", render_mode: str | None = None, **options: Any) -> None:
        EzPickle.__init__(self, scenario, render_mode, **options)
        if "n_robots" in options:
            raise ValueError("the single-robot env has one robot: use parallel_env(...) for n_robots")
        self._env = ImmunavParallelEnv(scenario, 1, render_mode, **options)
        self._agent = self._env.possible_agents[0]
        self.observation_space = self._env.observation_space(self._agent)
        self.action_space = self._env.action_space(self._agent)
        self.metadata = {**type(self).metadata, "render_fps": self._env.metadata["render_fps"]}
        self.render_mode = render_mode

    def __getstate__(self) -> dict[str, Any]:
        """The constructor's arguments (``EzPickle``) and the spec ``gymnasium.make`` gave it."""
        return {**EzPickle.__getstate__(self), "spec": self.spec}

    def __setstate__(self, state: dict[str, Any]) -> None:
        EzPickle.__setstate__(self, state)
        self.spec = state.get("spec")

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
