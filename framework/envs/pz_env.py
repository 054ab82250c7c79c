"""Several robots in one arena through PettingZoo's API: a ``ParallelEnv``, and the AEC form by conversion.

    from immunav.framework.envs import pz_env
    env = pz_env.parallel_env("one-door-v0", n_robots=4)   # or pettingzoo.make("parallel", "immunav/OneDoor-v0")
    obs, infos = env.reset(seed=0)
    while env.agents:
        actions = {a: env.action_space(a).sample(obs[a]["action_mask"]) for a in env.agents}
        obs, rewards, terms, truncs, infos = env.step(actions)

The env runs the same :class:`~.simulation.Simulation` as ``immunav run``. PettingZoo's conventional factories:
``parallel_env(...)`` (:class:`ImmunavParallelEnv`), ``raw_env(...)`` (the bare AEC form) and ``env(...)``
(``raw_env`` inside PettingZoo's ``AssertOutOfBoundsWrapper``, or ``ClipOutOfBoundsWrapper`` for wheel actions,
and ``OrderEnforcingWrapper``). All three pickle by their constructor arguments (``EzPickle``), so a worker
process rebuilds them.

**Agents** ``robot_0 … robot_{n-1}``. The time limit (the scenario's, or ``max_cycles`` decisions) *truncates*.
A robot that passes the door leaves the arena; what it becomes in the API is ``finished``:

- ``"remove"`` (default, PettingZoo's convention): it is *terminated* at once and leaves ``agents``.
- ``"keep"``: it stays in ``agents`` as an inactive placeholder (zero observation, reward 0, its action
  ignored, ``infos["active"]`` False) until the whole episode ends; then every agent is terminated (passed)
  or truncated (did not) at the same step. The number of agents never changes within an episode, which is what
  SuperSuit's ``pettingzoo_env_to_vec_env_v1`` (and so Stable-Baselines3) needs.

**Actions.** ``action_type="behaviour"`` (default): ``Discrete(12)``, the paper's behaviours
(:class:`~.behaviours.Behaviour`) under the same pre-emption rule as any arbiter, so every arbiter is also a
policy (:class:`~.policies.ArbiterPolicy`); an action must be an integer (a Python or NumPy int, or a
one-element integer array): ``3.7``, ``"3"`` or ``True`` is a ``ValueError``, not behaviour 3 or 1.
``action_type="wheels"``: ``Box(-8, 8, (2,))``, the left and right wheel speeds in rad/s (with
``normalize_actions=True``: ``Box(-1, 1, (2,))``, times the top speed); values beyond the bounds (±inf
included) are clipped, NaN is a ``ValueError`` (it would otherwise pass the clip and corrupt the state).

**Observations** (:mod:`.spaces`): ``obs_type="flat"`` (default) or ``"dict"``; with ``action_mask=True`` (the
default for behaviour actions) each is ``{"observation": ..., "action_mask": ...}``, the mask allowing only the
running behaviour while it cannot be pre-empted; ``normalize_obs=True`` scales every range to [0, 1].

**Rewards** (:mod:`.rewards`): ``reward="fitness"`` (default, the paper's eq. 1: a robot's return is
−(L_t + L_c)/1000 = −1/(1000·L_f), which ranks runs as L_f does), ``"progress"`` (dense; uses the true distance
to the door, privileged information) or ``"success"`` (MiniGrid-style, in [0, 1]); ``reward_weights`` replaces
any weight; ``infos[agent]["reward_parts"]`` holds the weighted parts of the step, which sum to the reward.

**Episodes** (:mod:`.options`): ``decision_hz`` or ``action_repeat`` (control periods per decision),
``max_cycles`` (decisions) and ``max_episode_s`` (simulated seconds) truncate with the reward's truncation part,
as the scenario's limit does; ``start`` (:mod:`.starts`) draws the starts for a curriculum.

**infos** per agent: ``collisions`` (so far), ``antigens`` (names present), ``behaviour`` (running, or -1),
``passed``, ``active`` (still in the arena), ``action_applied`` (whether the action of the last step ran: False
when none was given, when the running behaviour could not be pre-empted, or for a placeholder; None after
``reset``), ``time``.

**reset** ``options``: ``{"start_poses": poses}`` places the robots at ``poses`` (one ``(x, y, yaw)`` per
robot, in ``possible_agents`` order, or a dict by agent) instead of the seeded starts; ``{"start": ...}`` draws
them by a start option for this episode; the seed still fixes the arena and the noise (any other option is
ignored with a warning). ``metadata["render_fps"]`` is the decision rate. :meth:`ImmunavParallelEnv.action_mask_of`
is an agent's current action mask, whether or not the observations carry it.
"""

from __future__ import annotations

import math
import os
import sys
import weakref
from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle
from pettingzoo import ParallelEnv
from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec_wrapper

from ..nav.behaviours import N_BEHAVIOURS
from ..plugins.arbiter import Observation
from ..plugins.registry import scenarios as _scenarios
from ..plugins.scenario import Scenario, ScenarioError
from ..runner.simulation import SimConfig, Simulation
from ..sim.render import check_render_size, top_down
from .actions import behaviour_action, wheel_action
from .infos import INFO_KEYS, Episode, antigen_names_of
from .options import FINISHED, action_repeat_for, env_options, sim_config, sim_keywords, with_settings
from .rewards import RewardFunction
from .spaces import FLAT_LAYOUT, ObservationEncoder, allowed_behaviours
from .starts import check_start, checked_poses, door_distance, draw_starts

__all__ = [
    "ImmunavParallelEnv",
    "parallel_env",
    "env",
    "raw_env",
    "render_modes",
    "FLAT_LAYOUT",
    "FINISHED",
    "RESET_OPTIONS",
    "INFO_KEYS",
]

REWARD_SCALE_S = 1000.0  # the fitness reward: seconds of the paper's L_t + L_c divided by this
RESET_OPTIONS = ("start_poses", "start")


class ImmunavParallelEnv(ParallelEnv, EzPickle):
    """N robots in one scenario; see the module docstring for spaces, rewards, infos and ``finished``."""

    metadata: dict[str, Any] = {  # noqa: RUF012 - ParallelEnv declares it so; each instance sets its own copy
        "name": "immunav_v0",
        "render_modes": ["rgb_array", "human"],
        "is_parallelizable": True,
        "render_fps": 10,  # per instance: the decision rate
    }

    def __init__(
        self,
        scenario: str | Scenario = "one-door-v0",
        n_robots: int = 4,
        render_mode: str | None = None,
        *,
        scenario_options: dict[str, Any] | None = None,
        config: SimConfig | None = None,
        motion: str | None = None,
        render_size: tuple[int, int] = (320, 240),
        **options: Any,
    ) -> None:
        EzPickle.__init__(
            self,
            scenario,
            n_robots,
            render_mode,
            scenario_options=scenario_options,
            config=config,
            motion=motion,
            render_size=render_size,
            **options,
        )
        if render_mode not in (None, "rgb_array", "human"):
            raise ValueError(f"render_mode must be None, 'rgb_array' or 'human', got {render_mode!r}")
        if isinstance(n_robots, bool) or not isinstance(n_robots, (int, np.integer)) or n_robots < 1:
            raise ValueError(f"n_robots must be a whole number >= 1, got {n_robots!r}")
        settings = {k: options.pop(k) for k in list(options) if k in sim_keywords()}
        self.options = env_options(options)
        self.scenario = _make_scenario(scenario, scenario_options, int(n_robots))
        cfg = with_settings(sim_config(config, motion, gui=render_mode == "human"), settings)
        self.action_repeat = action_repeat_for(self.options, cfg.world.control_hz)
        hz = cfg.world.control_hz / self.action_repeat
        self.metadata = {
            **type(self).metadata,
            "render_modes": render_modes(),
            "render_fps": int(hz) if float(hz).is_integer() else hz,
        }
        self.render_mode = render_mode
        self.render_size = check_render_size(render_size)
        o = self.options
        self.action_type, self.obs_type, self.max_cycles = o.action_type, o.obs_type, o.max_cycles
        self.action_mask, self.finished = bool(o.action_mask), o.finished
        self.reward_fn = RewardFunction(o.reward, o.weights)
        self.sim = Simulation(self.scenario, int(n_robots), cfg)
        # an env dropped without close() releases its PyBullet client too (the finaliser holds the simulation, not
        # the env, so the env can still be collected; close() runs it at once, and only once)
        self._release = weakref.finalize(self, Simulation.close, self.sim)
        self.possible_agents = [f"robot_{i}" for i in range(int(n_robots))]
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self._build_spaces()
        self._cache_constants()
        self._seed_rng = np.random.default_rng()
        self.episode_seed: int | None = None  # the seed of the current episode (drawn from the stream, or given)
        self._cycles = 0
        self._episode: Episode = Episode(int(n_robots))

    def _build_spaces(self) -> None:
        o, cfg = self.options, self.sim.config
        self.encoder = ObservationEncoder.for_layout(
            self.sim.world.layout, obs_type=o.obs_type, action_mask=self.action_mask, normalize=o.normalize_obs
        )
        # flat observations are made by the simulation, in the compiled call of its pipeline (_observe reads them)
        self.sim.encode_flat_with(self.encoder.flat_divisors() if o.obs_type == "flat" else None)
        vmax = 1.0 if o.normalize_actions else cfg.world.robot.max_wheel_speed
        act_space = (
            spaces.Discrete(N_BEHAVIOURS) if o.action_type == "behaviour" else spaces.Box(-vmax, vmax, (2,), np.float32)
        )
        self._obs_spaces = dict.fromkeys(self.possible_agents, self.encoder.space)
        self._act_spaces = dict.fromkeys(self.possible_agents, act_space)
        self.state_space = spaces.Box(-np.inf, np.inf, (len(self.possible_agents) * 4,), np.float64)

    def _cache_constants(self) -> None:
        """What every step reads and never changes: the decision period, the limits, the action kind."""
        sim, o = self.sim, self.options
        self._dt = sim.config.world.control_dt
        self._behaviours = self.action_type == "behaviour"
        self._agent0 = self.possible_agents[0]
        self._needs_distance = self.reward_fn.needs_distance
        self._one_period = sim.n_robots == 1 and self.action_repeat == 1  # SingleRobotEnv.step's _step_one
        self._team_quick = self._behaviours and self.action_repeat == 1  # step takes _step_team
        self._remove = self.finished == "remove"
        self._live: set[str] = set()
        # the simulation's own limit and max_episode_s, as Simulation.truncated and the option compare them
        self._limit_t = min(sim.time_limit, o.max_episode_s if o.max_episode_s is not None else math.inf) - 1e-9
        limits = [sim.time_limit, o.max_episode_s, self.max_cycles and self.max_cycles * self._dt * self.action_repeat]
        self._time_limit_s = min(x for x in limits if x)

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> spaces.Space:
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self._act_spaces[agent]

    def action_mask_of(self, agent: str) -> np.ndarray:
        """The behaviours ``agent`` may choose now (int8, 1 = allowed; all ones for a robot that has finished):
        the same mask as in its observation, whether or not observations carry it."""
        return allowed_behaviours(self.sim.observations[self._index[agent]])

    @property
    def time_limit_s(self) -> float:
        """The episode's limit in simulated seconds: the scenario's (or the config's), ``max_episode_s`` and
        ``max_cycles`` decisions, whichever is least."""
        return self._time_limit_s

    # ------------------------------------------------------------------ lifecycle
    def seed_stream_state(self) -> dict[str, Any]:
        """The state of the stream that draws the next episode's seed on ``reset()`` without one (plain data:
        NumPy's bit-generator state), for a checkpoint; :meth:`set_seed_stream_state` puts it back."""
        return dict(self._seed_rng.bit_generator.state)

    def set_seed_stream_state(self, state: dict[str, Any]) -> None:
        """Go on drawing episode seeds from ``state`` (from :meth:`seed_stream_state`); a malformed one is an
        error naming it."""
        rng = np.random.default_rng()
        try:
            rng.bit_generator.state = state
        except (TypeError, ValueError, KeyError, OverflowError) as exc:
            raise ValueError(f"not a seed-stream state of this env ({type(exc).__name__}: {exc})") from None
        self._seed_rng = rng

    def reset(self, seed: int | None = None, options: dict | None = None):
        poses, start = self._reset_options(options)
        if seed is not None:
            self._seed_rng = np.random.default_rng(seed)
            episode_seed = int(seed)
        else:
            episode_seed = int(self._seed_rng.integers(2**31))
        self.episode_seed = episode_seed
        self.sim.reset(episode_seed)
        if poses is not None:
            self.sim.place(self._checked_poses(poses))
        elif start is not None:
            self.sim.place(self._drawn_starts(start, episode_seed))
        self.agents = list(self.possible_agents)
        self._live = set(self.agents)
        self._cycles = 0
        self._episode = Episode(self.sim.n_robots)
        if self.reward_fn.needs_distance:
            self._episode.distance = [self._door_distance(i) for i in range(self.sim.n_robots)]
        obs = {a: self._observe(self._index[a]) for a in self.agents}
        infos = {a: self._info(self._index[a]) for a in self.agents}
        return obs, infos

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("step() called with no agents left: call reset()")
        index = self._index
        for a in actions:
            if a not in self._live:
                unknown = sorted(set(actions) - set(self.agents))
                raise ValueError(f"actions for agents that are not active: {unknown}; active: {self.agents}")
        if self._team_quick and len(self.agents) == len(self.sim.world._active):  # every agent in the arena
            out = self._step_team(actions)
        else:
            moving = self.sim.active()  # placeholders (finished="keep") are not
            chosen = {index[a]: act for a, act in actions.items() if act is not None and index[a] in moving}
            out = self._results(moving, *self._step_core(chosen, moving))
        if self.render_mode == "human":
            self.render()
        return out

    def _results(self, moving: list[int], truncate: bool, over: bool, active_s: list[float]) -> tuple:
        """Every agent's ``(obs, rewards, terms, truncs, infos)`` after a decision; agents that ended leave."""
        index, agents = self._index, self.agents
        rewards, terms, truncs, infos = {}, {}, {}, {}
        for a in agents:
            i = index[a]
            rewards[a], terms[a], truncs[a], infos[a] = self._outcome(i, i in moving, active_s, truncate, over)
        obs = dict(zip(agents, self._observe_many([index[a] for a in agents])))
        self.agents = [a for a in agents if not (terms[a] or truncs[a])]
        self._live = set(self.agents)
        return obs, rewards, terms, truncs, infos

    def _step_team(self, actions: dict[str, Any]) -> tuple:
        """:meth:`step` when every agent's robot is in the arena, behaviours are chosen and a decision is one
        control period (``_team_quick``): the same step and results without filtering the actions, and, when every
        agent goes on (none passed, no truncation), every agent's results in one pass, with the memoised parts of a
        decision in which nothing happened (:meth:`~.rewards.RewardFunction.quiet`) and the flat observations the
        simulation made (:meth:`~.simulation.Simulation.encode_flat_with`) handed out row by row."""
        sim, index, agents = self.sim, self._index, self.agents
        beh = {  # an int in range at once, as behaviour_action takes it; anything else checked by it
            index[a]: act if type(act) is int and 0 <= act < N_BEHAVIOURS else behaviour_action(a, act)
            for a, act in actions.items()
            if act is not None
        }
        moving = sim.active()
        sim.step(behaviours=beh)
        brains, dt, n, world = sim._brains, self._dt, sim.n_robots, sim.world
        running = [b.runner.current for b in brains]
        applied = self._episode.applied = [i in beh and running[i] == beh[i] for i in range(n)]
        active_s = [0.0] * n
        for i in moving:
            active_s[i] = dt
        self._cycles += 1
        truncate = self._truncate_now()
        over = truncate or not world._active
        if over or len(world._active) != len(agents):  # someone passed, or the episode ends
            return self._results(moving, truncate, over, active_s)
        made, seen_obs = sim.encoded_now(), sim.observations
        rows = made[0] if made is not None and made[1] == moving else None
        listed = self._observe_many(moving) if rows is None else None
        robots, seen = world.robots, self._episode.collisions
        quiet, far, mask = self.reward_fn.quiet, not self._needs_distance, self.action_mask
        obs, rewards, infos, t = {}, {}, {}, world.time
        for k, a in enumerate(agents):  # agents and moving: the same robots, in the same order
            i = index[a]
            st = robots[i]
            if far and len(st.collisions) == seen[i]:  # _outcome_values' quiet case, without its two calls
                parts, rewards[a] = quiet(dt)  # (~2 µs a step of 4 robots in the loop: pz4_ratio 0.80 -> 0.81)
                info = infos[a] = _info_of(st, seen_obs[i], running[i], applied[i], t)  # _info's, read once
                info["reward_parts"] = parts
            else:
                rewards[a], _, _, infos[a] = self._outcome(i, True, active_s, False, False)
            if rows is None:
                obs[a] = listed[k]  # type: ignore[index]
            else:
                obs[a] = {"observation": rows[k], "action_mask": allowed_behaviours(seen_obs[i])} if mask else rows[k]
        self.agents = list(agents)  # a new list at every step, as _results makes
        return obs, rewards, dict.fromkeys(agents, False), dict.fromkeys(agents, False), infos

    def _step_core(self, chosen: dict[int, Any], moving: list[int]) -> tuple[bool, bool, list[float]]:
        """One decision for the robots ``moving`` (the active ones); ``(truncate, over, active_s)``."""
        active_s = self._advance(chosen, moving)
        self._cycles += 1
        truncate = self._truncate_now()
        return truncate, truncate or not self.sim.active(), active_s

    def _step_one(self, action: Any) -> tuple:
        """One robot, one control period per decision (:meth:`~.gym_wrapper.SingleRobotEnv.step`'s common case):
        what :meth:`_step_core` and :meth:`_result` do for robot 0, without their dicts and lists."""
        sim = self.sim
        moving = bool(sim.world._active)
        if moving:
            if action is None:
                sim.step()
                applied = False
            elif self._behaviours:
                b = behaviour_action(self._agent0, action)
                sim.step(behaviours={0: b})
                applied = sim._brains[0].runner.current == b
            else:
                vmax = sim.config.world.robot.max_wheel_speed
                scale = vmax if self.options.normalize_actions else 1.0
                sim.step(wheels={0: wheel_action(self._agent0, action, vmax / scale) * scale})
                applied = True
            self._episode.applied = [applied]
        self._cycles += 1
        truncate = self._truncate_now()
        reward, term, trunc, parts = self._outcome_values(
            0, moving, self._dt if moving else 0.0, truncate, truncate or not sim.world._active
        )
        info = self._info(0)
        info["reward_parts"] = parts
        if term or trunc:
            self.agents = []
            self._live = set()
        return self._observe(0), reward, term, trunc, info

    def _result(self, i: int, moved: bool, active_s: list[float], truncate: bool, over: bool) -> tuple:
        """Robot i's ``(observation, reward, terminated, truncated, info)`` after a decision."""
        return (self._observe(i), *self._outcome(i, moved, active_s, truncate, over))

    def _outcome(self, i: int, moved: bool, active_s: list[float], truncate: bool, over: bool) -> tuple:
        """:meth:`_result` without the observation: ``(reward, terminated, truncated, info)``."""
        reward, term, trunc, parts = self._outcome_values(i, moved, active_s[i], truncate, over)
        info = self._info(i)
        info["reward_parts"] = parts
        return reward, term, trunc, info

    def _outcome_values(self, i: int, moved: bool, active_s: float, truncate: bool, over: bool) -> tuple:
        """Robot i's ``(reward, terminated, truncated, reward parts)`` after a decision (``active_s``: its seconds
        in the arena during it). The parts measure the decision: its time, its new collisions, a truncation
        before passing, the true distance to the door gained (progress reward only), a pass."""
        st = self.sim.world.robots[i]
        passed = st.passed_time is not None
        if moved:
            ep = self._episode
            count = len(st.collisions)
            new = count - ep.collisions[i]
            ep.collisions[i] = count
            if not (new or passed or truncate or self._needs_distance):  # the common case: nothing happened
                parts, reward = self.reward_fn.quiet(active_s)
                return reward, False, False, parts
            progress = 0.0
            if self._needs_distance:
                d = 0.0 if passed else self._door_distance(i)
                progress, ep.distance[i] = ep.distance[i] - d, d
            parts = self.reward_fn.parts(
                time_s=active_s,
                collisions=new,
                truncated=truncate and not passed,
                progress_m=progress,
                passed=passed,
                pass_time_s=st.passed_time,
                time_limit_s=self._time_limit_s,
            )
        else:
            parts = {}
        term = passed and (over or self._remove)
        reward = float(sum(parts.values()))  # parts are in PARTS order: RewardFunction.total, faster
        return reward, term, truncate and not passed, parts

    def _advance(self, chosen: dict[int, Any], moving: list[int]) -> list[float]:
        """Run one decision: ``action_repeat`` control periods with the chosen actions (fewer if the episode
        ends first); returns each robot's simulated seconds in the arena during it."""
        sim = self.sim
        n, dt = sim.n_robots, self._dt
        active_s = [0.0] * n
        if self._behaviours:
            beh = {i: behaviour_action(self.possible_agents[i], act) for i, act in chosen.items()}
            cmd: dict[str, Any] = {"behaviours": beh}
        else:
            vmax = sim.config.world.robot.max_wheel_speed
            scale = vmax if self.options.normalize_actions else 1.0
            wheels = {i: wheel_action(self.possible_agents[i], act, vmax / scale) * scale for i, act in chosen.items()}
            cmd = {"wheels": wheels}
        if moving:  # the first period: every chosen robot is among the moving ones
            if self._behaviours:
                sim.step(behaviours=cmd["behaviours"])
            else:
                sim.step(wheels=cmd["wheels"])
            for i in moving:
                active_s[i] += dt
            self._episode.applied = self._applied_now(chosen, cmd)
        for _ in range(1, self.action_repeat):
            live = sim.active()
            if not live or self._truncate_now():
                break
            sim.step(**{key: {i: v for i, v in d.items() if i in live} for key, d in cmd.items()})
            for i in live:
                active_s[i] += dt
        return active_s

    def _applied_now(self, chosen: dict[int, Any], cmd: dict[str, Any]) -> list[bool | None]:
        if self.action_type == "behaviour":
            beh = cmd["behaviours"]
            brains = self.sim._brains
            return [i in beh and brains[i].runner.current == beh[i] for i in range(self.sim.n_robots)]
        return [i in chosen for i in range(self.sim.n_robots)]

    def _truncate_now(self) -> bool:
        t = self.sim.world.time
        return t >= self._limit_t or (self.max_cycles is not None and self._cycles >= self.max_cycles)

    def _door_distance(self, i: int) -> float:
        """Privileged: the true distance from robot i to the nearest door's centre (the progress reward's)."""
        assert self.sim.arena is not None
        x, y, _ = self.sim.world.robots[i].pose
        return door_distance(self.sim.arena, float(x), float(y))

    def close(self) -> None:
        """Release the physics client; safe to call twice."""
        self._release()

    def _reset_options(self, options: dict | None) -> tuple[Any, Any]:
        """``(start_poses, start)`` of reset's options; ``start`` falls back to the constructor's."""
        if options is None:
            return None, self.options.start
        if not isinstance(options, Mapping):
            raise TypeError(f"reset options must be a dict, got {type(options).__name__}")
        unknown = sorted(map(str, set(options) - set(RESET_OPTIONS)))
        if unknown:  # a warning, not an error: PettingZoo's own API test passes options of its own
            gymnasium.logger.warn(f"reset ignores the unknown option(s) {unknown}; valid: {', '.join(RESET_OPTIONS)}")
        if options.get("start_poses") is not None and options.get("start") is not None:
            raise ValueError("give reset start_poses or start, not both")
        start = check_start(options["start"]) if "start" in options else self.options.start
        return options.get("start_poses"), start

    def _checked_poses(self, poses: Any) -> np.ndarray:
        """``start_poses`` as an (N, 3) array (:func:`~.starts.checked_poses`)."""
        assert self.sim.arena is not None
        return checked_poses(poses, self.possible_agents, self.sim.arena, self.sim.config.world.robot.radius)

    def _drawn_starts(self, start: Any, episode_seed: int) -> np.ndarray:
        """Start poses for a ``start`` option (:mod:`.starts`), from a stream of the episode's seed of its own."""
        assert self.sim.arena is not None
        rng = np.random.default_rng(np.random.SeedSequence(episode_seed, spawn_key=(2**20,)))
        radius = self.sim.config.world.robot.radius
        return draw_starts(self.sim.arena, start, rng, self.sim.n_robots, radius, self.scenario.start_clearance)

    # ------------------------------------------------------------------ observations
    def observation_of(self, agent: str) -> Observation | None:
        """The framework's full :class:`Observation` of an agent (what arbiters decide on); None once it passed."""
        return self.sim.observations[self._index[agent]]

    def _observe(self, i: int):
        return self.encoder.observe(self.sim, i)

    def _observe_many(self, idx: list[int]) -> list[Any]:
        return self.encoder.observe_many(self.sim, idx)

    def _info(self, i: int) -> dict[str, Any]:
        """Robot i's info (its keys are :data:`INFO_KEYS`, in order)."""
        sim = self.sim
        running = sim._brains[i].runner.current
        return _info_of(sim.world.robots[i], sim.observations[i], running, self._episode.applied[i], sim.world.time)

    def metrics(self, agent: str):
        """The paper's measures for one robot so far (:class:`~.simulation.RobotMetrics`)."""
        return self.sim.metrics(self._index[agent])

    def state(self) -> np.ndarray:
        """Global state: every robot's true (x, y, yaw) and whether it is still in the arena."""
        return np.array([[*r.pose, float(r.active)] for r in self.sim.world.robots]).ravel()

    # ------------------------------------------------------------------ rendering
    def render(self):
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        if self.render_mode == "human":  # the PyBullet GUI shows the world; debug lines, paced by render_fps
            from ..viz.live import render_human

            return render_human(self)

        return top_down(self.sim.world, *self.render_size)


def render_modes() -> list[str]:
    """The render modes this machine can show: ``rgb_array`` always, ``human`` where there is a display (on
    Linux, ``DISPLAY`` set), so a checker that renders in every listed mode passes headless."""
    headless = sys.platform.startswith("linux") and not os.environ.get("DISPLAY")
    return ["rgb_array"] if headless else ["rgb_array", "human"]


def _make_scenario(scenario: str | Scenario, scenario_options: dict[str, Any] | None, n: int) -> Scenario:
    scen = scenario if isinstance(scenario, Scenario) else _scenarios().create(scenario, scenario_options)
    if n > scen.max_robots:
        raise ScenarioError(f"{type(scen).__name__} holds at most {scen.max_robots} robot(s), asked for {n}")
    return scen


def parallel_env(
    scenario: str | Scenario = "one-door-v0", n_robots: int = 4, render_mode: str | None = None, **options: Any
) -> ImmunavParallelEnv:
    """The multi-robot ``ParallelEnv``; ``options`` are :class:`ImmunavParallelEnv`'s keyword arguments."""
    return ImmunavParallelEnv(scenario, n_robots, render_mode, **options)


class raw_env(parallel_to_aec_wrapper, EzPickle):  # PettingZoo's conventional (lower-case) name
    """The bare AEC form: :class:`ImmunavParallelEnv` turned turn-based by PettingZoo's conversion, no wrappers."""

    def __init__(
        self,
        scenario: str | Scenario = "one-door-v0",
        n_robots: int = 4,
        render_mode: str | None = None,
        **options: Any,
    ) -> None:
        EzPickle.__init__(self, scenario, n_robots, render_mode, **options)
        super().__init__(ImmunavParallelEnv(scenario, n_robots, render_mode, **options))


def env(scenario: str | Scenario = "one-door-v0", n_robots: int = 4, render_mode: str | None = None, **options: Any):
    """The AEC env as PettingZoo wraps its own: :class:`raw_env` in ``AssertOutOfBoundsWrapper`` (behaviour
    actions) or ``ClipOutOfBoundsWrapper`` (wheel speeds), then ``OrderEnforcingWrapper``."""
    aec: Any = raw_env(scenario, n_robots, render_mode, **options)
    if isinstance(aec.action_space(aec.possible_agents[0]), spaces.Discrete):
        aec = wrappers.AssertOutOfBoundsWrapper(aec)
    else:
        aec = wrappers.ClipOutOfBoundsWrapper(aec)
    return wrappers.OrderEnforcingWrapper(aec)


def _info_of(st: Any, o: Observation | None, running: Any, applied: bool | None, t: float) -> dict[str, Any]:
    """An agent's info from its robot's state, observation, running behaviour and whether its action ran."""
    return {
        "collisions": len(st.collisions),
        "antigens": antigen_names_of(o.antigens) if o is not None else [],
        "behaviour": int(running) if running is not None else -1,
        "passed": st.passed_time is not None,
        "active": st.active,
        "action_applied": applied,
        "time": t,
    }
