"""Several robots in one arena through PettingZoo's API (``ParallelEnv``, and the AEC form by conversion).

    from immunav.framework import parallel_env
    env = parallel_env("one-door-v0", n_robots=4)
    obs, infos = env.reset(seed=0)
    while env.agents:
        obs, rewards, terms, truncs, infos = env.step({a: env.action_space(a).sample() for a in env.agents})

The env runs the same :class:`~.simulation.Simulation` as ``immunav run``.

**Agents** ``robot_0 … robot_{n-1}``. A robot that passes the door is *terminated* and leaves ``agents`` (its
body leaves the arena); the time limit (the scenario's, or ``max_cycles`` decisions) *truncates*.

**Actions.** ``action_type="behaviour"`` (default): ``Discrete(12)``, the paper's behaviours
(:class:`~.behaviours.Behaviour`) under the same pre-emption rule as any arbiter, so every arbiter is also a
policy (:class:`~.policies.ArbiterPolicy`); an action must be an integer (a Python or NumPy int, or a
one-element integer array): ``3.7``, ``"3"`` or ``True`` is a ``ValueError``, not behaviour 3 or 1.
``action_type="wheels"``: ``Box(-8, 8, (2,))``, the left and right wheel speeds in rad/s; values beyond ±8
(±inf included) are clipped to ±8, NaN is a ``ValueError`` (it would otherwise pass the clip and corrupt the
state).

**Observations.** ``obs_type="flat"`` (default): a ``Box`` of float32, laid out as

| slice | what | range |
|---|---|---|
| 0 … 180 | laser ranges, rightmost beam first | 0 … 2 m |
| 181 … 188 | sonar ranges, transducer 0 straight ahead, then anticlockwise | 0 … 1.5 m |
| 189 … 197 | the 9 antigen flags by priority (:class:`~.antigens.Antigen`) | 0 / 1 |
| 198 | door recognised | 0 / 1 |
| 199 | bearing of the door's centre / π (left > 0), 0 if none | −1 … 1 |
| 200 | distance to the door's centre, 0 if none | 0 … 10 m |
| 201 | touching something now | 0 / 1 |

(sizes follow the sensor layout; ``FLAT_LAYOUT`` gives the slices). ``obs_type="dict"``: a ``Dict`` space
with the same parts under the keys ``laser``, ``sonar``, ``antigens``, ``door`` (the 3 door values) and
``contact``.

**Rewards** come from the paper's fitness L_f = 1/(L_t + L_c). Per step, every active robot gets
−Δt/1000 (Δt = 0.1 s), −0.5 for each new collision (the paper's 500 s), and, when the episode is truncated
before it passed, −0.8 (the 800 s failure penalty). A robot's episode return is therefore
−(L_t + L_c)/1000 = −1/(1000·L_f), which ranks runs exactly as L_f does.

**infos** per agent: ``collisions`` (so far), ``antigens`` (names present), ``behaviour`` (running, or -1),
``passed``, ``time``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import replace
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from ..nav.antigens import N_ANTIGENS
from ..nav.behaviours import N_BEHAVIOURS
from ..plugins.arbiter import Observation
from ..plugins.registry import scenarios as _scenarios
from ..plugins.scenario import Scenario, ScenarioError
from ..runner.simulation import COLLISION_PENALTY_S, FAIL_PENALTY_S, SimConfig, Simulation, antigen_names
from ..sim.render import check_render_size, top_down

__all__ = ["ImmunavParallelEnv", "parallel_env", "env", "raw_env", "FLAT_LAYOUT"]

_DOOR_MAX_M = 10.0
REWARD_SCALE_S = 1000.0  # rewards are seconds of the paper's L_t + L_c divided by this


def _flat_layout(n_laser: int, n_sonar: int) -> dict[str, slice]:
    parts = [("laser", n_laser), ("sonar", n_sonar), ("antigens", N_ANTIGENS), ("door", 3), ("contact", 1)]
    out, k = {}, 0
    for name, size in parts:
        out[name] = slice(k, k + size)
        k += size
    return out


FLAT_LAYOUT = _flat_layout(181, 8)


class ImmunavParallelEnv(ParallelEnv):
    """N robots in one scenario; see the module docstring for spaces, rewards and infos."""

    metadata: ClassVar[dict[str, Any]] = {
        "name": "immunav_v0",
        "render_modes": ["rgb_array", "human"],
        "is_parallelizable": True,
        "render_fps": 10,
    }

    def __init__(
        self,
        scenario: str | Scenario = "one-door-v0",
        n_robots: int = 4,
        render_mode: str | None = None,
        *,
        action_type: str = "behaviour",
        obs_type: str = "flat",
        max_cycles: int | None = None,
        scenario_options: dict[str, Any] | None = None,
        config: SimConfig | None = None,
        motion: str | None = None,
        render_size: tuple[int, int] = (320, 240),
    ) -> None:
        if render_mode not in (None, "rgb_array", "human"):
            raise ValueError(f"render_mode must be None, 'rgb_array' or 'human', got {render_mode!r}")
        if action_type not in ("behaviour", "wheels"):
            raise ValueError(f"action_type must be 'behaviour' or 'wheels', got {action_type!r}")
        if obs_type not in ("flat", "dict"):
            raise ValueError(f"obs_type must be 'flat' or 'dict', got {obs_type!r}")
        if max_cycles is not None and max_cycles < 1:
            raise ValueError(f"max_cycles must be >= 1, got {max_cycles}")
        if isinstance(n_robots, bool) or not isinstance(n_robots, (int, np.integer)) or n_robots < 1:
            raise ValueError(f"n_robots must be a whole number >= 1, got {n_robots!r}")
        self.scenario = scenario if isinstance(scenario, Scenario) else _scenarios().create(scenario, scenario_options)
        if n_robots > self.scenario.max_robots:
            raise ScenarioError(
                f"{type(self.scenario).__name__} holds at most {self.scenario.max_robots} "
                f"robot(s), asked for {n_robots}"
            )
        cfg = config or SimConfig()
        if motion is not None:
            cfg = replace(cfg, world=replace(cfg.world, motion=motion))  # type: ignore[arg-type]  # checked by WorldConfig
        if render_mode == "human":
            cfg = replace(cfg, world=replace(cfg.world, gui=True))
        self.render_mode = render_mode
        self.render_size = check_render_size(render_size)
        self.action_type, self.obs_type, self.max_cycles = action_type, obs_type, max_cycles
        self.sim = Simulation(self.scenario, int(n_robots), cfg)
        self.possible_agents = [f"robot_{i}" for i in range(int(n_robots))]
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        lay = self.sim.world.layout
        self._layout = _flat_layout(lay.laser.beams, lay.sonar.count)
        self._obs_space = self._make_obs_space(lay)
        vmax = cfg.world.robot.max_wheel_speed
        self._act_space = (
            spaces.Discrete(N_BEHAVIOURS) if action_type == "behaviour" else spaces.Box(-vmax, vmax, (2,), np.float32)
        )
        self._obs_spaces = {a: self._obs_space for a in self.possible_agents}
        self._act_spaces = {a: self._act_space for a in self.possible_agents}
        n = int(n_robots)
        self.state_space = spaces.Box(-np.inf, np.inf, (n * 4,), np.float64)
        self._seed_rng = np.random.default_rng()
        self._cycles = 0
        self._seen_collisions = [0] * n

    # ------------------------------------------------------------------ spaces
    def _make_obs_space(self, lay) -> spaces.Space:
        laser_hi = np.full(lay.laser.beams, lay.laser.max_range, np.float32)
        sonar_hi = np.full(lay.sonar.count, lay.sonar.max_range, np.float32)
        door_lo = np.array([0, -1, 0], np.float32)
        door_hi = np.array([1, 1, _DOOR_MAX_M], np.float32)
        if self.obs_type == "dict":
            return spaces.Dict(
                {
                    "laser": spaces.Box(0, laser_hi, dtype=np.float32),
                    "sonar": spaces.Box(0, sonar_hi, dtype=np.float32),
                    "antigens": spaces.MultiBinary(N_ANTIGENS),
                    "door": spaces.Box(door_lo, door_hi, dtype=np.float32),
                    "contact": spaces.MultiBinary(1),
                }
            )
        lo = np.concatenate(
            [np.zeros(lay.laser.beams + lay.sonar.count + N_ANTIGENS, np.float32), door_lo, np.zeros(1, np.float32)]
        )
        hi = np.concatenate([laser_hi, sonar_hi, np.ones(N_ANTIGENS, np.float32), door_hi, np.ones(1, np.float32)])
        return spaces.Box(lo, hi, dtype=np.float32)

    @functools.cache  # noqa: B019 - PettingZoo's recommended pattern; one env, few agents
    def observation_space(self, agent: str) -> spaces.Space:
        return self._obs_spaces[agent]

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Space:
        return self._act_spaces[agent]

    # ------------------------------------------------------------------ lifecycle
    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._seed_rng = np.random.default_rng(seed)
            episode_seed = int(seed)
        else:
            episode_seed = int(self._seed_rng.integers(2**31))
        self.sim.reset(episode_seed)
        self.agents = list(self.possible_agents)
        self._cycles = 0
        self._seen_collisions = [0] * self.sim.n_robots
        obs = {a: self._observe(self._index[a]) for a in self.agents}
        infos = {a: self._info(self._index[a]) for a in self.agents}
        return obs, infos

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("step() called with no agents left: call reset()")
        unknown = set(actions) - set(self.agents)
        if unknown:
            raise ValueError(f"actions for agents that are not active: {sorted(unknown)}; active: {self.agents}")
        idx = {a: self._index[a] for a in self.agents}
        if self.action_type == "behaviour":
            beh = {idx[a]: _behaviour(a, act) for a, act in actions.items() if act is not None}
            self.sim.step(behaviours=beh)
        else:
            vmax = self.sim.config.world.robot.max_wheel_speed
            self.sim.step(wheels={idx[a]: _wheels(a, act, vmax) for a, act in actions.items() if act is not None})
        self._cycles += 1
        dt = self.sim.config.world.control_dt
        truncate = self.sim.truncated or (self.max_cycles is not None and self._cycles >= self.max_cycles)
        obs, rewards, terms, truncs, infos = {}, {}, {}, {}, {}
        for a in self.agents:
            i = idx[a]
            st = self.sim.world.robots[i]
            new = len(st.collisions) - self._seen_collisions[i]
            self._seen_collisions[i] = len(st.collisions)
            passed = st.passed_time is not None
            r = dt + COLLISION_PENALTY_S * new
            if truncate and not passed:
                r += FAIL_PENALTY_S
            rewards[a] = -r / REWARD_SCALE_S
            terms[a] = passed
            truncs[a] = truncate and not passed
            obs[a] = self._observe(i)
            infos[a] = self._info(i)
        self.agents = [a for a in self.agents if not (terms[a] or truncs[a])]
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terms, truncs, infos

    def close(self) -> None:
        """Release the physics client; safe to call twice."""
        self.sim.close()

    # ------------------------------------------------------------------ observations
    def observation_of(self, agent: str) -> Observation | None:
        """The framework's full :class:`Observation` of an agent (what arbiters decide on)."""
        return self.sim.observations[self._index[agent]]

    def _observe(self, i: int):
        o = self.sim.observations[i]
        if o is None:  # passed: its last observation is all that is left; a zero one is as good
            if self.obs_type == "flat":
                return np.zeros(self._obs_space.shape, np.float32)
            return _zeros(self._obs_space)  # type: ignore[arg-type]  # a Dict space when obs_type is "dict"
        door = np.zeros(3, np.float32)
        if o.door is not None:
            bearing, dist = o.door.bearing_distance(o.odom)
            door[:] = (1.0, bearing / math.pi, min(dist, _DOOR_MAX_M))
        if self.obs_type == "dict":
            return {
                "laser": o.readings.laser.astype(np.float32),
                "sonar": o.readings.sonar.astype(np.float32),
                "antigens": o.antigens.astype(np.int8),
                "door": door,
                "contact": np.array([o.in_contact], np.int8),
            }
        return np.concatenate([o.readings.laser, o.readings.sonar, o.antigens, door, (float(o.in_contact),)]).astype(
            np.float32
        )

    def _info(self, i: int) -> dict[str, Any]:
        st = self.sim.world.robots[i]
        o = self.sim.observations[i]
        running = self.sim.running(i)
        return {
            "collisions": len(st.collisions),
            "antigens": antigen_names(o.antigens) if o is not None else [],
            "behaviour": int(running) if running is not None else -1,
            "passed": st.passed_time is not None,
            "time": self.sim.time,
        }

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


def _behaviour(agent: str, act: Any) -> int:
    """A behaviour action as an int in 0..11; anything that is not an integer is refused, not truncated."""
    arr = np.asarray(act) if not isinstance(act, (str, bytes)) else None
    if arr is None or arr.dtype.kind not in "iu" or arr.size != 1 or arr.ndim > 1:
        raise ValueError(
            f"behaviour action of {agent} must be an integer 0..{N_BEHAVIOURS - 1}, got {act!r} ({type(act).__name__})"
        )
    b = int(arr.reshape(()))
    if not 0 <= b < N_BEHAVIOURS:
        raise ValueError(f"behaviour action of {agent} must be in 0..{N_BEHAVIOURS - 1}, got {b}")
    return b


def _wheels(agent: str, act: Any, vmax: float) -> np.ndarray:
    """Two wheel speeds as floats within ±``vmax`` (±inf clipped like any value beyond); NaN is refused."""
    try:
        arr = np.asarray(act, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"wheel action of {agent} must be two numbers (left, right), got {act!r}") from None
    if arr.shape != (2,):
        raise ValueError(f"wheel action of {agent} must be two numbers (left, right), got shape {arr.shape}")
    if np.isnan(arr).any():
        raise ValueError(f"wheel action of {agent} must not be NaN, got {arr.tolist()}")
    return np.clip(arr, -vmax, vmax)


def _zeros(space: spaces.Dict) -> dict:
    return {k: np.zeros(s.shape, s.dtype) for k, s in space.spaces.items()}


def parallel_env(
    scenario: str | Scenario = "one-door-v0", n_robots: int = 4, render_mode: str | None = None, **options
) -> ImmunavParallelEnv:
    """The multi-robot ``ParallelEnv``; ``options`` are :class:`ImmunavParallelEnv`'s keyword arguments."""
    return ImmunavParallelEnv(scenario, n_robots, render_mode, **options)


def raw_env(scenario: str | Scenario = "one-door-v0", n_robots: int = 4, render_mode: str | None = None, **options):
    """The AEC form, converted from the parallel env by PettingZoo."""
    return parallel_to_aec(parallel_env(scenario, n_robots, render_mode, **options))


env = raw_env
