"""One robot through Gymnasium's single-agent API: a thin wrapper over the PettingZoo env.

    import gymnasium, immunav.framework
    env = gymnasium.make("immunav/OneDoor-v0")         # one id per scenario (:mod:`.registration`)
    env = immunav.framework.gym_env("one-door-v0")      # the same env without Gymnasium's wrappers

Spaces, rewards and infos are the PettingZoo env's for its one agent (see :mod:`.pz_env` and :mod:`.spaces`):
an episode ends (``terminated``) when the robot passes, and is truncated at the scenario's time limit.
``reset(options={"start_poses": (x, y, yaw)})`` places the robot, ``reset(options={"start": ...})`` draws its
start (:mod:`.starts`).

**Limits.** However the episode's limit is set (the scenario's, ``max_cycles``, ``max_episode_s``,
``gymnasium.make(..., max_episode_steps=N)`` or the spec's default ``max_episode_steps``), the step that
truncates carries the reward's truncation part, because the env itself truncates at that step. Gymnasium gives
an env no way to learn the ``TimeLimit`` that ``make`` puts outside it (``make`` sets ``env.unwrapped.spec``
with ``max_episode_steps=None``, and a spec with a vector entry point may not carry wrappers), so an env that
``gymnasium.make`` constructs reads the step limit ``make`` is about to apply (its ``max_episode_steps``
argument, else the spec's; none for -1) from ``make``'s call and takes it as ``max_cycles`` (the smaller of
the two if both are given). ``TimeLimit`` then ends the episode at the step the env already truncated.
:class:`TruncationPenalty` is for a ``TimeLimit`` the user adds by hand.

**Masks.** :meth:`SingleRobotEnv.action_masks` is the current action mask as booleans (what sb3-contrib's
``MaskablePPO`` asks for), the same as the observation's ``action_mask``.

**Rendering.** ``metadata["render_modes"]`` lists ``"human"`` only where a display exists (on Linux,
``DISPLAY`` set), so Gymnasium's ``check_env`` with its defaults, which renders in every listed mode, passes
headless.
"""

from __future__ import annotations

import inspect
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
        options = _with_make_limit(options, _make_limit())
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
        if env._one_period:
            out = env._step_one(action)
            if env.render_mode == "human":
                env.render()
            return out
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


def _make_limit(depth: int = 4) -> int | None:
    """The step limit of the ``TimeLimit`` that ``gymnasium.make`` will put on the env being constructed (its
    ``max_episode_steps`` argument, else its spec's), or None: not made by ``gymnasium.make`` within ``depth``
    calls of the constructor, or made without a ``TimeLimit`` (-1, or no limit anywhere).

    Read from ``make``'s frame (only its ``max_episode_steps`` and ``env_spec``, only when the frame's code is
    Gymnasium's ``make``): Gymnasium passes the limit to ``TimeLimit`` only, never to the env."""
    from gymnasium.envs.registration import make

    frame = inspect.currentframe()
    frame = frame.f_back.f_back if frame is not None and frame.f_back is not None else None  # the constructor's caller
    for _ in range(depth):
        if frame is None:
            return None
        if frame.f_code is make.__code__:
            break
        frame = frame.f_back
    else:
        return None
    local = frame.f_locals
    del frame
    limit = local.get("max_episode_steps")
    if limit is None:
        limit = getattr(local.get("env_spec"), "max_episode_steps", None)
    if isinstance(limit, bool) or not isinstance(limit, int) or limit < 1:
        return None
    return limit


def _with_make_limit(options: dict[str, Any], limit: int | None) -> dict[str, Any]:
    """``options`` with ``max_cycles`` at most ``limit`` (a bad ``max_cycles`` is left for the env to refuse)."""
    if limit is None:
        return options
    given = options.get("max_cycles")
    if given is None:
        return {**options, "max_cycles": limit}
    if isinstance(given, int) and not isinstance(given, bool) and given > limit:
        return {**options, "max_cycles": limit}
    return options


class TruncationPenalty(gymnasium.Wrapper, gymnasium.utils.RecordConstructorArgs):
    """Adds the reward's truncation part to a step that a wrapper inside (a ``TimeLimit`` added by hand, not by
    ``gymnasium.make``, whose limit the env applies itself) truncated and the env did not, once; it changes
    nothing else."""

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
