"""Laser range finder and sonar ring: ray layouts, the two sensing backends, and noise.

Both sensors are cast in one batch per control step. The default backend is the planar ray caster (compiled loops over the
arena description, :mod:`.kernels`); ``sensing="pybullet"`` casts the same rays with ``rayTestBatch`` against the PyBullet bodies
(slower, kept as the reference the planar caster is tested against).

- Laser: ``beams`` rays spread evenly over ``fov_deg`` centred on the heading, index 0 the rightmost beam
  (angles increase anticlockwise, as in the paper's left/right reading of the array). Range ``max_range``.
- Sonar: ``count`` transducers evenly around the body (the first straight ahead), each a cone of
  ``cone_deg`` sampled by ``rays_per_cone`` rays; a transducer reads the nearest echo in its cone.
- Noise: Gaussian, standard deviation ``noise_std`` in metres, drawn from the world's seeded generator;
  readings are clipped to [0, max_range].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from ..validation import MAX_LASER_BEAMS, MAX_NOISE, option
from .lazy_kernels import kernels as _k

__all__ = ["LaserSpec", "SonarSpec", "SensorLayout", "Readings", "rear_transducers"]


def rear_transducers(count: int, half_angle_deg: float = 45.0) -> np.ndarray:
    """Indices of the sonar transducers (``count`` evenly round the body, the first ahead) facing backwards:
    those whose axis lies within ``half_angle_deg`` of straight behind (135°–225° by default)."""
    axes = np.arange(count) * (2 * np.pi / count)  # in [0, 2π): straight behind is π
    return np.flatnonzero(np.abs(axes - np.pi) <= np.radians(half_angle_deg) + 1e-9)


@dataclass(frozen=True)
class LaserSpec:
    beams: int = option(
        181,
        "laser-beams",
        f"laser beams over its field of view, 3 .. {MAX_LASER_BEAMS} (the paper's is 361)",
        kind="int",
        minimum=3,
        maximum=MAX_LASER_BEAMS,
        metavar="N",
    )
    fov_deg: float = 180.0
    max_range: float = 2.0
    noise_std: float = option(
        0.005, "laser-noise", f"laser noise std, m, 0 .. {MAX_NOISE:g}", minimum=0.0, maximum=MAX_NOISE, metavar="SIGMA"
    )

    def __post_init__(self) -> None:
        if self.beams < 2:
            raise ValueError(f"laser beams must be >= 2, got {self.beams}")
        if not 0 < self.fov_deg <= 360:
            raise ValueError(f"laser fov_deg must be in (0, 360], got {self.fov_deg}")
        if self.max_range <= 0 or self.noise_std < 0:
            raise ValueError(f"laser max_range must be > 0 and noise_std >= 0, got {self.max_range}, {self.noise_std}")

    @property
    def angles(self) -> np.ndarray:
        """Beam angles relative to the heading, radians, rightmost first."""
        half = np.radians(self.fov_deg) / 2
        return np.linspace(-half, half, self.beams)


@dataclass(frozen=True)
class SonarSpec:
    count: int = 8
    cone_deg: float = 25.0
    rays_per_cone: int = 5
    max_range: float = 1.5
    noise_std: float = option(
        0.01, "sonar-noise", f"sonar noise std, m, 0 .. {MAX_NOISE:g}", minimum=0.0, maximum=MAX_NOISE, metavar="SIGMA"
    )

    def __post_init__(self) -> None:
        if self.count < 1 or self.rays_per_cone < 1:
            raise ValueError(f"sonar count and rays_per_cone must be >= 1, got {self.count}, {self.rays_per_cone}")
        if self.max_range <= 0 or self.noise_std < 0 or not 0 <= self.cone_deg < 360:
            raise ValueError("sonar max_range must be > 0, noise_std >= 0 and cone_deg in [0, 360)")

    @property
    def angles(self) -> np.ndarray:
        """Transducer axes relative to the heading, radians, anticlockwise from straight ahead."""
        return np.arange(self.count) * (2 * np.pi / self.count)

    def ray_angles(self) -> np.ndarray:
        """All rays, (count * rays_per_cone,), grouped by transducer."""
        if self.rays_per_cone == 1:
            spread = np.zeros(1)
        else:
            spread = np.radians(np.linspace(-self.cone_deg / 2, self.cone_deg / 2, self.rays_per_cone))
        return (self.angles[:, None] + spread[None, :]).ravel()


@dataclass(slots=True)
class Readings:
    """One robot's readings at one control step (metres)."""

    laser: np.ndarray  # (beams,)
    sonar: np.ndarray  # (count,)
    laser_angles: np.ndarray  # (beams,), radians relative to the heading
    clearance: float  # exact distance from the body's edge to the nearest obstacle (ground truth, for tests)


class SensorLayout:
    """Precomputed ray layout of laser + sonar, and the cast for either backend."""

    def __init__(self, laser: LaserSpec, sonar: SonarSpec) -> None:
        self.laser = laser
        self.sonar = sonar
        offsets = np.concatenate([laser.angles, sonar.ray_angles()])
        self.offsets = offsets
        self.cos_off = np.cos(offsets)
        self.sin_off = np.sin(offsets)
        self.max_ranges = np.concatenate(
            [np.full(laser.beams, laser.max_range), np.full(sonar.count * sonar.rays_per_cone, sonar.max_range)]
        )
        self.cast_range = float(self.max_ranges.max())
        self.order = np.argsort(offsets, kind="stable")  # the rays by angle, for robot-robot culling
        self.sorted_off = offsets[self.order]
        self.n_rays = offsets.size
        self.laser_angles = laser.angles
        self.laser_angles.flags.writeable = False
        self._noise_std = np.concatenate([np.full(laser.beams, laser.noise_std), np.full(sonar.count, sonar.noise_std)])
        self._reading_max = np.concatenate(
            [np.full(laser.beams, laser.max_range), np.full(sonar.count, sonar.max_range)]
        )
        self._noisy = bool(self._noise_std.any())

    def split(self, ranges: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
        """Turn a raw (N, rays) cast into the readings (N, laser beams + sonars), adding noise when ``rng`` is
        given (:meth:`readings` makes each robot's :class:`Readings` of them)."""
        n = len(ranges)
        out = _k.postprocess(
            ranges,
            self.laser.beams,
            self.sonar.count,
            self.sonar.rays_per_cone,
            self.noise(rng, n),
            self._noise_std,
            self._reading_max,
        )
        return out

    def noise(self, rng: np.random.Generator | None, n: int) -> np.ndarray:
        """Standard normal draws (n, laser beams + sonars) for one sensing of n robots (zeros without noise)."""
        if rng is not None and self._noisy:
            return rng.standard_normal((n, self._noise_std.size))
        return np.zeros((n, self._noise_std.size))

    def sense_planar(
        self, poses: np.ndarray, boxes: np.ndarray, circles: np.ndarray, radius: float, rng, clear_out: np.ndarray
    ) -> np.ndarray:
        """The planar cast, robots blocking each other's rays, noise and all, in one compiled call
        (:func:`~immunav.framework.sim.kernels.sense_planar`): the readings (N, laser beams + sonars), as
        :meth:`split` gives them; each body's clearance goes into ``clear_out``."""
        out = _k.sense_planar(
            poses,
            self.cos_off,
            self.sin_off,
            self.max_ranges,
            boxes,
            circles,
            radius,
            self.sorted_off,
            self.order,
            self.cast_range,
            self.laser.beams,
            self.sonar.count,
            self.sonar.rays_per_cone,
            self.noise(rng, len(poses)),
            self._noise_std,
            self._reading_max,
            clear_out,
        )
        return out

    def readings(self, out: np.ndarray, clearance: np.ndarray) -> list[Readings]:
        """Per-robot :class:`Readings` (views of the rows of ``out``: laser first, then sonar)."""
        nl, angles = self.laser.beams, self.laser_angles
        return [Readings(out[i, :nl], out[i, nl:], angles, c) for i, c in enumerate(clearance.tolist())]

    def cast_pybullet(self, client: int, poses: np.ndarray, height: float, start_radius: float) -> np.ndarray:
        """The same rays with PyBullet's ``rayTestBatch``; rays start just outside the body (``start_radius``)."""
        out = np.empty((len(poses), self.n_rays))
        for i, (x, y, yaw) in enumerate(poses):
            ang = yaw + self.offsets
            c, s = np.cos(ang), np.sin(ang)
            starts = np.stack([x + start_radius * c, y + start_radius * s, np.full_like(c, height)], axis=1)
            ends = np.stack([x + self.cast_range * c, y + self.cast_range * s, np.full_like(c, height)], axis=1)
            hits = p.rayTestBatch(starts.tolist(), ends.tolist(), physicsClientId=client)
            frac = np.array([h[2] if h[0] >= 0 else 1.0 for h in hits])
            out[i] = start_radius + frac * (self.cast_range - start_radius)
        return out
