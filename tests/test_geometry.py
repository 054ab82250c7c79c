"""The paper's enclosure and door, exactly (paper §1.1; docs/paper.md)."""

from __future__ import annotations

import numpy as np
import pytest

from immunav.framework import Box, Rect, enclosure_walls, scenarios


@pytest.fixture
def arena():
    return scenarios().create("one-door-v0").make_arena(np.random.default_rng(0))


def test_enclosure_is_one_metre_square_inside_with_half_metre_walls(arena) -> None:
    b = arena.box_arrays()
    inner_x = (b[b[:, 2] <= -0.5 + 1e-9][:, 2].max(), b[b[:, 0] >= 0.5 - 1e-9][:, 0].min())
    inner_y = (b[b[:, 3] <= -0.5 + 1e-9][:, 3].max(), b[b[:, 1] >= 0.5 - 1e-9][:, 1].min())
    assert inner_x == pytest.approx((-0.5, 0.5)) and inner_y == pytest.approx((-0.5, 0.5))
    assert all(box.height == 0.5 for box in arena.boxes)


def test_one_door_of_0_22_m_in_the_north_wall(arena) -> None:
    north = sorted((bx for bx in arena.boxes if bx.cy > 0.5), key=lambda bx: bx.cx)
    assert len(north) == 2 and all(bx.kind == "door_frame" for bx in north)
    gap = north[1].bounds[0] - north[0].bounds[2]
    assert gap == pytest.approx(0.22)
    assert (north[0].bounds[2] + north[1].bounds[0]) / 2 == pytest.approx(0.0)
    assert arena.doors[0][2] == pytest.approx(0.22)


def test_start_region_is_the_half_away_from_the_door_and_goal_beyond_it(arena) -> None:
    (region,) = arena.start_regions
    assert (region.ymin, region.ymax) == (-0.5, 0.0)
    (goal,) = arena.goals
    assert goal.ymin == pytest.approx(0.52)  # the wall's outer face
    assert goal.contains_disc(0.0, 0.52 + 0.061, 0.06) and not goal.contains_disc(0.0, 0.57, 0.06)


def test_starts_are_in_region_b_clear_of_walls_any_heading() -> None:
    sc = scenarios().create("one-door-v0")
    arena = sc.make_arena(np.random.default_rng(0))
    poses = np.array([sc.starts(arena, np.random.default_rng(s), 1, 0.06)[0] for s in range(200)])
    assert (poses[:, 1] <= 0).all() and (np.abs(poses[:, :2]) <= 0.5 - 0.06).all()
    assert min(arena.clearance(x, y) for x, y, _ in poses) >= 0.06 + sc.start_clearance - 1e-9
    assert poses[:, 2].min() < -2.5 and poses[:, 2].max() > 2.5


def test_clearance_of_a_point() -> None:
    walls = enclosure_walls(1.0, 1.0)
    from immunav.framework import Arena

    a = Arena(boxes=walls, start_regions=(Rect(-0.5, -0.5, 0.5, 0.5),))
    assert a.clearance(0.0, 0.0) == pytest.approx(0.5)
    assert a.clearance(0.4, 0.1) == pytest.approx(0.1)


def test_bad_geometry_is_refused_with_the_reason() -> None:
    with pytest.raises(ValueError, match="does not fit"):
        enclosure_walls(1.0, 1.0, doors={"north": [(0.45, 0.22)]})
    with pytest.raises(ValueError, match="unknown wall side"):
        enclosure_walls(1.0, 1.0, doors={"up": [(0.0, 0.22)]})
    with pytest.raises(ValueError, match="must be > 0"):
        Box("b", 0, 0, 0.0, 1.0)
