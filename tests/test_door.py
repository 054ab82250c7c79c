"""Door detection, paper eqs. 3–8, on scans cast in the test against a wall with a gap of known width."""

from __future__ import annotations

import math

import numpy as np
import pytest

from immunav.framework import detect_doors
from immunav.framework.nav.door import (
    DOOR_BIAS_K,
    DOOR_TOL,
    DoorTracker,
    angle_omega,
    angle_phi,
    door_distance,
    door_width,
    heading_deviation,
)

ANGLES = np.radians(np.linspace(-90, 90, 181))


def _scan(pose, gap: float, wall_y: float = 0.5, half_len: float = 0.5, max_range: float = 2.0) -> np.ndarray:
    """Ranges from ``pose`` to a wall along y = wall_y, x in [-half_len, half_len], with a centred gap."""
    x0, y0, yaw = pose
    a = yaw + ANGLES
    c, s = np.cos(a), np.sin(a)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (wall_y - y0) / s
    hx = x0 + t * c
    hit = (t > 0) & (np.abs(hx) <= half_len) & (np.abs(hx) >= gap / 2)
    return np.where(hit, np.minimum(t, max_range), max_range)


def test_formulas_on_a_known_triangle():
    x, y, theta = 0.5, 0.6, math.radians(20)
    d = door_width(x, y, theta)
    assert d == pytest.approx(math.sqrt(x * x + y * y - 2 * x * y * math.cos(theta)))
    h = door_distance(x, y, d)
    # eq. 6 equals eq. 4 with eq. 5's phi (the median of the triangle)
    phi = angle_phi(x, y, d)
    assert h == pytest.approx(math.sqrt(x * x + (d / 2) ** 2 - 2 * x * (d / 2) * math.cos(phi)))
    om = angle_omega(x, h, d)
    assert 0 < om < theta
    assert heading_deviation(0.3, om) == pytest.approx(0.3 - om)


@pytest.mark.parametrize("seed", range(3))
def test_door_width_and_distance_from_random_poses(seed):
    """From 40 poses in region B (a thin wall, laser σ 0.002 m): the door is found from at least 38 (the band
    rejects the rare scan whose two posts both read a full beam's arc long), with h and μ accurate."""
    rng = np.random.default_rng(seed)
    checked = 0
    for _ in range(40):
        pose = (rng.uniform(-0.35, 0.35), rng.uniform(-0.45, 0.2), 0.0)
        centre = np.array([0.0, 0.5])
        bearing = math.atan2(centre[1] - pose[1], centre[0] - pose[0])
        pose = (pose[0], pose[1], bearing + rng.uniform(-0.5, 0.5))
        r = _scan(pose, 0.22) + rng.normal(0, 0.002, ANGLES.size)
        found = detect_doors(r, ANGLES, 0.22)
        if not found:
            continue
        s = found[0]
        true_h = float(np.hypot(*(centre - pose[:2])))
        assert abs(s.d - 0.22 - DOOR_BIAS_K * s.h * math.radians(1)) <= DOOR_TOL  # the acceptance band
        assert abs(s.h - true_h) <= 0.04, (pose, s.h, true_h)
        true_bearing = math.remainder(bearing - pose[2], 2 * math.pi)
        assert abs(s.mu - true_bearing) <= math.radians(5)
        checked += 1
    assert checked >= 38


@pytest.mark.parametrize("gap", [0.08, 0.45])
def test_gaps_much_narrower_or_wider_are_not_doors(gap):
    rng = np.random.default_rng(1)
    for _ in range(30):
        pose = (rng.uniform(-0.3, 0.3), rng.uniform(-0.45, 0.1), math.pi / 2 + rng.uniform(-0.4, 0.4))
        assert detect_doors(_scan(pose, gap), ANGLES, 0.22) == []


def test_tracker_confirms_then_forgets_on_contact():
    tr = DoorTracker(0.22, confirm=3)
    pose = np.array([0.0, 0.0, math.pi / 2])
    r = _scan(pose, 0.22)
    assert tr.update(pose, r, ANGLES, 0.0) is None and tr.update(pose, r, ANGLES, 0.1) is None
    door = tr.update(pose, r, ANGLES, 0.2)
    assert door is not None and abs(door.cy - 0.5) < 0.03 and abs(door.cx) < 0.03 and door.ny > 0.99
    assert tr.update(pose, r, ANGLES, 0.3, new_collision=True) is None


def test_a_door_gone_through_is_not_taken_again_from_the_far_side() -> None:
    import math

    from immunav.framework import LaserSpec, SonarSpec, World, WorldConfig, scenarios
    from immunav.framework.nav.door import DoorTracker

    arena = scenarios().create("one-door-v0").make_arena(np.random.default_rng(0))
    w = World(WorldConfig(laser=LaserSpec(noise_std=0.0), sonar=SonarSpec(noise_std=0.0)))
    tr = DoorTracker()

    def scan(pose):
        w.reset(arena, np.array([pose]), np.random.default_rng(0))
        return w.sense()[0]

    try:
        before = np.array([0.0, 0.2, math.pi / 2])
        for k in range(3):
            rd = scan(before)
            tr.update(before, rd.laser, rd.laser_angles, 0.1 * k)
        assert tr.known
        beyond = np.array([0.0, 0.7, -math.pi / 2])  # through the door, looking back at it
        rd = scan(beyond)
        fresh = DoorTracker()
        for k in range(3):  # a tracker that never went through sees a door here
            fresh.update(beyond, rd.laser, rd.laser_angles, 0.1 * k)
        assert fresh.known
        for k in range(3):
            tr.update(beyond, rd.laser, rd.laser_angles, 1.0 + 0.1 * k)
        assert not tr.known and len(tr.passed) == 1
    finally:
        w.close()


def _acceptance(gap: float, scans: int = 300) -> float:
    """Share of scans, in the real room with the default laser (181 beams, σ 0.005 m) from random poses in region
    B with the door in view, in which a 0.22 m door is recognised in the one-door room whose gap is ``gap``."""
    from immunav.framework import SimConfig, Simulation, WorldConfig, scenarios

    sim = Simulation(
        scenarios().create("one-door-v0", {"door_width": gap}), 1, SimConfig(world=WorldConfig(motion="kinematic"))
    )
    try:
        sim.reset(0)
        rng = np.random.default_rng(1)
        found = seen = 0
        while seen < scans:
            x, y = rng.uniform(-0.42, 0.42), rng.uniform(-0.42, 0.0)
            yaw = math.atan2(0.5 - y, -x) + rng.uniform(-1.2, 1.2)
            posts = [math.remainder(math.atan2(0.5 - y, px - x) - yaw, 2 * math.pi) for px in (-gap / 2, gap / 2)]
            if max(abs(b) for b in posts) > math.radians(88):
                continue  # the laser (±90°) does not see both posts
            rd = sim.place(np.array([[x, y, yaw]]))[0].readings
            seen += 1
            found += any(abs(s.mu - (posts[0] + posts[1]) / 2) < 0.15 for s in detect_doors(rd.laser, rd.laser_angles))
        return found / seen
    finally:
        sim.close()


@pytest.mark.parametrize("gap,accept", [(0.18, False), (0.22, True), (0.26, False)])
def test_the_band_accepts_the_door_and_rejects_gaps_4_cm_off(gap, accept):
    rate = _acceptance(gap)
    assert rate >= 0.99 if accept else rate <= 0.01, rate


def _detect_reference(ranges, angles, width=0.22, tol=DOOR_TOL, bias_k=DOOR_BIAS_K):
    """detect_doors written with the module's pure-Python formulas (eqs. 3, 6, 7, 8), the compiled kernel's spec."""
    from immunav.framework.nav.door import DOOR_JUMP, DOOR_MARGIN
    from immunav.framework.sim.kernels import door_candidates

    step = abs(float(angles[1] - angles[0]))
    out = []
    for i, j in door_candidates(ranges, DOOR_JUMP, DOOR_MARGIN).tolist():
        y, x = float(ranges[i]), float(ranges[j])
        d = door_width(x, y, float(angles[j] - angles[i]))
        h = door_distance(x, y, d)
        if x <= 0 or y <= 0 or h <= 1e-6 or abs(d - width - bias_k * h * step) > tol:
            continue
        om = angle_omega(x, h, d)
        aj, ai = float(angles[j]), float(angles[i])
        left, right = (x * math.cos(aj), x * math.sin(aj)), (y * math.cos(ai), y * math.sin(ai))
        out.append((d, h, om, heading_deviation(aj, om), left, right, j, i))
    return sorted(out, key=lambda s: s[1])


def _to_odom_reference(s, pose):
    """A sighting's posts and centre in the odometry frame, as the tracker computed them in Python."""
    c, sn = math.cos(pose[2]), math.sin(pose[2])
    lx, ly = pose[0] + c * s.left[0] - sn * s.left[1], pose[1] + sn * s.left[0] + c * s.left[1]
    rx, ry = pose[0] + c * s.right[0] - sn * s.right[1], pose[1] + sn * s.right[0] + c * s.right[1]
    return (lx + rx) / 2, (ly + ry) / 2, lx - rx, ly - ry


def test_compiled_sightings_are_bit_identical_to_the_formulas():
    """The compiled kernel (kernels.door_sightings) gives exactly the floats of the pure-Python formulas, over
    2,000 noisy scans of gaps around the door's width from random poses, two doors in some (sorted by h)."""
    from immunav.framework.sim.kernels import door_sightings

    rng = np.random.default_rng(11)
    found = 0
    for _ in range(2000):
        pose = (rng.uniform(-0.3, 0.3), rng.uniform(-0.4, 0.3), rng.uniform(0.6, 2.5))
        r = _scan(pose, rng.uniform(0.18, 0.26), half_len=rng.uniform(0.3, 0.6))
        if rng.random() < 0.3:  # a second gap: the far wall's
            r = np.minimum(r, _scan(pose, 0.22, wall_y=0.9, half_len=0.8))
        r = np.clip(r + rng.normal(0.0, 0.005, r.size), 0.0, 2.0)
        odom = (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-math.pi, math.pi))
        ref = _detect_reference(r, ANGLES)
        got = detect_doors(r, ANGLES, 0.22)
        assert [tuple(s) for s in got] == ref  # exact equality, not approx
        rows = door_sightings(r, ANGLES, 0.22, DOOR_TOL, 0.12, 0.05, DOOR_BIAS_K, *odom).tolist()
        assert [tuple(row[10:14]) for row in rows] == [_to_odom_reference(s, odom) for s in got]
        found += len(got)
    assert found > 1000  # the scans do contain doors


def test_detection_takes_any_sequences_and_refuses_mismatched_lengths():
    """Lists (and float32) give the float64 answer; ranges and angles of different lengths are an error."""
    r = _scan((0.0, -0.2, math.pi / 2), 0.22)
    want = detect_doors(r, ANGLES, 0.22)
    assert want and detect_doors(r.tolist(), ANGLES.tolist(), 0.22) == want
    tracker = DoorTracker()
    tracker.update([0.0, 0.0, 0.0], r.tolist(), ANGLES.tolist(), 0.0)
    assert tracker.last_sighting == want[0]
    with pytest.raises(ValueError, match="one length"):
        detect_doors(r[:-1], ANGLES, 0.22)
