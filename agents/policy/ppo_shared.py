"""PPO of one policy shared by the robots of each arena, through SuperSuit: the ``robots`` setting of :mod:`.ppo`.

    from immunav.agents.policy.ppo import PPOSettings, train_ppo
    run = train_ppo(PPOSettings(robots=4, envs=1, steps=500_000), state=Path("ppo4.npz.state"))

Each arena is the scenario's multi-robot ``ParallelEnv`` (:func:`immunav.framework.parallel_env`, the learner's
defaults of the RL id) with ``finished="keep"``: a robot that passes the door leaves the arena and stays in the
API as a placeholder (zero observation, reward 0, its action ignored) until the arena's episode ends, when every
robot is terminated (passed) or truncated (did not) at once. That is SuperSuit's *black death*
(``black_death_v3``) done by the env itself: the number of agents never changes, which SuperSuit's
``pettingzoo_env_to_vec_env_v1`` needs. ``concat_vec_envs_v1(..., base_class="stable_baselines3")`` joins the
arenas into one SB3 ``VecEnv`` of ``envs × robots`` sub-envs, one per robot, and SB3's PPO trains one network on
all of them (parameter sharing). The budget ``steps`` counts robot decisions over all arenas, placeholders'
included (SB3's ``total_timesteps``).

SuperSuit merges the info of the step that ends an arena's episode with the first info of the next one; the
arena is wrapped (:class:`_EndInfo`) so that the ending step keeps, per robot, whether it passed and whether it
was truncated: the recorder restores ``passed`` (the episode counts) and sets ``TimeLimit.truncated``, so a
truncated robot's last step is bootstrapped as in the one-robot training.

Seeds as in :mod:`.ppo`: arena k's first episode is seed ``1000 + 1000·seed + k``, later ones are drawn from that
seed's stream. **Checkpoints** are the one-robot ones (:func:`.ppo._snapshot`), with per arena its episode's seed,
its seed stream and the robots' actions at every decision since that episode began; :meth:`rebuild` replays them.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from pettingzoo import ParallelEnv

from ._replay import MAX_REPLAY, obs_parts

__all__ = ["shared_recorder"]


class _EndInfo(ParallelEnv):
    """A ``ParallelEnv`` as it is, except that the step which ends the episode adds ``infos[agent]["end"] =
    {"passed": ..., "truncated": ...}`` (a key no first info of an episode has, so SuperSuit's merge keeps it)."""

    def __init__(self, env: Any) -> None:
        self.env = env
        self.possible_agents = list(env.possible_agents)
        self.metadata = env.metadata

    @property
    def agents(self) -> list[str]:
        return self.env.agents

    @property
    def unwrapped(self) -> Any:
        return self.env

    @property
    def render_mode(self) -> str | None:
        return self.env.render_mode

    def observation_space(self, agent: str) -> Any:
        return self.env.observation_space(agent)

    def action_space(self, agent: str) -> Any:
        return self.env.action_space(agent)

    def reset(self, seed: int | None = None, options: dict | None = None) -> Any:
        return self.env.reset(seed=seed, options=options)

    def step(self, actions: dict[str, Any]) -> Any:
        obs, rewards, terms, truncs, infos = self.env.step(actions)
        if not self.env.agents:
            for a in infos:
                infos[a] = {**infos[a], "end": {"passed": bool(infos[a]["passed"]), "truncated": bool(truncs[a])}}
        return obs, rewards, terms, truncs, infos

    def render(self) -> Any:
        return self.env.render()

    def close(self) -> None:
        self.env.close()


def _make_vec(s: Any) -> Any:
    """SuperSuit's SB3 ``VecEnv`` over ``s.envs`` arenas of ``s.robots`` robots each (``s``: a
    :class:`~.ppo.PPOSettings`)."""
    import supersuit as ss

    from immunav.framework import parallel_env
    from immunav.framework.envs import RL_DEFAULTS

    penv = parallel_env(s.scenario, n_robots=s.robots, finished="keep", **{**RL_DEFAULTS, **s.env_kwargs()})
    try:
        markov = ss.pettingzoo_env_to_vec_env_v1(_EndInfo(penv))
        return ss.concat_vec_envs_v1(markov, s.envs, num_cpus=0, base_class="stable_baselines3")
    finally:
        penv.close()  # every arena is a copy rebuilt from its constructor's arguments, with a client of its own


def shared_recorder(s: Any, holdout_below: int) -> Any:
    """SuperSuit's vector env of ``s`` (a :class:`~.ppo.PPOSettings`) wrapped so that it keeps, per arena, the
    current episode (seed and seed stream) and every robot's actions since it began, and restores the ending
    step's ``passed`` and ``TimeLimit.truncated`` per robot; ``seed(n)`` sets arena k's first episode to
    ``n + k``."""
    inner = _make_vec(s)
    with warnings.catch_warnings():  # SB3 asks SuperSuit's env for render_mode, which it does not pass on
        warnings.filterwarnings("ignore", message="The `render_mode` attribute is not defined")
        return _recorder_class()(inner, s.robots, holdout_below)


def _recorder_class() -> type:
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class SharedRecorder(VecEnvWrapper):
        def __init__(self, inner: Any, robots: int, holdout_below: int) -> None:
            super().__init__(inner)
            self.concat = inner.venv  # SuperSuit's ConcatVecEnv of one MarkovVectorEnv per arena
            self.robots, self.arenas, self.holdout_below = robots, len(self.concat.vec_envs), holdout_below
            self.episodes: list[dict[str, Any]] = [{} for _ in range(self.arenas)]
            self.actions: list[list[list[int]]] = [[] for _ in range(self.arenas)]
            self.overlap = 0
            self.first_seed: int | None = None
            first = self.parallel(0)
            self.decision_s = first.sim.config.world.control_dt * first.action_repeat

        def parallel(self, k: int) -> Any:
            """Arena k's :class:`~immunav.framework.envs.pz_env.ImmunavParallelEnv`."""
            return self.concat.vec_envs[k].par_env.env

        def seed(self, seed: int | None = None) -> list[None]:  # ConcatVecEnv has no seed(): kept for reset()
            self.first_seed = None if seed is None else int(seed)
            return [None] * self.num_envs

        def _begin(self, k: int) -> None:
            env = self.parallel(k)
            self.episodes[k] = {"seed": env.episode_seed, "stream": env.seed_stream_state()}
            self.actions[k] = []
            self.overlap += int(env.episode_seed < self.holdout_below)

        def reset(self) -> Any:
            obs, self.venv.reset_infos = self.concat.reset(seed=self.first_seed)
            self.first_seed = None  # later resets draw from each arena's stream
            for k in range(self.arenas):
                self._begin(k)
            return obs

        def step_async(self, actions: np.ndarray) -> None:
            self._sent = [int(a) for a in np.asarray(actions).reshape(self.num_envs)]
            self.venv.step_async(actions)

        def step_wait(self) -> Any:
            obs, rew, dones, infos = self.venv.step_wait()
            r = self.robots
            for k in range(self.arenas):
                part = slice(k * r, (k + 1) * r)
                if not dones[part].any():
                    self.actions[k].append(self._sent[part])
                    continue
                _restore_end(k, dones[part], infos[part])
                self._begin(k)
            return obs, rew, dones, infos

        def rebuild(self, envs: list[dict[str, Any]], last_obs: dict[str, np.ndarray]) -> Any:
            """Each arena replayed to where the checkpoint left it; the observation must be the one saved."""
            return _rebuild(self, envs, last_obs)

    return SharedRecorder


def _restore_end(k: int, dones: np.ndarray, infos: list[dict[str, Any]]) -> None:
    """The ending step's ``passed`` and ``TimeLimit.truncated`` of each robot of arena k, from ``infos[i]["end"]``."""
    if not dones.all():
        raise RuntimeError(f"arena {k}: some robots' episodes ended and not others' (finished='keep')")
    for info in infos:
        end = info.pop("end")
        info["passed"], info["TimeLimit.truncated"] = end["passed"], end["truncated"]


def _checked_actions(k: int, acts: Any, robots: int, n_actions: int) -> list[dict[str, int]]:
    if not isinstance(acts, list) or len(acts) > MAX_REPLAY:
        raise ValueError(f"arena {k}: its actions are not a list of at most {MAX_REPLAY} decisions")
    out = []
    for step in acts:
        if not isinstance(step, list) or len(step) != robots:
            raise ValueError(f"arena {k}: a decision is not one action per robot ({robots})")
        if not all(isinstance(a, int) and not isinstance(a, bool) and 0 <= a < n_actions for a in step):
            raise ValueError(f"arena {k}: an action is not a behaviour 0..{n_actions - 1}")
        out.append({f"robot_{j}": a for j, a in enumerate(step)})
    return out


def _rebuild(venv: Any, envs: Any, last_obs: dict[str, np.ndarray]) -> Any:
    from immunav.framework.validation import MAX_SEED

    if not isinstance(envs, list) or len(envs) != venv.arenas:
        raise ValueError(f"the state has {len(envs) if isinstance(envs, list) else 'no'} arenas, the run {venv.arenas}")
    n_actions = int(venv.action_space.n)
    per_arena = []
    for k, e in enumerate(envs):
        seed = e["seed"]
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
            raise ValueError(f"arena {k}: seed {seed!r} is not a seed")
        steps = _checked_actions(k, e["actions"], venv.robots, n_actions)
        markov, env = venv.concat.vec_envs[k], venv.parallel(k)
        obs, _ = env.reset(seed=seed)
        env.set_seed_stream_state(e["stream"])
        for i, act in enumerate(steps):
            obs, *_ = env.step(act)
            if not env.agents:
                raise ValueError(f"replay of arena {k}: the episode (seed {seed}) ends at decision {i + 1}")
        per_arena.append(markov.concat_obs(obs))
        venv.episodes[k] = {"seed": seed, "stream": e["stream"]}
        venv.actions[k] = [list(step) for step in e["actions"]]
    out = venv.concat.concat_obs(per_arena)
    rebuilt = obs_parts(out)
    if set(rebuilt) != set(last_obs) or not all(np.array_equal(rebuilt[k], last_obs[k]) for k in rebuilt):
        raise ValueError("the rebuilt arenas do not reach the saved observations (another immunav version?)")
    return out
