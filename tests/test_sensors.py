"""Laser and sonar against hand-computed distances, and the planar caster against PyBullet's rays."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from immunav.framework import LaserSpec, SonarSpec, World, WorldConfig, scenarios

QUIET = WorldConfig(laser=LaserSpec(noise_std=0.0), sonar=SonarSpec(noise_std=0.0), wheel_noise=0.0)


@pytest.fixture(scope="module")
def arena():
    return scenarios().create("one-door-v0").make_arena(np.random.default_rng(0))


def _readings(arena, pose, config=QUIET):
    w = World(config)
    try:
        w.reset(arena, np.array([pose]), np.random.default_rng(0))
        return w.sense()[0]
    finally:
        w.close()


def test_laser_against_hand_computed_distances(arena) -> None:
    rd = _readings(arena, (0.2, -0.1, 0.0))  # facing east
    ang = rd.laser_angles
    ahead = int(np.argmin(np.abs(ang)))
    left = int(np.argmin(np.abs(ang - math.pi / 2)))
    right = int(np.argmin(np.abs(ang + math.pi / 2)))
    assert rd.laser[ahead] == pytest.approx(0.3, abs=1e-9)  # east wall inner face at x = 0.5
    assert rd.laser[left] == pytest.approx(0.6, abs=1e-9)  # north wall at y = 0.5
    assert rd.laser[right] == pytest.approx(0.4, abs=1e-9)  # south wall at y = -0.5
    k = int(np.argmin(np.abs(ang - math.radians(30))))
    assert rd.laser[k] == pytest.approx(0.3 / math.cos(ang[k]), abs=1e-9)


def test_beams_through_the_door_read_max_range(arena) -> None:
    rd = _readings(arena, (0.0, 0.0, math.pi / 2))
    assert rd.laser[90] == pytest.approx(LaserSpec().max_range)
    assert len(rd.laser) == 181 and len(rd.sonar) == 8


def test_sonar_reads_nearest_echo_in_its_cone(arena) -> None:
    rd = _readings(arena, (0.2, -0.1, 0.0))
    # transducer 4 faces west: the west wall is 0.7 m away, the nearest ray of a 25° cone hits at 0.7.
    assert rd.sonar[4] == pytest.approx(0.7, abs=1e-9)
    # transducer 1 faces north-east (45°): its cone's nearest echo is the east wall, 0.3 / cos(45° - 12.5°).
    assert rd.sonar[1] == pytest.approx(0.3 / math.cos(math.radians(45 - 12.5)), abs=1e-9)


def test_noise_has_the_configured_spread(arena) -> None:
    cfg = replace(QUIET, laser=LaserSpec(noise_std=0.02))
    w = World(cfg)
    try:
        w.reset(arena, np.array([(0.2, -0.1, 0.0)]), np.random.default_rng(3))
        clean = _readings(arena, (0.2, -0.1, 0.0)).laser
        inside = clean < 1.9  # away from the max-range clip
        errs = np.concatenate([(w.sense()[0].laser - clean)[inside] for _ in range(50)])
        assert abs(errs.mean()) < 0.002 and errs.std() == pytest.approx(0.02, rel=0.1)
    finally:
        w.close()


def _near_a_corner(arena, pose, angles, reach, within=1e-3) -> np.ndarray:
    """For each ray: does it pass within ``within`` of a box corner before ``reach`` (+ within)?"""
    corners = np.array([(x, y) for b in arena.boxes for x in b.bounds[0::2] for y in b.bounds[1::2]])
    d = np.stack([np.cos(pose[2] + angles), np.sin(pose[2] + angles)], axis=1)
    rel = corners - pose[:2]
    along = d @ rel.T
    perp = np.abs(d[:, 0:1] * rel[:, 1] - d[:, 1:2] * rel[:, 0])
    return ((perp < within) & (along > 0) & (along < reach[:, None] + within)).any(axis=1)


def test_planar_caster_agrees_with_pybullet_rays_within_1_mm(arena) -> None:
    """Every laser and sonar ray, cast both ways from random poses, noise off.

    PyBullet's box faces sit ~0.7 mm out (its collision margin), so a ray meeting a face at a grazing angle can
    hit a few mm earlier along the ray. So: ranges agree within 1 mm for 99 % of rays, and every PyBullet hit
    lies within 1 mm of the exact surface.
    """
    from immunav.framework.sim import kernels
    from immunav.framework.sim.sensors import SensorLayout

    lay = SensorLayout(LaserSpec(), SonarSpec())
    w = World(QUIET)
    rng = np.random.default_rng(7)
    diffs, off_surface = [], []
    try:
        boxes, circles = arena.box_arrays(), arena.circle_arrays()
        for _ in range(40):
            pose = np.array([(rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4), rng.uniform(-math.pi, math.pi))])
            w.reset(arena, pose, np.random.default_rng(0))  # the robot's own body stands at the pose
            planar = kernels.cast_rays(pose, lay.cos_off, lay.sin_off, lay.max_ranges, boxes, circles, 0.06, False)[0]
            pyb = np.minimum(lay.cast_pybullet(w.client, pose, 0.08, 0.061)[0], lay.max_ranges)
            hit_p, hit_b = planar < lay.max_ranges, pyb < lay.max_ranges - 1e-9
            # Hit or miss may differ only for a ray that grazes a box corner (within 1 mm of it).
            differ = (hit_p != hit_b) & (np.minimum(planar, pyb) < lay.max_ranges - 1e-3)
            assert _near_a_corner(arena, pose[0], lay.offsets[differ], np.minimum(planar, pyb)[differ]).all()
            diffs.append(np.abs(planar - pyb))
            ang = pose[0, 2] + lay.offsets[hit_b]
            pts = pose[0, :2] + pyb[hit_b, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
            off_surface += [abs(arena.clearance(x, y)) for x, y in pts]
    finally:
        w.close()
    d = np.concatenate(diffs)
    assert np.mean(d < 1e-3) >= 0.99, f"only {np.mean(d < 1e-3):.3%} of rays within 1 mm"
    assert max(off_surface) < 1e-3


def test_robots_see_each_other(arena) -> None:
    w = World(QUIET, n_robots=2)
    try:
        w.reset(arena, np.array([(-0.2, -0.2, 0.0), (0.1, -0.2, math.pi)]), np.random.default_rng(0))
        a, b = w.sense()
        assert a.laser[90] == pytest.approx(0.3 - 0.06, abs=1e-9)
        assert b.laser[90] == pytest.approx(0.3 - 0.06, abs=1e-9)
    finally:
        w.close()
