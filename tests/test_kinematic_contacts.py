"""Kinematic motion finds contacts in the plane: the same overlaps PyBullet reports for the same bodies."""

from __future__ import annotations

import numpy as np
import pytest

from immunav.framework import Behaviour, SimConfig, Simulation, WorldConfig, scenarios
from immunav.framework.sim.lazy_kernels import kernels as k
from immunav.framework.sim.quiet import pybullet as p

MARGIN = 1e-3  # m: poses this close to touching are left out (PyBullet's own tolerances, not the geometry)


def _pybullet_overlaps(world, i: int) -> set[str]:
    """Names of the elements robot i's PyBullet body penetrates (the query kinematic motion made before)."""
    cid, bid, built = world.client, world.body(i), world._built
    world.sync_bodies()
    lo, hi = p.getAABB(bid, physicsClientId=cid)
    out = set()
    for other, _ in p.getOverlappingObjects(lo, hi, physicsClientId=cid) or ():
        if other in (bid, built.floor):
            continue
        if any(pt[8] < 0.0 for pt in p.getClosestPoints(bid, other, 0.0, physicsClientId=cid)):
            out.add(built.names[other])
    return out


@pytest.mark.parametrize("scenario", ["one-door-v0", "cluttered-v0"])
def test_planar_overlaps_are_pybullets(scenario) -> None:
    """Random poses of 3 robots, many of them touching walls, cylinders or each other: the planar test and
    PyBullet name the same elements, and the contact points lie on those elements."""
    sim = Simulation(scenarios().create(scenario), 3, SimConfig(world=WorldConfig(motion="kinematic")))
    rng = np.random.default_rng(1000)
    try:
        sim.reset(1000)
        w = sim.world
        b = w.arena.bounds
        rad = w.config.robot.radius
        checked = touching = 0
        for _ in range(300):
            poses = np.column_stack(
                [rng.uniform(b.xmin, b.xmax, 3), rng.uniform(b.ymin, b.ymax, 3), rng.uniform(-np.pi, np.pi, 3)]
            )
            w._poses[:] = poses
            w._stale.update(range(3))
            buf = np.zeros((len(w._boxes) + len(w._circles) + 3, 4))
            n = k.disc_overlaps(*poses[0, :2], rad, w._boxes, w._circles, w._poses, w._active_mask, 0, buf)
            gaps = [k.static_clearance(*poses[0, :2], w._boxes, w._circles, rad)]
            gaps += [float(np.hypot(*(poses[0, :2] - poses[j, :2]))) - 2 * rad for j in (1, 2)]
            if min(abs(g) for g in gaps) < MARGIN:
                continue
            planar = {w._element_names[int(kind)][int(j)] for kind, j, _, _ in buf[:n]}
            assert planar == _pybullet_overlaps(w, 0)
            for kind, j, x, y in buf[:n]:
                if kind == 0:  # on the box's boundary
                    x0, y0, x1, y1 = w._boxes[int(j)]
                    assert x0 - 1e-12 <= x <= x1 + 1e-12 and y0 - 1e-12 <= y <= y1 + 1e-12
            checked += 1
            touching += bool(planar)
        assert checked > 200 and touching > 20
    finally:
        sim.close()


def test_a_robot_driving_into_another_stops_and_records_it() -> None:
    sim = Simulation(scenarios().create("one-door-v0"), 2, SimConfig(world=WorldConfig(motion="kinematic")))
    try:
        sim.reset(0)
        sim.place(np.array([(-0.2, -0.2, 0.0), (0.0, -0.2, 0.0)]))
        for _ in range(30):
            sim.step(behaviours={0: Behaviour.FORWARD})  # robot 1, given nothing, stands still
        w = sim.world
        gap = float(np.hypot(*(w.robots[0].pose[:2] - w.robots[1].pose[:2]))) - 2 * w.config.robot.radius
        assert 0.0 <= gap < 0.02
        assert [c.other for c in w.robots[0].collisions] == ["robot_1"]
    finally:
        sim.close()
