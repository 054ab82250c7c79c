"""One robot through Gymnasium's single-agent API: a thin wrapper over the PettingZoo env.

    import gymnasium, immunav.framework
    env = gymnasium.make("immunav/OneDoor-v0")         # one id per scenario (:mod:`.registration`)
    env = immunav.framework.gym_env("one-door-v0")      # the same env without Gymnasium's wrappers

Spaces, rewards and infos are the PettingZoo env's for its one agent (see :mod:`.pz_env` and :mod:`.spaces`):
an episode ends (``terminated``) when the robot passes, and is truncated at the scenario's time limit.
``reset(options={"start_poses": (x, y, yaw)})`` places the robot, ``reset(options={"start": ...})`` draws its
start (:mod:`.starts`).

**Limits.** However the episode's limit is set (the scenario's, ``max_cycles``, ``max_episode_s``, or
``gymnasium.make(..., max_episode_steps=N)``), the step that truncates carries the reward's truncation part:
the env applies it at its own limits, and the ids' specs add :class:`TruncationPenalty` outside Gymnasium's
``TimeLimit``, which applies it (once) when ``TimeLimit`` is the one that truncated.

**Masks.** :meth:`SingleRobotEnv.action_masks` is the current action mask as booleans (what sb3-contrib's
``MaskablePPO`` asks for), the same as the observation's ``action_mask``.

**Rendering.** ``metadata["render_modes"]`` lists ``"human"`` only where a display exists (on Linux,
``DISPLAY`` set), so Gymnasium's ``check_env`` with its defaults, which renders in every listed mode, passes
headless.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium.utils import EzPickle

from .pz_env import ImmunavParallelEnv, render_modes

__all__ = ["SingleRobotEnv", "TruncationPenalty", "gym_env"]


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
        self.metadata = {
            **type(self).metadata,
            "render_modes": render_modes(),
            "render_fps": self._env.metadata["render_fps"],
        }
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

    def action_masks(self) -> np.ndarray:
        """The behaviours the robot may choose now, as booleans (sb3-contrib's ``MaskablePPO`` interface)."""
        if self._env.action_type != "behaviour":
            raise ValueError("action masks are for behaviour actions; this env has action_type='wheels'")
        return self._env.action_mask_of(self._agent).astype(bool)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        obs, infos = self._env.reset(seed=seed, options=options)
        return obs[self._agent], infos[self._agent]

    def step(self, action):
        env = self._env  # the parallel env's step for its one agent, without its per-agent dicts
        if not env.agents:
            raise RuntimeError("step() called with no agents left: call reset()")
        moving = env.sim.active()
        chosen = {0: action} if action is not None and moving else {}
        truncate, over, active_s = env._step_core(chosen, moving)
        obs, rew, term, trunc, info = env._result(0, bool(moving), active_s, truncate, over)
        if term or trunc:
            env.agents = []
            env._live = set()
        if env.render_mode == "human":
            env.render()
        return obs, rew, term, trunc, info

    def render(self):
        return self._env.render()

    def close(self) -> None:
        self._env.close()


class TruncationPenalty(gymnasium.Wrapper, gymnasium.utils.RecordConstructorArgs):
    """Adds the reward's truncation part to a step that a wrapper inside (Gymnasium's ``TimeLimit``) truncated
    and the env did not: the penalty is then the same however the limit was set. The ids' specs put it outside
    ``TimeLimit``; it changes nothing else."""

    def __init__(self, env: gymnasium.Env) -> None:
        gymnasium.utils.RecordConstructorArgs.__init__(self)
        super().__init__(env)

    def step(self, action):
        obs, reward, term, trunc, info = self.env.step(action)
        parts = info.get("reward_parts")
        if trunc and not term and parts is not None and not parts.get("truncation"):
            weight = self.env.unwrapped.parallel.reward_fn.weights["truncation"]  # type: ignore[attr-defined]
            if weight:
                info = {**info, "reward_parts": {**parts, "truncation": weight}}
                reward = float(reward) + weight
        return obs, reward, term, trunc, info


def gym_env(scenario: str = "one-door-v0", render_mode: str | None = None, **options: Any) -> SingleRobotEnv:
    """A single-robot ``gymnasium.Env`` for ``scenario``."""
    return SingleRobotEnv(scenario, render_mode, **options)


def register_envs() -> None:
    """Deprecated: every scenario's ids are registered when ``immunav.framework`` is imported
    (:mod:`.registration`); this registers them again and warns once."""
    from ._deprecation import warn_once
    from .registration import register_ids

    warn_once("register_envs", "register_envs() is deprecated: the ids are registered on import of immunav.framework")
    register_ids()


def deprecated_scenario_env(scenario: str = "one-door-v0", render_mode: str | None = None, **options: Any):
    """``immunav/Scenario-v0``: deprecated; the per-scenario ids (``immunav/OneDoor-v0`` …) replace it."""
    from ._deprecation import warn_once
    from .registration import env_id

    warn_once(
        "immunav/Scenario-v0",
        f"the Gymnasium id 'immunav/Scenario-v0' is deprecated: use {env_id(scenario)!r} (one id per scenario)",
    )
    return SingleRobotEnv(scenario, render_mode, **options)
