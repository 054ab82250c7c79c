"""The 9 antigens' rules and d_mro's shrinking (paper §2, §3; docs/paper.md)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from immunav.framework import Antigen, AntigenParams, Readings, compute_antigens
from immunav.framework.nav.antigens import d_mro, dominant

ANGLES = np.radians(np.linspace(-90, 90, 181))
R = 0.06
P = AntigenParams()


def _readings(laser=1.0, sonar=1.0, **sectors):
    las = np.full(181, laser, dtype=float)
    deg = np.degrees(ANGLES)
    for _name, (lo, hi, v) in sectors.items():
        las[(deg >= lo) & (deg <= hi)] = v
    son = np.full(8, sonar, dtype=float) if np.isscalar(sonar) else np.asarray(sonar, dtype=float)
    return Readings(las, son, ANGLES, 1.0)


def _present(rd, known=False, dist=None, stuck=False):
    return {Antigen(k) for k in np.flatnonzero(compute_antigens(rd, R, P, known, dist, stuck))}


def test_open_room_without_door():
    assert _present(_readings()) == {Antigen.OPEN_SPACE, Antigen.TARGET_UNKNOWN}


@pytest.mark.parametrize(
    "lo, hi, flag", [(40, 60, Antigen.OBJECT_LEFT), (-10, 10, Antigen.OBJECT_CENTRE), (-60, -40, Antigen.OBJECT_RIGHT)]
)
def test_object_sectors(lo, hi, flag):
    near = R + 0.1  # clearance 0.1 < d_mro 0.15
    assert flag in _present(_readings(s=(lo, hi, near)))
    far = R + 0.2
    assert flag not in _present(_readings(s=(lo, hi, far)))


def test_cluttered_stuck_and_behind():
    a = _present(_readings(laser=0.2, sonar=[1, 1, 1, 0.1, 0.1, 0.1, 1, 1]), known=True, dist=0.8, stuck=True)
    assert {Antigen.CLUTTERED, Antigen.TARGET_KNOWN, Antigen.STUCK, Antigen.OBSTACLE_BEHIND} <= a
    assert Antigen.OPEN_SPACE not in a and Antigen.TARGET_UNKNOWN not in a
    flags = compute_antigens(_readings(laser=0.2), R, P, True, 0.8, True)
    assert dominant(flags) == Antigen.STUCK


def test_d_mro_is_fixed_while_searching_and_shrinks_towards_the_door():
    assert d_mro(P, None) == 0.15 and d_mro(P, 2.0) == 0.15
    assert d_mro(P, 0.05) == pytest.approx(0.02)
    values = [d_mro(P, x) for x in np.linspace(0.5, 0.1, 9)]
    assert all(a > b for a, b in itertools.pairwise(values))
    # a door post at 0.10 m clearance counts as an obstacle far from the door but not next to it
    rd = _readings(s=(-10, 10, R + 0.10))
    assert Antigen.OBJECT_CENTRE in _present(rd, known=True, dist=0.6)
    assert Antigen.OBJECT_CENTRE not in _present(rd, known=True, dist=0.15)
    with pytest.raises(ValueError, match="d_mro_min"):
        AntigenParams(d_mro_min=0.2)
