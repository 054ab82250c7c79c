"""N single-robot arenas stepped in one process as one Gymnasium ``VectorEnv``.

    import gymnasium, immunav.framework
    vec = gymnasium.make_vec("immunav/OneDoorFlat-v0", num_envs=16, vectorization_mode="vector_entry_point")
    obs, infos = vec.reset(seed=0)                      # sub-env k is seeded 0 + k
    obs, rewards, terms, truncs, infos = vec.step(vec.action_space.sample())
    masks = vec.action_masks()                          # (16, 12) booleans

Every id's spec has this env as its ``vector_entry_point``, so it is also what ``gymnasium.make_vec(id, n)``
gives by default (``vectorization_mode="sync"`` or ``"async"`` still give Gymnasium's wrappers). Each sub-env
is a :class:`~.gym_wrapper.SingleRobotEnv` with its own simulation, and sub-env k with seed ``s + k`` plays
exactly as ``gymnasium.make(id)`` reset with that seed (tested).

**Stepped together.** With kinematic motion and planar sensing (``lockstep=None``, the default, where it can;
``lockstep=True`` insists and says why it cannot), the sub-envs' simulations are stepped together by
:class:`~immunav.framework.runner.lockstep.LockstepArenas`: two compiled calls move, sense and observe every
arena, each against its own walls and with its own noise stream, and a step in which every sub-env goes on
encodes all flat observations in one more call and batches the infos from their values. Otherwise
(``lockstep=False``, wheel dynamics, PyBullet ray casts, a GUI; :attr:`ImmunavVectorEnv.lockstep_off` says
which) the sub-envs are stepped one after the other, without Gymnasium's per-env wrapper chain. Both give the
same observations, rewards, infos and masks, value for value (tested).

**Autoreset** (Gymnasium 1.x, ``metadata["autoreset_mode"]``): ``AutoresetMode.NEXT_STEP`` by default, as
Gymnasium's own vector envs: the step that ends an episode returns its last observation; the next step resets
that sub-env (seed ``None``: drawn from its first seed's stream) and ignores its action, returning reward 0 and
the new episode's first observation and info. ``autoreset_mode=AutoresetMode.SAME_STEP`` (what
:class:`~.sb3.SB3VecEnv` needs) resets at once and puts the last observation and info in
``infos["final_obs"]`` and ``infos["final_info"]``.

**Limits.** ``max_episode_steps`` (the spec's, given by ``make_vec``) truncates as Gymnasium's ``TimeLimit``
does, and adds the reward's truncation part, as ``gymnasium.make(id, max_episode_steps=N)`` gives it.

**Infos** are batched as Gymnasium's vector envs batch them: a dict of arrays with a ``_key`` mask per key.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..nav.behaviours import N_BEHAVIOURS
from ..runner.lockstep import LockstepArenas, lockstep_unsupported
from .actions import behaviour_action, wheel_action
from .gym_wrapper import SingleRobotEnv
from .infos import INFO_KEYS, antigen_names_of_bytes
from .spaces import allowed_many, stack_observations

__all__ = ["ImmunavVectorEnv", "make_vector_env"]


class ImmunavVectorEnv(VectorEnv):
    """``num_envs`` :class:`~.gym_wrapper.SingleRobotEnv` arenas in one process; see the module docstring."""

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str = "one-door-v0",
        render_mode: str | None = None,
        *,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        lockstep: bool | None = None,
        **options: Any,
    ) -> None:
        if lockstep not in (None, True, False):
            raise ValueError(f"lockstep must be None (where it can), True or False, got {lockstep!r}")
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or not 1 <= num_envs <= 4096:
            raise ValueError(f"num_envs must be a whole number in 1..4096, got {num_envs!r}")
        if max_episode_steps is not None and (
            isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, int) or max_episode_steps < 1
        ):
            raise ValueError(f"max_episode_steps must be a whole number >= 1 or None, got {max_episode_steps!r}")
        try:
            self.autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(
                f"autoreset_mode must be one of {[m.value for m in AutoresetMode]}, got {autoreset_mode!r}"
            ) from None
        self.envs = [SingleRobotEnv(scenario, render_mode, **options) for _ in range(int(num_envs))]
        self.num_envs = int(num_envs)
        self.max_episode_steps = max_episode_steps
        first = self.envs[0]
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {**first.metadata, "autoreset_mode": self.autoreset_mode}
        self.render_mode = render_mode
        self._elapsed = np.zeros(self.num_envs, np.int64)
        self._ended = np.zeros(self.num_envs, bool)  # the last step ended the sub-env's episode (NEXT_STEP)
        self._penalty = first.parallel.reward_fn.weights["truncation"]
        # kinematic, planar sub-envs are stepped together (one compiled call per step for all); others one by one
        why = "lockstep=False" if lockstep is False else lockstep_unsupported([env.parallel.sim for env in self.envs])
        if lockstep and why is not None:
            self.close()
            raise ValueError(f"lockstep=True, but these sub-envs cannot be stepped together: {why}")
        #: Why the sub-envs are stepped one by one (None: they are stepped together).
        self.lockstep_off: str | None = why
        self._lockstep_ok = why is None
        self._lockstep: LockstepArenas | None = None
        self._encoder = first.parallel.encoder
        self._pars = [env.parallel for env in self.envs]
        self._every = np.arange(self.num_envs, dtype=np.int64)

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Reset every sub-env: ``seed`` an int (sub-env k gets ``seed + k``), a list of one per sub-env, or None."""
        if seed is None or isinstance(seed, (int, np.integer)):
            seeds: list[int | None] = [None if seed is None else int(seed) + k for k in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"reset needs {self.num_envs} seeds (one per sub-env), got {len(seeds)}")
        obs, infos = [], []
        for env, s in zip(self.envs, seeds):
            o, info = env.reset(seed=s, options=options)
            obs.append(o)
            infos.append(info)
        self._elapsed[:] = 0
        self._ended[:] = False
        if self._lockstep is None and self._lockstep_ok:
            self._lockstep = LockstepArenas([env.parallel.sim for env in self.envs])
        return self._batch_obs(obs), _batch_infos(infos, self.num_envs)

    def step(self, actions):
        """One decision in every sub-env (NEXT_STEP: a sub-env whose episode ended is reset instead)."""
        n = self.num_envs
        acts = _unbatch_actions(actions, n, self.single_action_space)
        obs: list[Any] = [None] * n
        infos: list[dict[str, Any]] = [{}] * n
        rewards, terms, truncs = [0.0] * n, [False] * n, [False] * n
        same_step = self.autoreset_mode == AutoresetMode.SAME_STEP
        ended, elapsed = self._ended.tolist(), self._elapsed.tolist()
        stepping = []
        for k in range(n):
            if ended[k] and self.autoreset_mode == AutoresetMode.NEXT_STEP:
                obs[k], infos[k] = self.envs[k].reset()
                elapsed[k] = 0
            else:
                stepping.append(k)
        limit = self.max_episode_steps
        if self._lockstep is not None:
            results = self._step_together(stepping, acts, elapsed)
            if isinstance(results, tuple):  # every sub-env was stepped and goes on: batched at once
                self._elapsed += 1
                self._ended[:] = False
                rewards_a, batched = results
                return self._observe_together(), rewards_a, np.zeros(n, bool), np.zeros(n, bool), batched
        else:
            results = [(k, *self.envs[k].step(acts[k])) for k in stepping]
        for k, o, r, term, trunc, info in results:
            elapsed[k] += 1
            if limit is not None and elapsed[k] >= limit and not trunc:
                r, info = self._time_limit(term, r, info)
                trunc = True
            if same_step and (term or trunc):
                if o is None:  # stepped together: the observation is encoded with the others' below, or here
                    o = self.envs[k].parallel._observe(0)
                o_new, info_new = self.envs[k].reset()
                elapsed[k] = 0
                info_new = {**info_new, "final_obs": o, "final_info": info}
                o, info = o_new, info_new
            obs[k], infos[k], rewards[k], terms[k], truncs[k] = o, info, r, term, trunc
        self._elapsed[:] = elapsed
        term_a, trunc_a = np.array(terms, bool), np.array(truncs, bool)
        self._ended = term_a | trunc_a
        if self._lockstep is not None:  # every sub-env's observation now is its simulation's: encoded at once
            batch = self._encoder.encode_many([env.parallel.sim.observations[0] for env in self.envs])
        else:
            batch = self._batch_obs(obs)
        return batch, np.array(rewards, np.float64), term_a, trunc_a, _batch_infos(infos, n)

    def _step_together(self, stepping: list[int], acts: list[Any], elapsed: list[int]) -> Any:
        """:meth:`SingleRobotEnv.step <.gym_wrapper.SingleRobotEnv.step>` of the sub-envs ``stepping``, their
        simulations stepped together (:class:`~immunav.framework.runner.lockstep.LockstepArenas`); the same
        results, sub-env by sub-env, or, when every sub-env was stepped and goes on (:meth:`_going_on`), the
        step's rewards and batched infos at once."""
        every = self._pars
        pars = [every[k] for k in stepping]
        for par in pars:
            if not par.agents:
                raise RuntimeError("step() called with no agents left: call reset()")
        if not pars:
            return []
        p0 = pars[0]
        n, dt = self.num_envs, p0._dt
        moving = [k for k, par in zip(stepping, pars) if par.sim.world._active]
        beh, wheels = self._commands(moving, acts)
        active_s = [0.0] * n
        lock = self._lockstep
        assert lock is not None
        if moving:
            lock.step(moving, beh, wheels)
            for k in moving:
                active_s[k] = dt
                par = every[k]
                if beh is not None:
                    b = beh[k]
                    par._episode.applied = [b is not None and par.sim._brains[0].runner.current == b]
                else:
                    par._episode.applied = [wheels is not None and wheels[k] is not None]
        live = moving
        for _ in range(1, p0.action_repeat):
            live = [k for k in live if every[k].sim.world._active and not every[k]._truncate_now()]
            if not live:
                break
            lock.step(live, beh, wheels)
            for k in live:
                active_s[k] += dt
        truncates = []
        for par in pars:
            par._cycles += 1
            truncates.append(par._truncate_now())
        limit = self.max_episode_steps
        if (
            len(moving) == n
            and not any(truncates)
            and lock.active.all()
            and (limit is None or max(elapsed) + 1 < limit)
        ):
            going_on = self._going_on(active_s)
            if going_on is not None:
                return going_on
        out = []
        for k, par, truncate in zip(stepping, pars, truncates):
            over = truncate or not par.sim.world._active
            r, term, trunc, info = par._outcome(0, active_s[k] > 0.0, [active_s[k]], truncate, over)
            if term or trunc:
                par.agents = []
                par._live = set()
            out.append((k, None, r, term, trunc, info))
        return out

    def _commands(self, moving: list[int], acts: list[Any]) -> tuple[list[int | None] | None, list[Any] | None]:
        """The sub-envs' actions as :meth:`~.pz_env.ImmunavParallelEnv._advance` checks them: behaviours (or
        None) or wheel speeds (or None), one per sub-env, given for the sub-envs ``moving``."""
        p0, n = self._pars[0], self.num_envs
        agent = p0.possible_agents[0]
        if p0._behaviours:
            beh: list[int | None] = [None] * n
            for k in moving:
                a = acts[k]
                if a is not None:
                    beh[k] = a if type(a) is int and 0 <= a < N_BEHAVIOURS else behaviour_action(agent, a)
            return beh, None
        vmax = p0.sim.config.world.robot.max_wheel_speed
        scale = vmax if p0.options.normalize_actions else 1.0
        wheels: list[Any] = [None] * n
        for k in moving:
            if acts[k] is not None:
                wheels[k] = wheel_action(agent, acts[k], vmax / scale) * scale
        return None, wheels

    def _going_on(self, active_s: list[float]) -> tuple[np.ndarray, dict[str, Any]] | None:
        """The rewards and infos of a step in which every sub-env was stepped and none ended, from the lockstep's
        arrays: the values :meth:`~.pz_env.ImmunavParallelEnv._outcome` gives each, in the layout
        :func:`_batch_infos` makes of them. None where the reward needs more (progress)."""
        lock, pars, n = self._lockstep, self._pars, self.num_envs
        assert lock is not None
        counts = lock.collisions.copy()
        seen = np.array([par._episode.collisions[0] for par in pars], np.int64)
        parts = pars[0].reward_fn.parts_going_on(np.array(active_s), counts - seen)
        if parts is None:
            return None
        names, running, applied = [], [], []
        flags = lock.flags
        keys, w = flags.tobytes(), flags.shape[1]  # bool flags: arena k's are bytes k*w .. k*w + w
        for k, (par, count) in enumerate(zip(pars, counts.tolist())):
            par._episode.collisions[0] = count  # what _outcome_values keeps
            names.append(antigen_names_of_bytes(keys[k * w : k * w + w]))
            b = par.sim._brains[0].runner.current
            running.append(-1 if b is None else int(b))
            applied.append(par._episode.applied[0])
        rewards = np.zeros(n)
        for v in parts.values():  # in PARTS order, as float(sum(parts.values()))
            rewards = rewards + v
        every = np.ones(n, bool)
        cols: dict[str, Any] = {
            "collisions": counts,
            "antigens": np.fromiter(names, dtype=object, count=n),
            "behaviour": np.array(running, dtype=int),
            "passed": np.zeros(n, bool),
            "active": np.ones(n, bool),
            "action_applied": np.array(applied, dtype=bool) if all(type(a) is bool for a in applied) else None,
            "time": lock.times.copy(),
        }
        if cols["action_applied"] is None:
            return None
        infos: dict[str, Any] = {}
        for key in INFO_KEYS:
            infos[key], infos[f"_{key}"] = cols[key], every.copy()
        infos["reward_parts"] = {}
        for key, v in parts.items():
            infos["reward_parts"][key], infos["reward_parts"][f"_{key}"] = v, every.copy()
        infos["_reward_parts"] = every.copy()
        return rewards, infos

    def _observe_together(self) -> Any:
        """Every sub-env's observation after a step in which all were stepped together and all go on: flat ones
        straight from the lockstep's arrays (one compiled call), as each sub-env's encoder makes them."""
        enc, lock = self._encoder, self._lockstep
        assert lock is not None
        observations = [par.sim.observations[0] for par in self._pars]
        if enc.obs_type != "flat":
            return enc.encode_many(observations)
        every = self._every
        batch = enc.encode_rows(every, every, lock.block, lock.flags, lock.door_state, lock.door, lock.odoms,
                                lock.in_contact)  # fmt: skip
        return {"observation": batch, "action_mask": allowed_many(observations)} if enc.action_mask else batch

    def _time_limit(self, term: bool, reward: float, info: dict[str, Any]) -> tuple[float, dict[str, Any]]:
        """The episode is cut by ``max_episode_steps``: the truncation part, as :class:`TruncationPenalty`."""
        parts = info.get("reward_parts")
        if not term and parts is not None and not parts.get("truncation") and self._penalty:
            info = {**info, "reward_parts": {**parts, "truncation": self._penalty}}
            reward = float(reward) + self._penalty
        return reward, info

    def episode_of(self, k: int) -> dict[str, Any]:
        """Sub-env ``k``'s current episode as plain data: its ``seed`` and the ``stream`` state that draws the
        seeds of the episodes after it; with the actions taken since, :meth:`replay` rebuilds the sub-env."""
        env = self.envs[k].parallel
        return {"seed": env.episode_seed, "stream": env.seed_stream_state()}

    def replay(self, k: int, seed: int, stream: dict[str, Any], actions: list[Any]) -> Any:
        """Rebuild sub-env ``k`` in the middle of an episode: reset it with ``seed``, put back the seed ``stream``
        (:meth:`episode_of`) and take ``actions`` again (the simulation is deterministic given its seed); returns
        its observation. The actions must not end the episode."""
        env = self.envs[k]
        obs, _ = env.reset(seed=int(seed))
        env.parallel.set_seed_stream_state(stream)
        for i, act in enumerate(actions):
            obs, _, term, trunc, _ = env.step(act)
            if term or trunc:
                raise ValueError(
                    f"replay of sub-env {k}: the episode (seed {seed}) ends at action {i + 1} of {len(actions)}"
                )
        self._elapsed[k] = len(actions)
        self._ended[k] = False
        return obs

    def action_masks(self) -> np.ndarray:
        """Every sub-env's :meth:`~.gym_wrapper.SingleRobotEnv.action_masks`, (num_envs, 12) booleans."""
        return np.stack([env.action_masks() for env in self.envs])

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """Call ``name`` on every sub-env (or read it, if it is not callable), as Gymnasium's vector envs do."""
        out = []
        for env in self.envs:
            attr = env.get_wrapper_attr(name)
            out.append(attr(*args, **kwargs) if callable(attr) else attr)
        return tuple(out)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        return self.call(name)

    def set_attr(self, name: str, values: Any) -> None:
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"set_attr needs {self.num_envs} values (one per sub-env), got {len(values)}")
        for env, v in zip(self.envs, values):
            env.set_wrapper_attr(name, v)

    def render(self) -> tuple[Any, ...] | None:
        return self.call("render") if self.render_mode is not None else None

    def close_extras(self, **kwargs: Any) -> None:
        for env in self.envs:
            env.close()

    # ------------------------------------------------------------------ batching
    def _batch_obs(self, obs: list[Any]) -> Any:
        return stack_observations(obs)


def _unbatch_actions(actions: Any, n: int, space: gymnasium.spaces.Space) -> list[Any]:
    arr = np.asarray(actions)
    if isinstance(space, gymnasium.spaces.Discrete):
        if arr.shape != (n,):
            raise ValueError(f"actions must be {n} behaviours (one per sub-env), got shape {arr.shape}")
        return arr.tolist() if arr.dtype.kind in "iu" else list(arr)  # non-integers refused by each sub-env
    if arr.shape != (n, *space.shape):  # type: ignore[misc]
        raise ValueError(f"actions must have shape {(n, *space.shape)}, got {arr.shape}")  # type: ignore[misc]
    return list(arr)


def _batch_infos(infos: list[dict[str, Any]], n: int) -> dict[str, Any]:
    """Gymnasium's vector info layout (``VectorEnv._add_info``): per key an array over sub-envs, typed by the
    first sub-env that has it, and a ``_key`` mask; dicts batched recursively; ``final_obs`` an object array."""
    keys0 = infos[0].keys()
    if all(info.keys() == keys0 for info in infos):
        fast = _batch_same_keys(infos, n)
        if fast is not None:
            return fast
    out: dict[str, Any] = {}
    keys: dict[str, None] = {}
    for info in infos:
        keys.update(dict.fromkeys(info))
    for key in keys:
        have = [k for k in range(n) if key in infos[k]]
        values = [infos[k][key] for k in have]
        first = values[0]
        if key == "final_obs":
            array: Any = np.full(n, None, dtype=object)
            for k, v in zip(have, values):
                array[k] = v
        elif isinstance(first, dict):
            sub = [infos[k].get(key, {}) for k in range(n)]
            array = _batch_infos(sub, n)
        else:
            if type(first) in (int, float, bool) or isinstance(first, np.number):
                array = np.zeros(n, dtype=type(first))
            elif isinstance(first, np.ndarray):
                array = np.zeros((n, *first.shape), dtype=first.dtype)
            else:
                array = np.full(n, None, dtype=object)
            for k, v in zip(have, values):
                array[k] = v
        mask = np.zeros(n, bool)
        mask[have] = True
        out[key], out[f"_{key}"] = array, mask
    return out


def _batch_same_keys(infos: list[dict[str, Any]], n: int) -> dict[str, Any] | None:
    """:func:`_batch_infos` when every sub-env has the same keys (every step but those that end an episode):
    the same arrays, built from each key's values at once; None where a key's values differ in type or shape,
    which the general path handles."""
    out: dict[str, Any] = {}
    every = np.ones(n, bool)  # each key's mask is a copy of it (np.ones itself costs three copies)
    for key in infos[0]:
        values = [info[key] for info in infos]
        first = values[0]
        kind = type(first)
        if key == "final_obs":
            return None
        if kind is dict:
            array: Any = _batch_infos(values, n)
        elif kind in (int, float, bool) or isinstance(first, np.number):
            if len(set(map(type, values))) != 1:
                return None
            array = np.array(values, dtype=kind)
        elif kind is np.ndarray:
            if not all(type(v) is np.ndarray and v.shape == first.shape and v.dtype == first.dtype for v in values):
                return None
            array = np.stack(values)
        else:
            array = np.fromiter(values, dtype=object, count=n)  # each value one object (a list stays a list)
        out[key], out[f"_{key}"] = array, every.copy()
    return out


def make_vector_env(num_envs: int = 1, **kwargs: Any) -> ImmunavVectorEnv:
    """The ids' ``vector_entry_point``: :class:`ImmunavVectorEnv` with ``make_vec``'s keyword arguments."""
    return ImmunavVectorEnv(num_envs, **kwargs)
