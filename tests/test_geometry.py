"""The paper's enclosure and door, exactly (paper §1.1; docs/paper.md)."""

from __future__ import annotations

import numpy as np
import pytest

from immunav.framework import Arena, Box, Cylinder, Rect, enclosure_walls, scenarios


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


def _box_and_post() -> Arena:
    from immunav.framework import Arena

    return Arena(
        boxes=(Box("block", 0.0, 0.0, 0.2, 0.1),),
        cylinders=(Cylinder("post", 0.6, 0.0, 0.05),),
        start_regions=(Rect(-1, -1, 1, 1),),
    )


def test_clearance_is_signed_and_exact_for_boxes_and_cylinders() -> None:
    a = _box_and_post()
    assert a.clearance(0.0, 0.3) == pytest.approx(0.2)  # above the block
    assert a.clearance(0.4, 0.3) == pytest.approx(np.hypot(0.2, 0.2))  # nearest: the block's corner (0.2, 0.1)
    assert a.clearance(0.0, 0.05) == pytest.approx(-0.05)  # inside: minus the depth to the nearest side
    assert a.clearance(0.6, 0.2) == pytest.approx(0.15)  # the post: centre distance minus its radius
    assert a.clearance(0.6, 0.0) == pytest.approx(-0.05)


def test_clearance_grid_is_the_clearance_at_every_point() -> None:
    from immunav.framework.sim.geometry import clearance_grid

    a = _box_and_post()
    xs, ys = np.linspace(-0.9, 0.9, 13), np.linspace(-0.5, 0.5, 7)
    grid = clearance_grid(a, xs, ys)
    assert grid.shape == (7, 13)
    np.testing.assert_allclose(grid, [[a.clearance(x, y) for x in xs] for y in ys], atol=1e-12)


def test_free_space_connectivity_finds_a_wall_that_cuts_the_room_and_a_gap_that_does_not() -> None:
    from immunav.framework.sim.geometry import unreachable_stages

    walls = enclosure_walls(1.0, 1.0, doors={"north": [(0.0, 0.22)]})
    goal = (Rect(-5.0, 0.52, 5.0, 5.0),)
    open_room = Arena(
        boxes=walls, start_regions=(Rect(-0.5, -0.5, 0.5, 0.0),), goals=goal, bounds=Rect(-0.52, -0.52, 0.52, 1.0)
    )
    assert unreachable_stages(open_room, 0.06) == []
    cut = Box("cut", 0.0, 0.1, 0.5, 0.01)  # wall to wall across the room
    closed = Arena(boxes=(*walls, cut), start_regions=open_room.start_regions, goals=goal, bounds=open_room.bounds)
    [why] = unreachable_stages(closed, 0.06)
    assert "cannot reach goal 0" in why
    gap = tuple(enclosure_walls(1.0, 1.0, doors={"north": [(0.0, 0.22)]}))  # a 0.15 m gap at the east end
    narrow = Arena(
        boxes=(*gap, Box("cut", -0.075, 0.1, 0.425, 0.01)),
        start_regions=open_room.start_regions,
        goals=goal,
        bounds=open_room.bounds,
    )
    assert unreachable_stages(narrow, 0.06) == [] and unreachable_stages(narrow, 0.08) != []  # 0.15 vs 0.16 m


def test_enclosure_walls_split_at_doors_omit_sides_and_carry_a_prefix() -> None:
    walls = enclosure_walls(1.0, 0.8, thickness=0.05, doors={"east": [(0.1, 0.2)]}, prefix="a_", omit=("south",))
    names = sorted(w.name for w in walls)
    assert names == ["a_east_0", "a_east_1", "a_north", "a_west"]
    east = sorted((w for w in walls if w.name.startswith("a_east")), key=lambda w: w.cy)
    assert [w.kind for w in east] == ["door_frame", "door_frame"]
    assert east[1].bounds[1] - east[0].bounds[3] == pytest.approx(0.2)  # the opening
    assert (east[0].bounds[3] + east[1].bounds[1]) / 2 == pytest.approx(0.1)  # at its offset
    assert east[0].cx == pytest.approx(0.5 + 0.025)  # the wall stands outside the 1 m inside


def test_rect_and_arena_refuse_what_cannot_be() -> None:
    r = Rect(0.0, 0.0, 1.0, 0.5)
    assert r.contains_disc(0.5, 0.25, 0.2) and not r.contains_disc(0.5, 0.25, 0.3) and r.contains(1.0, 0.5)
    with pytest.raises(ValueError, match="xmin < xmax"):
        Rect(1.0, 0.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="unique"):
        Arena(boxes=(Box("a", 0, 0, 1, 1), Box("a", 2, 2, 1, 1)), start_regions=(r,))
    with pytest.raises(ValueError, match="start region"):
        Arena(boxes=(Box("a", 0, 0, 1, 1),))
