"""What a learner sees: the observation spaces of the envs and how an :class:`~.arbiter.Observation` becomes one.

One :class:`ObservationEncoder` serves the PettingZoo/Gymnasium envs and a trained policy playing as an arbiter
(``policy-v0``), so a policy sees in ``immunav run`` exactly what it saw in training.

``obs_type="flat"``: a ``Box`` of float32, laid out as

| slice | what | range |
|---|---|---|
| 0 … 180 | laser ranges, rightmost beam first | 0 … 2 m |
| 181 … 188 | sonar ranges, transducer 0 straight ahead, then anticlockwise | 0 … 1.5 m |
| 189 … 197 | the 9 antigen flags by priority (:class:`~.antigens.Antigen`) | 0 / 1 |
| 198 | door recognised | 0 / 1 |
| 199 | bearing of the door's centre / π (left > 0), 0 if none | −1 … 1 |
| 200 | distance to the door's centre, 0 if none | 0 … 10 m |
| 201 | touching something now | 0 / 1 |

(sizes follow the sensor layout; :func:`flat_layout` gives the slices, ``FLAT_LAYOUT`` the default's).

**Normalised observations** (``normalize_obs=True``): every range is divided by a fixed scale, so each value lies
in [0, 1] (the bearing in [−1, 1]): laser ranges by the laser's maximum range (2 m), sonar ranges by the sonar's
(1.5 m), the door distance by ``DOOR_MAX_M`` (10 m); flags and the bearing are unchanged. The scales are
constants of the sensor layout, not running statistics, so one policy sees the same values in every process.
``obs_type="dict"``: a ``Dict`` with the same parts under ``laser``, ``sonar``, ``antigens``, ``door`` (the 3 door
values) and ``contact``.

**Action masks** (``action_mask=True``): the observation is ``Dict(observation=<the above>, action_mask=Box(0, 1,
(12,), int8))``, PettingZoo's convention. A behaviour is allowed when choosing it will run it: every behaviour
while the running one may be pre-empted (or has ended, or the robot has just collided), only the running one
while it may not (the turns and reverse run to their end, :mod:`.behaviours`). A robot that has finished has a
zero observation and every action allowed (its action is ignored).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces

from ..nav.antigens import N_ANTIGENS
from ..nav.behaviours import N_BEHAVIOURS
from ..plugins.arbiter import Observation
from ..sim.lazy_kernels import kernels as _k

if TYPE_CHECKING:
    from ..runner.simulation import Simulation

__all__ = [
    "ObservationEncoder",
    "flat_layout",
    "allowed_behaviours",
    "allowed_many",
    "stack_observations",
    "FLAT_LAYOUT",
    "OBS_TYPES",
    "DOOR_MAX_M",
]

DOOR_MAX_M = 10.0  # the door distance is clipped here
OBS_TYPES = ("flat", "dict")


def flat_layout(n_laser: int, n_sonar: int) -> dict[str, slice]:
    """The slices of the flat observation for ``n_laser`` beams and ``n_sonar`` transducers."""
    parts = [("laser", n_laser), ("sonar", n_sonar), ("antigens", N_ANTIGENS), ("door", 3), ("contact", 1)]
    out, k = {}, 0
    for name, size in parts:
        out[name] = slice(k, k + size)
        k += size
    return out


FLAT_LAYOUT = flat_layout(181, 8)


_NO_DOOR = np.zeros(3, np.float32)
_CONTACT = (np.zeros(1, np.float32), np.ones(1, np.float32))
_ALL_ALLOWED = np.ones(N_BEHAVIOURS, np.int8)
# Row b (< 12): only behaviour b allowed (its run cannot be replaced); row 12: every behaviour allowed.
_MASKS = np.vstack([np.eye(N_BEHAVIOURS, dtype=np.int8), _ALL_ALLOWED])
_MASKS.flags.writeable = False


def _mask_row(o: Observation | None) -> int:
    """The row of ``_MASKS`` that is ``o``'s action mask."""
    if o is None or o.preemptible or o.new_collision or o.running is None:
        return N_BEHAVIOURS
    return int(o.running)


def allowed_behaviours(o: Observation | None) -> np.ndarray:
    """The action mask (int8, one per behaviour) of an observation: 1 where choosing it will run it."""
    return _MASKS[_mask_row(o)].copy()


def stack_observations(encoded: list[Any]) -> Any:
    """Encoded observations stacked along a first axis; dicts (masks, dict spaces) key by key."""
    if isinstance(encoded[0], dict):
        return {k: stack_observations([e[k] for e in encoded]) for k in encoded[0]}
    return np.stack(encoded)


def allowed_many(observations: list[Observation | None]) -> np.ndarray:
    """:func:`allowed_behaviours` of several observations, stacked (n, 12)."""
    return _MASKS.take([_mask_row(o) for o in observations], axis=0)  # take: a third of fancy indexing's cost


class ObservationEncoder:
    """The observation space for a sensor layout, and the encoding of framework observations into it.

    ``n_laser``/``n_sonar``: beams and transducers; ``laser_max``/``sonar_max``: their ranges (metres), which
    bound the space, and with ``normalize`` scale the readings to [0, 1].
    """

    def __init__(
        self,
        n_laser: int = 181,
        n_sonar: int = 8,
        *,
        obs_type: str = "flat",
        action_mask: bool = False,
        laser_max: float = 2.0,
        sonar_max: float = 1.5,
        normalize: bool = False,
    ) -> None:
        if obs_type not in OBS_TYPES:
            raise ValueError(f"obs_type must be 'flat' or 'dict', got {obs_type!r}")
        self.n_laser, self.n_sonar = int(n_laser), int(n_sonar)
        self.obs_type, self.action_mask, self.normalize = obs_type, bool(action_mask), bool(normalize)
        self.scales = {"laser": float(laser_max), "sonar": float(sonar_max), "door": DOOR_MAX_M}
        self.layout = flat_layout(self.n_laser, self.n_sonar)
        self.size = self.layout["contact"].stop
        self._door_at = self.layout["door"].start
        self._door_scale = DOOR_MAX_M if self.normalize else 1.0
        self.inner_space = self._inner_space(float(laser_max), float(sonar_max))
        self.space: spaces.Space = (
            spaces.Dict(
                {
                    "observation": self.inner_space,
                    "action_mask": spaces.Box(0, 1, (N_BEHAVIOURS,), np.int8),
                }
            )
            if self.action_mask
            else self.inner_space
        )

    @classmethod
    def for_layout(
        cls, layout: Any, *, obs_type: str = "flat", action_mask: bool = False, normalize: bool = False
    ) -> ObservationEncoder:
        """The encoder of a world's :class:`~.sensors.SensorLayout`."""
        return cls(
            layout.laser.beams,
            layout.sonar.count,
            obs_type=obs_type,
            action_mask=action_mask,
            laser_max=layout.laser.max_range,
            sonar_max=layout.sonar.max_range,
            normalize=normalize,
        )

    def _inner_space(self, laser_max: float, sonar_max: float) -> spaces.Space:
        if self.normalize:
            laser_max = sonar_max = 1.0
        laser_hi = np.full(self.n_laser, laser_max, np.float32)
        sonar_hi = np.full(self.n_sonar, sonar_max, np.float32)
        door_lo = np.array([0, -1, 0], np.float32)
        door_hi = np.array([1, 1, 1.0 if self.normalize else DOOR_MAX_M], np.float32)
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
        lo = np.concatenate([np.zeros(self.n_laser + self.n_sonar + N_ANTIGENS, np.float32), door_lo, [0]])
        hi = np.concatenate([laser_hi, sonar_hi, np.ones(N_ANTIGENS, np.float32), door_hi, [1]])
        return spaces.Box(lo.astype(np.float32), hi.astype(np.float32), dtype=np.float32)

    def encode(self, o: Observation | None) -> Any:
        """The observation of one robot; ``None`` (a robot that has finished) gives the zero observation."""
        inner = self._zeros() if o is None else self._encode(o)
        if not self.action_mask:
            return inner
        return {"observation": inner, "action_mask": allowed_behaviours(o)}

    def encode_rows(self, robots: np.ndarray, sensed_ids: np.ndarray, block: np.ndarray, flags: np.ndarray,
                    door_state: np.ndarray, door: np.ndarray, odoms: np.ndarray,
                    in_contact: np.ndarray) -> np.ndarray:  # fmt: skip
        """The flat observations of ``robots`` (n, size), made straight from a simulation's arrays in one compiled
        call (:func:`~immunav.framework.sim.kernels.encode_flat`): robot i's readings and antigens are the rows of
        ``block`` and ``flags`` where ``sensed_ids`` holds i (none: it has left, the zero observation), with its
        door tracker's ``door_state``/``door`` rows, odometry and contact flag. Value for value what :meth:`encode`
        makes of the same robot's :class:`~.arbiter.Observation`, without the action mask."""
        if self.obs_type != "flat":
            raise ValueError("encode_rows makes flat observations; this encoder's obs_type is 'dict'")
        if block.shape[1] != self.n_laser + self.n_sonar:
            raise ValueError(
                f"this encoder is for {self.n_laser} laser beams and {self.n_sonar} sonar transducers; the "
                f"readings have {block.shape[1]} values per robot"
            )
        laser, sonar, door_div, door_max = self.flat_divisors()
        return _k.encode_flat(robots, sensed_ids, block, flags, door_state, door, odoms, in_contact, self.n_laser,
                              self.n_sonar, laser, sonar, door_div, door_max)  # fmt: skip

    def observe(self, sim: Simulation, i: int) -> Any:
        """Robot i's observation of ``sim`` now: its row of the flat observations the simulation made with its
        latest sensing (:meth:`~immunav.framework.runner.simulation.Simulation.encode_flat_with`), else
        :meth:`encode` of its :class:`Observation`; with the action mask when this encoder has one."""
        made = sim.encoded_now()
        o = sim.observations[i]
        if made is None or o is None:
            return self.encode(o)
        row = made[0][made[1].index(i)]
        return {"observation": row, "action_mask": allowed_behaviours(o)} if self.action_mask else row

    def observe_many(self, sim: Simulation, idx: list[int]) -> list[Any]:
        """:meth:`observe` of robots ``idx``. Flat ones are the rows the simulation made with its latest sensing,
        or, for several, made from its arrays in one compiled call (:meth:`encode_rows`), each a row of one array
        (for one, the call's fixed cost is more than encoding it)."""
        if self.obs_type != "flat":
            return [self.observe(sim, i) for i in idx]
        made = sim.encoded_now()
        if made is not None and made[1] == idx:  # every robot asked for, in order
            batch = made[0]
        elif len(idx) < 2:
            return [self.observe(sim, i) for i in idx]
        else:
            w, d = sim.world, sim._doors
            batch = self.encode_rows(np.array(idx, np.int64), w.active_ids, w.sensed, sim._flags, d.state, d.door,
                                     w._odoms, w.in_contact)  # fmt: skip
        if not self.action_mask:
            return list(batch)
        masks = allowed_many([sim.observations[i] for i in idx])
        return [{"observation": o, "action_mask": m} for o, m in zip(batch, masks)]

    def flat_divisors(self) -> tuple[float, float, float, float]:
        """What :meth:`encode_rows` divides by: ``(laser, sonar, door distance, door distance clip)``, for a
        simulation that makes this encoder's flat observations itself
        (:meth:`~immunav.framework.runner.simulation.Simulation.encode_flat_with`)."""
        sc = self.scales
        laser, sonar = (sc["laser"], sc["sonar"]) if self.normalize else (1.0, 1.0)
        return laser, sonar, self._door_scale, DOOR_MAX_M

    def encode_many(self, observations: list[Observation | None]) -> Any:
        """The observations of several robots stacked: ``np.stack`` of :meth:`encode` each (for a dict space, a
        dict of stacks). Straight from a simulation's arrays, :meth:`encode_rows` makes flat ones at once."""
        return stack_observations([self.encode(o) for o in observations])

    def _encode(self, o: Observation) -> Any:
        laser, sonar = o.readings.laser, o.readings.sonar
        sc = self.scales
        if len(laser) != self.n_laser or len(sonar) != self.n_sonar:
            raise ValueError(
                f"this encoder is for {self.n_laser} laser beams and {self.n_sonar} sonar transducers; the "
                f"observation has {len(laser)} and {len(sonar)}"
            )
        if self.obs_type == "dict":
            return self._encode_dict(o, laser, sonar)
        # One float32 buffer filled by one concatenation: the same values as concatenating in float64 and
        # casting (each value is rounded to float32 once), without the intermediate array.
        if self.normalize:
            laser, sonar = laser / sc["laser"], sonar / sc["sonar"]
        out = np.empty(self.size, np.float32)
        np.concatenate((laser, sonar, o.antigens, _NO_DOOR, _CONTACT[bool(o.in_contact)]), out=out, casting="same_kind")
        if o.door is not None:  # the door part, each value rounded to float32 once as above
            bearing, dist = o.door.bearing_distance(o.odom.tolist())  # Python floats: the same values, faster
            k = self._door_at
            out[k] = 1.0
            out[k + 1] = bearing / math.pi
            out[k + 2] = min(dist, DOOR_MAX_M) / self._door_scale
        return out

    def _door_values(self, bearing: float, dist: float) -> np.ndarray:
        """The door part (recognised, bearing / π, distance), rounded to float32 as the observation holds it."""
        scale = self.scales["door"] if self.normalize else 1.0
        return np.array((1.0, bearing / math.pi, min(dist, DOOR_MAX_M) / scale), np.float32)

    def _encode_dict(self, o: Observation, laser: np.ndarray, sonar: np.ndarray) -> dict[str, np.ndarray]:
        sc = self.scales
        door = np.zeros(3, np.float32)
        if o.door is not None:
            door[:] = self._door_values(*o.door.bearing_distance(o.odom))
        if self.normalize:
            laser, sonar = laser / sc["laser"], sonar / sc["sonar"]
        return {
            "laser": laser.astype(np.float32),
            "sonar": sonar.astype(np.float32),
            "antigens": o.antigens.astype(np.int8),
            "door": door,
            "contact": np.array([o.in_contact], np.int8),
        }

    def _zeros(self) -> Any:
        space = self.inner_space
        if isinstance(space, spaces.Dict):
            return {k: np.zeros(s.shape, s.dtype) for k, s in space.spaces.items()}
        return np.zeros(space.shape, np.float32)
