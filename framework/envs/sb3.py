"""Stable-Baselines3's ``VecEnv`` over a Gymnasium vector env (SB3 takes only its own vector type).

    import gymnasium, immunav.framework
    from gymnasium.vector import AutoresetMode
    from immunav.framework.envs import SB3VecEnv, make_sb3_vec
    venv = make_sb3_vec("immunav/OneDoorRL-v0", n_envs=2, seed=1000)   # or SB3VecEnv(gymnasium.make_vec(...))
    model = stable_baselines3.PPO("MlpPolicy", venv).learn(10_000)

The vector env must autoreset in the same step (``vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP}``,
what :func:`make_sb3_vec` asks for): the final observation then goes to ``infos[i]["terminal_observation"]`` and a
truncation to ``infos[i]["TimeLimit.truncated"]``, as SB3 expects. ``env_method("action_masks")`` reaches every
sub-env, so sb3-contrib's ``MaskablePPO`` takes it unchanged. Needs the ``rl`` extra (``pip install
'immunav[rl]'``); importing this module imports Stable-Baselines3.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv

__all__ = ["SB3VecEnv", "make_sb3_vec"]


def _unbatch(infos: dict[str, Any], n: int) -> list[dict[str, Any]]:
    """Gymnasium's vector infos (a dict of arrays with ``_key`` masks) as one dict per environment."""
    out: list[dict[str, Any]] = [{} for _ in range(n)]
    for key, value in infos.items():
        if key.startswith("_"):
            continue
        mask = infos.get(f"_{key}", np.ones(n, bool))
        items = _unbatch(value, n) if isinstance(value, dict) else value
        for i in range(n):
            if mask[i]:
                out[i][key] = items[i]
    return out


class SB3VecEnv(VecEnv):
    """A Gymnasium vector env with same-step autoreset as an SB3 ``VecEnv``."""

    def __init__(self, venv: Any) -> None:  # a gymnasium.vector.VectorEnv (SyncVectorEnv, AsyncVectorEnv)
        if venv.metadata.get("autoreset_mode") != AutoresetMode.SAME_STEP:
            raise ValueError(
                "SB3 needs same-step autoreset: make the vector env with "
                "vector_kwargs={'autoreset_mode': AutoresetMode.SAME_STEP}, got "
                f"{venv.metadata.get('autoreset_mode')!r}"
            )
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)

    def reset(self):
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        obs, infos = self.venv.reset(seed=seeds)
        self.reset_infos = _unbatch(infos, self.num_envs)
        self._reset_seeds()
        return obs

    def step_async(self, actions) -> None:
        self._actions = actions

    def step_wait(self):
        obs, rew, term, trunc, infos = self.venv.step(self._actions)
        dones = np.logical_or(term, trunc)
        out = []
        for i, info in enumerate(_unbatch(infos, self.num_envs)):
            if dones[i]:  # this step's info is under final_info; the top level is the new episode's
                info = {
                    **info.get("final_info", {}),
                    "terminal_observation": info["final_obs"],
                    "TimeLimit.truncated": bool(trunc[i] and not term[i]),
                }
            out.append(info)
        return obs, rew.astype(np.float32), dones, out

    def close(self) -> None:
        self.venv.close()

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [int(indices)] if isinstance(indices, (int, np.integer)) else [int(i) for i in indices]

    def get_attr(self, attr_name, indices=None):
        if attr_name == "render_mode":
            values = [self.venv.render_mode] * self.num_envs
        else:
            values = list(self.venv.get_attr(attr_name))
        return [values[i] for i in self._indices(indices)]

    def set_attr(self, attr_name, value, indices=None) -> None:
        if indices is not None and self._indices(indices) != list(range(self.num_envs)):
            raise ValueError("set_attr on some sub-envs only is not supported by Gymnasium's vector envs")
        self.venv.set_attr(attr_name, value)

    def env_method(self, method_name, *args, indices=None, **kwargs):
        values = list(self.venv.call(method_name, *args, **kwargs))
        return [values[i] for i in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * len(self._indices(indices))


def make_sb3_vec(
    env_id: str, n_envs: int = 1, seed: int | None = None, vectorization_mode: str | None = None, **kwargs: Any
) -> SB3VecEnv:
    """``gymnasium.make_vec(env_id, n_envs, vectorization_mode, **kwargs)`` with same-step autoreset, as an SB3
    ``VecEnv``; ``seed`` seeds the first reset (sub-env k gets ``seed + k``). ``vectorization_mode`` None: the
    id's own vector env (:class:`~.vector.ImmunavVectorEnv`), or ``"sync"``/``"async"`` for Gymnasium's."""
    same = AutoresetMode.SAME_STEP
    spec = gymnasium.spec(env_id)
    native = vectorization_mode == "vector_entry_point" or (
        vectorization_mode is None and spec.vector_entry_point is not None
    )
    extra: dict[str, Any] = {"autoreset_mode": same} if native else {"vector_kwargs": {"autoreset_mode": same}}
    venv = SB3VecEnv(
        gymnasium.make_vec(env_id, num_envs=n_envs, vectorization_mode=vectorization_mode, **extra, **kwargs)
    )
    if seed is not None:
        venv.seed(seed)
    return venv
