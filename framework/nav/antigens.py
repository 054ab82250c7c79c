"""The paper's 9 antigens (paper §2, table 1; ``docs/paper.md``): situations computed from laser and sonar at every decision.

Each antigen is a flag; several can be present at once. Sectors are of the laser, bearings relative to the
heading (left > 0); "clearance" is a reading minus the body radius (the gap between body and obstacle).

| priority | antigen | present when |
|---|---|---|
| 0 | open space | mean laser reading > ``avtol`` (0.25 m) |
| 1 | target known | the door tracker holds a recognised door |
| 2 | target unknown | it does not |
| 3 | object on the left | least clearance over bearings [+30°, +90°] < d_mro |
| 4 | object in the centre | least clearance over bearings [−30°, +30°] < d_mro |
| 5 | object on the right | least clearance over bearings [−90°, −30°] < d_mro |
| 6 | cluttered | mean laser reading ≤ ``avtol`` |
| 7 | stopped (stuck) | the bumper has touched something for ``stuck_contact_s`` (0.5 s) running, or the robot has been driven for ``stuck_window_s`` (1 s) and its laser scan changed by less than ``stuck_scan_m`` (0.01 m) on average |
| 8 | obstacle behind | least clearance of the sonar transducers facing backwards (135°–225°) < d_mro |

The dominant antigen is the present one of highest priority number: a robot that is stuck must act on that
before it acts on the door.

d_mro, the minimum robot–obstacle distance, is 0.15 m while searching (paper §3); once the door is recognised it
shrinks gradually with the distance to the door, linearly from 0.15 m at ``shrink_from_m`` (0.5 m) to 0.02 m at
``shrink_to_m`` (0.1 m), so that the door frame stops counting as an obstacle as the robot lines up to pass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from ..sim.lazy_kernels import kernels as _k
from ..sim.sensors import Readings, rear_transducers

__all__ = ["Antigen", "AntigenParams", "N_ANTIGENS", "compute_antigens", "d_mro", "dominant", "make_sectors"]


class Antigen(IntEnum):
    OPEN_SPACE = 0
    TARGET_KNOWN = 1
    TARGET_UNKNOWN = 2
    OBJECT_LEFT = 3
    OBJECT_CENTRE = 4
    OBJECT_RIGHT = 5
    CLUTTERED = 6
    STUCK = 7
    OBSTACLE_BEHIND = 8


N_ANTIGENS = len(Antigen)


@dataclass(frozen=True)
class AntigenParams:
    avtol: float = 0.25
    d_mro_search: float = 0.15
    d_mro_min: float = 0.02
    shrink_from_m: float = 0.5
    shrink_to_m: float = 0.1
    side_deg: float = 30.0
    stuck_contact_s: float = 0.5
    stuck_window_s: float = 1.0
    stuck_scan_m: float = 0.01

    def __post_init__(self) -> None:
        if not 0 < self.d_mro_min <= self.d_mro_search:
            raise ValueError(f"need 0 < d_mro_min <= d_mro_search, got {self.d_mro_min}, {self.d_mro_search}")
        if not self.shrink_to_m < self.shrink_from_m:
            raise ValueError("shrink_to_m must be < shrink_from_m")
        if self.avtol <= 0:
            raise ValueError(f"avtol must be > 0, got {self.avtol}")


def d_mro(params: AntigenParams, door_distance: float | None) -> float:
    """The minimum robot–obstacle distance now: fixed while searching, shrinking as the door nears."""
    if door_distance is None:
        return params.d_mro_search
    f = (door_distance - params.shrink_to_m) / (params.shrink_from_m - params.shrink_to_m)
    f = min(1.0, max(0.0, f))
    return params.d_mro_min + f * (params.d_mro_search - params.d_mro_min)


def compute_antigens(
    readings: Readings,
    radius: float,
    params: AntigenParams,
    door_known: bool,
    door_distance: float | None,
    stuck: bool,
    sectors: Sectors | None = None,
) -> np.ndarray:
    """The 9 antigen flags (bool array indexed by :class:`Antigen`).

    ``sectors`` (from :func:`sectors`) saves recomputing the beam ranges of each sector at every call.
    """
    left, centre, right, rear = sectors or make_sectors(readings.laser_angles, readings.sonar.size, params.side_deg)
    lim = d_mro(params, door_distance) + radius
    # One compiled call (framework/kernels.py) for the rules in the table above.
    return _k.antigen_flags(
        readings.laser,
        readings.sonar,
        left.start,
        left.stop,
        centre.start,
        centre.stop,
        right.start,
        right.stop,
        rear,
        lim,
        params.avtol,
        door_known,
        stuck,
    )


def dominant(antigens: np.ndarray) -> int:
    """The present antigen of highest priority (the highest index set)."""
    present = np.flatnonzero(antigens)
    return int(present[-1]) if present.size else int(Antigen.OPEN_SPACE)


Sectors = tuple  # (left slice, centre slice, right slice, rear sonar indices)


def make_sectors(angles: np.ndarray, n_sonar: int, side_deg: float) -> Sectors:
    """Index ranges of the left, centre and right laser sectors and the rear-facing sonar transducers."""
    side = math.radians(side_deg)

    def sector(lo: float, hi: float) -> slice:
        idx = np.flatnonzero((angles >= lo - 1e-9) & (angles <= hi + 1e-9))
        if idx.size == 0:
            raise ValueError(f"the laser has no beam between {math.degrees(lo):.0f}° and {math.degrees(hi):.0f}°")
        return slice(int(idx[0]), int(idx[-1]) + 1)

    rear = rear_transducers(n_sonar)
    if rear.size == 0:
        raise ValueError(f"a sonar ring of {n_sonar} has no transducer facing backwards")
    return sector(side, math.pi / 2), sector(-side, side), sector(-math.pi / 2, -side), rear
