"""One simulation code path for every front end: the episode runner, ``immunav run`` and the PettingZoo env.

A :class:`Simulation` owns a :class:`~.world.World` built from a scenario, and for each robot the parts every
arbiter shares: the behaviour runner, the door tracker, antigens and the stuck detector. Each control step it
takes one action per active robot (a behaviour index, or wheel speeds) and produces the next observations.

Seeding: ``reset(seed)`` splits one :class:`numpy.random.SeedSequence` into independent generators for the arena
layout, the start poses, the world's noise and each robot's arbiter, so one seed fixes everything.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ..nav.antigens import N_ANTIGENS, Antigen, make_sectors
from ..nav.behaviours import Behaviour, BehaviourContext, BehaviourRunner
from ..nav.door import DoorSighting, DoorTrackers, TrackedDoor
from ..plugins.arbiter import ArbiterContext, Observation
from ..plugins.scenario import Scenario, ScenarioError, impassable
from ..sim.geometry import Arena
from ..sim.lazy_kernels import kernels as _k
from ..sim.sensors import Readings
from ..sim.world import World
from .config import FLAT_NAMES, DoorParams, Protocol, SimConfig
from .limits import capped, count_run

__all__ = [
    "Simulation",
    "SimConfig",
    "Protocol",
    "DoorParams",
    "FLAT_NAMES",
    "RobotMetrics",
    "fitness",
    "cycle_cost",
    "FAIL_PENALTY_S",
    "COLLISION_PENALTY_S",
]

#: :class:`Observation`'s fields in the order :meth:`Simulation._observe` passes them (checked at import).
_OBSERVATION_FIELDS = (
    "readings",
    "antigens",
    "door",
    "sighting",
    "odom",
    "time",
    "running",
    "running_since",
    "running_done",
    "preemptible",
    "in_contact",
    "new_collision",
    "collisions",
    "stuck",
    "door_width",
)
if tuple(f.name for f in fields(Observation)) != _OBSERVATION_FIELDS:  # pragma: no cover - a reordered Observation
    raise ImportError("Observation's fields changed order: update _OBSERVATION_FIELDS and Simulation._observe")

FAIL_PENALTY_S = 800.0  # paper §1.1: a failed cycle
COLLISION_PENALTY_S = 500.0  # paper §1.1: per collision


def cycle_cost(passed: bool, time_s: float, collisions: int, time_limit: float, cut: bool = False) -> float:
    """``L_t + L_c`` of one cycle (paper §1.1): L_t the time to pass the door, or, for a failed cycle, the time
    limit plus the 800 s penalty (a cycle *cut* short by a run's budget: the time it lasted, no penalty); L_c is
    500 s per collision."""
    lt = time_s if passed or cut else time_limit + FAIL_PENALTY_S
    return lt + COLLISION_PENALTY_S * collisions


def fitness(passed: bool, time_s: float, collisions: int, time_limit: float) -> float:
    """Paper eq. 1, ``L_f = 1 / (L_t + L_c)``, of one cycle (:func:`cycle_cost`)."""
    return 1.0 / cycle_cost(passed, time_s, collisions, time_limit)


@dataclass(frozen=True)
class RobotMetrics:
    """One robot's result for one episode (the paper's measures)."""

    passed: bool
    time_s: float  # time to pass; the time limit for a failed episode
    collisions: int
    path_m: float
    fitness: float
    stuck_s: float = 0.0  # time with the 'stuck' antigen present
    robot_collisions: int = 0  # of ``collisions``, those with another robot (the rest are with the arena)

    def as_dict(self) -> dict:
        return {
            "passed": self.passed,
            "time_s": round(self.time_s, 3),
            "collisions": self.collisions,
            "path_m": round(self.path_m, 4),
            "fitness": self.fitness,
            "stuck_s": round(self.stuck_s, 3),
        }


class _RobotBrain:
    """The per-robot parts shared by all arbiters that stay in Python: the behaviour runner (the door tracker and
    the stuck detector's windows are the simulation's, in arrays over all robots)."""

    def __init__(self, sim: Simulation) -> None:
        cfg = sim.config
        self.runner = BehaviourRunner(cfg.world.robot, cfg.behaviours, cfg.world.control_dt, cfg.behaviour_set)


class Simulation:
    """A scenario's world with N robots, stepped one control period at a time."""

    def __init__(
        self, scenario: Scenario, n_robots: int = 1, config: SimConfig | None = None, reuse_bodies: bool = True
    ) -> None:
        """``reuse_bodies``: keep the arena's static bodies from reset to reset while its geometry is unchanged
        (:class:`~.world.World`); replays are bit-identical either way. Inside
        :func:`~.limits.work_limits`, ``config`` is capped by them."""
        self.scenario = scenario
        self.config = capped(config or SimConfig())
        self.n_robots = n_robots
        if n_robots > scenario.max_robots:
            raise ScenarioError(
                f"{type(scenario).__name__} holds at most {scenario.max_robots} robot(s), asked for {n_robots}"
            )
        self.world = World(self.config.world, n_robots, reuse_bodies)
        lay = self.world.layout
        self._sectors = make_sectors(lay.laser_angles, lay.sonar.count, self.config.antigens.side_deg)
        self.time_limit = self.config.protocol.time_limit or scenario.time_limit
        self.arena: Arena | None = None
        self._arbiter_rngs: list[np.random.Generator] = []
        self.observations: list[Observation | None] = []
        self._brains: list[_RobotBrain] = []
        self.seed: int | None = None
        self.cycle = 0
        self._door_width = scenario.door_width
        self._flags = np.zeros((0, N_ANTIGENS), dtype=bool)
        self._flat_divisors: tuple[float, float, float, float] | None = None  # encode_flat_with
        self.encoded: tuple[list, np.ndarray, list[int]] | None = None
        self._fresh_pipeline()
        ap = self.config.antigens
        left, centre, right, rear = self._sectors
        self._sector_bounds = np.array([left.start, left.stop, centre.start, centre.stop, right.start, right.stop])
        self._rear = np.asarray(rear, dtype=np.int64)
        self._dmro = np.array([ap.d_mro_search, ap.d_mro_min, ap.shrink_from_m, ap.shrink_to_m])

    def _fresh_pipeline(self) -> None:
        """Every robot's door tracker (:class:`~.door.DoorTrackers`) and stuck detector, fresh: arrays over all
        robots, each stepped for all of them in one compiled call."""
        cfg, n = self.config, self.n_robots
        self._doors = DoorTrackers(n, self.scenario.door_width, cfg.door.tol, cfg.door.confirm, bias_k=cfg.door.bias_k)
        window = max(1, round(cfg.antigens.stuck_window_s * cfg.world.control_hz))
        self._scans = np.zeros((n, window + 1, self.world.layout.laser.beams))  # the last window + 1 scans
        self._speeds = np.zeros((n, window))  # the last window speeds commanded
        self._counts = np.zeros((4, n), dtype=np.int64)  # scans held, next scan slot, speeds held, next speed slot
        self._speed_sum = np.zeros(n)
        self._contact_since = np.full(n, np.nan)
        self._stuck_s = np.zeros(n)
        self._seen_collisions = np.zeros(n, dtype=np.int64)  # each robot's collisions already reported
        P = cfg.antigens
        self._stuck_params = np.array([P.stuck_contact_s, P.stuck_scan_m, cfg.world.control_dt])

    # ------------------------------------------------------------------ lifecycle
    def reset(self, seed: int) -> list[Observation | None]:
        """A new arena from ``seed`` and the first cycle in it (a run counted against :func:`~.limits.work_limits`)."""
        count_run()
        self.seed = seed
        ss = np.random.SeedSequence(seed)
        arena_ss, start_ss, world_ss, arb_ss = ss.spawn(4)
        self.arena = self.scenario.make_arena(np.random.default_rng(arena_ss))
        self._check_passable(self.arena)
        self.cycle = 0
        return self._place(start_ss, world_ss, arb_ss)

    def _check_passable(self, arena: Arena) -> None:
        """An arena no robot can pass (a door narrower than the body plus a margin, a start region cut off from
        a goal) is a :class:`ScenarioError` now rather than a struggle until the time limit; a seeded family
        redraws such layouts itself (``docs/plugins.md``). Checked once per distinct arena."""
        problems = impassable(arena, self.config.world.robot.radius, start_clearance=self.scenario.start_clearance)
        if problems:
            raise ScenarioError(
                f"{type(self.scenario).__name__} (seed {self.seed}) is impassable for a robot "
                f"{2 * self.config.world.robot.radius:g} m across: {problems[0]}"
            )

    def next_cycle(self) -> list[Observation | None]:
        """The next cycle of a run (:func:`~.episode.run_cycles`): the same arena, every robot at a fresh start
        pose drawn from the run's seed, the clock at 0, the door tracker and behaviours reset."""
        if self.seed is None or self.arena is None:
            raise RuntimeError("next_cycle() before reset(seed)")
        self.cycle += 1
        # Cycle k > 0 draws from its own stream of the run's seed (cycle 0's are the first four children).
        start_ss, world_ss, arb_ss = np.random.SeedSequence(self.seed, spawn_key=(3 + self.cycle,)).spawn(3)
        return self._place(start_ss, world_ss, arb_ss)

    def place(self, poses: np.ndarray) -> list[Observation | None]:
        """Restart the current cycle with the robots at ``poses`` (N, 3) instead of the seeded starts (for scripted
        set-ups and tests): the same arena and noise stream, the clock at 0, trackers and behaviours reset."""
        if self.arena is None:
            raise RuntimeError("place() before reset(seed)")
        self.world.reset(self.arena, np.asarray(poses, dtype=float), self.world.rng)
        self._door_width = self.scenario.door_width  # what the robots are told, read with their trackers'
        self._brains = [_RobotBrain(self) for _ in range(self.n_robots)]
        self._fresh_pipeline()
        self._observe()
        return self.observations

    def _place(self, start_ss, world_ss, arb_ss) -> list[Observation | None]:
        assert self.arena is not None
        poses = self.scenario.starts(
            self.arena, np.random.default_rng(start_ss), self.n_robots, self.config.world.robot.radius
        )
        self.world.reset(self.arena, poses, np.random.default_rng(world_ss))
        self._arbiter_rngs = [np.random.default_rng(s) for s in arb_ss.spawn(self.n_robots)]
        self._door_width = self.scenario.door_width  # what the robots are told, read with their trackers'
        self._brains = [_RobotBrain(self) for _ in range(self.n_robots)]
        self._fresh_pipeline()
        self._observe()
        return self.observations

    def encode_flat_with(self, divisors: tuple[float, float, float, float] | None) -> None:
        """Make the envs' flat observations at every sensing, in the compiled call that makes the antigens
        (:func:`~immunav.framework.sim.arena_kernels.observe_encoded`); ``divisors`` are ``(laser, sonar, door
        distance, door distance clip)`` (:meth:`~immunav.framework.envs.spaces.ObservationEncoder.flat_divisors`),
        None: not. Each sensing of robots in the world then sets :attr:`encoded` to ``(observations, rows, robots)``
        (one with none left leaves it as it was, no longer the latest: :meth:`encoded_now`): row a of ``rows``
        (float32) is robot ``robots[a]``'s flat observation, made with the list ``observations`` (the
        :attr:`observations` of that sensing: a reader compares it by identity to know the rows are the latest)."""
        self._flat_divisors = None if divisors is None else tuple(float(d) for d in divisors)  # type: ignore[assignment]
        self.encoded = None

    def encoded_now(self) -> tuple[np.ndarray, list[int]] | None:
        """``(rows, robots)`` of :attr:`encoded` when they were made with the latest sensing (its observations are
        :attr:`observations`), else None."""
        made = self.encoded
        return None if made is None or made[0] is not self.observations else (made[1], made[2])

    def observation(self, i: int) -> Observation:
        """What robot i senses now; an error for a robot that has left the world."""
        obs = self.observations[i]
        if obs is None:
            raise ValueError(f"robot {i} has left the world (it passed its last goal)")
        return obs

    def running(self, i: int) -> Behaviour | None:
        """The behaviour robot i is running (or ran last, once it has left the world)."""
        return self._brains[i].runner.current

    def arbiter_rng(self, i: int) -> np.random.Generator:
        """Robot i's arbiter's generator for this cycle, drawn from the run's seed (hand it to
        :meth:`~immunav.framework.Arbiter.reset`)."""
        return self._arbiter_rngs[i]

    def close(self) -> None:
        """Disconnect the physics client; safe to call twice."""
        self.world.close()

    def __enter__(self) -> Simulation:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def time(self) -> float:
        return self.world.time

    @property
    def arbiter_context(self) -> ArbiterContext:
        """What an arbiter driving this simulation is told (:meth:`~.arbiter.Arbiter.setup`)."""
        cfg = self.config
        return ArbiterContext(cfg.behaviour_set, cfg.world.control_dt, self.scenario.door_width, cfg.antigens.side_deg)

    @property
    def truncated(self) -> bool:
        return self.world.time >= self.time_limit - 1e-9

    def active(self) -> list[int]:
        return self.world.active_indices()

    def passed(self, i: int) -> bool:
        return self.world.robots[i].passed_time is not None

    # ------------------------------------------------------------------ stepping
    def step(self, behaviours: dict[int, int] | None = None, wheels: dict[int, np.ndarray] | None = None) -> None:
        """Advance one control period. Each active robot takes a behaviour index or wheel speeds (rad/s).

        A robot given neither stands still. Robots that pass their last goal leave the world.
        """
        behaviours, wheels = behaviours or {}, wheels or {}
        cmds = np.zeros((self.n_robots, 2))
        world = self.world
        for i in self.active():
            c = self._command(i, behaviours.get(i), wheels.get(i))
            if c is not None:
                cmds[i] = c
        c = self._counts  # the stuck detector's window of speeds:
        _k.push_speeds(world.active_ids, cmds, self.config.world.robot.wheel_radius, self._speeds,
                       c[2], c[3], self._speed_sum)  # fmt: skip
        world.step(cmds, copy=False)  # cmds is this step's own
        for i in self.active():
            if self.passed(i):
                world.deactivate(i)
        self._observe()

    def _command(self, i: int, behaviour: int | None, wheels: Any) -> np.ndarray | None:
        """Robot i's wheel command for this step: ``wheels`` as given, else the command of ``behaviour`` under the
        pre-emption rule; None (stand still) for neither."""
        runner = self._brains[i].runner
        if wheels is not None:
            runner.done = True
            return np.asarray(wheels, dtype=float)
        if behaviour is None:
            return None
        obs = self.observations[i]
        assert obs is not None
        ctx = BehaviourContext(obs.readings, obs.odom, obs.door, obs.time, obs.new_collision, obs.sighting)
        runner.select(behaviour, ctx)
        return runner.command(ctx)

    def _observe(self) -> None:
        """Every active robot's :class:`Observation`: its door tracker and antigens stepped for all robots at once
        (compiled), the rest robot by robot."""
        readings = self.world.sense()
        out: list[Observation | None] = [None] * self.n_robots
        self.observations = out
        idx = self.world.active_indices()
        if not idx:
            return
        cfg, t, doors = self.config, self.world.time, self._doors
        w = self.world
        enc = self._flat_divisors
        args = (
            w.active_ids,
            w.sensed,
            w.layout.laser.beams,
            w.layout.laser_angles,
            w._odoms,
            t,
            w.collision_counts,
            self._seen_collisions,
            w.in_contact,
            doors.params,
            doors.state,
            doors.door,
            doors.cand,
            doors.passed,
            doors.sight,
            self._stuck_params,
            self._contact_since,
            self._scans,
            self._counts,
            self._speed_sum,
            self._stuck_s,
            self._sector_bounds,
            self._rear,
            self._dmro,
            cfg.world.robot.radius,
            cfg.antigens.avtol,
        )
        if enc is None:
            flags, stuck, new_collision, doors.passed = _k.observe_robots(*args)
        else:
            flags, stuck, new_collision, doors.passed, rows = _k.observe_encoded(*args, *enc)
            self.encoded = (out, rows, idx)
        self._flags = flags  # the antigens of the robots sensed, by row of world.sensed (for the envs' encoder)
        for a, i in enumerate(idx):
            rd = readings[i]
            assert rd is not None  # an active robot's
            out[i] = self._observation(i, rd, flags[a], bool(stuck[a]), bool(new_collision[a]), t)

    def _observation(self, i: int, rd: Readings, flags: np.ndarray, stuck: bool, new_collision: bool, t: float):
        """Robot i's :class:`Observation` from its readings and this step's pipeline flags."""
        doors = self._doors
        odom = self.world.robots[i].odom.copy()
        return self._observation_of(i, rd, flags, doors.door_of(i), doors.sighting(i), odom, stuck, new_collision, t)

    def _observation_of(self, i: int, rd: Readings, flags: np.ndarray, door: TrackedDoor | None,
                        sighting: DoorSighting | None, odom: np.ndarray, stuck: bool, new_collision: bool,
                        t: float) -> Observation:  # fmt: skip
        """:meth:`_observation` with robot i's door, sighting and odometry (a copy) given: taken for many
        simulations at once by :class:`~.lockstep.LockstepArenas`."""
        st, runner = self.world.robots[i], self._brains[i].runner
        return Observation(  # positional, in _OBSERVATION_FIELDS' order: a third of keywords' cost
            rd,
            flags,
            door,
            sighting,
            odom,
            t,
            runner.current,
            runner.started_at,
            runner.done,
            runner.preemptible,
            st.in_contact,
            new_collision,
            len(st.collisions),
            stuck,
            self._door_width,
        )

    # ------------------------------------------------------------------ results
    def metrics(self, i: int) -> RobotMetrics:
        st = self.world.robots[i]
        passed = st.passed_time is not None
        time_s = st.passed_time if st.passed_time is not None else self.time_limit
        n = len(st.collisions)
        return RobotMetrics(
            passed,
            float(time_s),
            n,
            st.path_m,
            fitness(passed, float(time_s), n, self.time_limit),
            float(self._stuck_s[i]),
            sum(c.other.startswith("robot_") for c in st.collisions),
        )

    def done(self) -> bool:
        return not self.active() or self.truncated


def antigen_names(flags: np.ndarray) -> list[str]:
    """Names of the antigens present, for traces."""
    return [Antigen(int(k)).name.lower() for k in np.flatnonzero(flags)]
