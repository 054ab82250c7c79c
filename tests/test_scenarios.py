"""Scenario variants: one-door-v0 is exactly the paper's; the variants have what they promise; cluttered-v0 never
blocks every route (proved by flood fill on every seed tried); and every registered scenario is solvable by a
built-in arbiter."""

from __future__ import annotations

import numpy as np
import pytest

from immunav.framework import (
    Arena,
    Box,
    Rect,
    RobotSpec,
    ScenarioError,
    SimConfig,
    WorldConfig,
    arbiters,
    enclosure_walls,
    run_episode,
    scenarios,
)
from immunav.framework.sim.geometry import unreachable_stages

R = RobotSpec().radius


def arena_of(name: str, seed: int = 0, **opts) -> Arena:
    return scenarios().create(name, opts).make_arena(np.random.default_rng(seed))


def test_one_door_is_exactly_the_papers_enclosure():
    scen = scenarios().create("one-door-v0")
    a = scen.make_arena(np.random.default_rng(0))
    assert (scen.time_limit, scen.door_width) == (1000.0, 0.22)
    assert all(b.height == 0.5 and min(b.hx, b.hy) == pytest.approx(0.01) for b in a.boxes)
    by = {b.name: b for b in a.boxes}
    # inside 1 m x 1 m: the walls' inner faces are at +-0.5
    assert by["west"].bounds[2] == pytest.approx(-0.5) and by["east"].bounds[0] == pytest.approx(0.5)
    assert by["south"].bounds[3] == pytest.approx(-0.5)
    assert by["north_0"].bounds[1] == pytest.approx(0.5) and by["north_1"].bounds[1] == pytest.approx(0.5)
    # one door 0.22 m wide in the middle of the north wall, framed by the two north pieces
    north = sorted((b for b in a.boxes if b.name.startswith("north")), key=lambda b: b.cx)
    assert len(north) == 2 and {b.kind for b in north} == {"door_frame"}
    assert north[1].bounds[0] - north[0].bounds[2] == pytest.approx(0.22)
    assert (north[0].bounds[2] + north[1].bounds[0]) / 2 == pytest.approx(0.0)
    assert a.doors == ((0.0, 0.51, 0.22, pytest.approx(np.pi / 2)),)
    assert len(a.boxes) == 5 and not a.cylinders  # four walls, one split by the door; nothing beyond it
    assert a.start_regions == (Rect(-0.5, -0.5, 0.5, 0.0),)  # region B: the half away from the door
    assert a.goals[0].ymin == pytest.approx(0.52)  # passed: whole body beyond the wall's outer face


def _something_beyond(a: Arena, door: int, within: float) -> bool:
    """Whether a box lies straight beyond the door (the way beams through it go), within ``within`` metres."""
    x, y, _w, _yaw = a.doors[door]
    return any(b.bounds[0] <= x <= b.bounds[2] and y + 0.02 < b.bounds[1] <= y + within for b in a.boxes)


@pytest.mark.parametrize("name, door", [("two-door-v0", 0), ("two-door-v0", 1), ("two-room-v0", 0), ("arena-v0", 0)])
def test_variants_put_something_beyond_the_door(name, door):
    assert _something_beyond(arena_of(name), door, within=1.1)


def test_one_door_has_nothing_beyond_its_door():
    assert not _something_beyond(arena_of("one-door-v0"), 0, within=10.0)


def test_two_door_has_two_doors_of_the_papers_width():
    a = arena_of("two-door-v0")
    assert [(x, w) for x, _y, w, _ in a.doors] == [(-0.25, 0.22), (0.25, 0.22)]
    assert len(a.goals) == 1


def test_two_room_goals_are_the_second_room_then_beyond_it():
    a = arena_of("two-room-v0")
    assert len(a.goals) == 2 and len(a.doors) == 2
    first, second = a.goals
    assert first.ymin == pytest.approx(a.doors[0][1] + 0.01) and first.ymax == pytest.approx(a.doors[1][1] - 0.01)
    assert second.ymin == pytest.approx(a.doors[1][1] + 0.01)
    assert a.doors[0][0] != a.doors[1][0]  # the second door is not straight through the first


def test_arena_holds_sixteen_robots():
    scen = scenarios().create("arena-v0")
    a = scen.make_arena(np.random.default_rng(0))
    assert scen.max_robots >= 16
    poses = scen.starts(a, np.random.default_rng(3), 16, R)
    d = np.hypot(*(poses[:, None, :2] - poses[None, :, :2]).transpose(2, 0, 1))
    assert (d[~np.eye(16, dtype=bool)] >= 2 * R).all()
    with pytest.raises(ScenarioError, match="at most 16"):
        scen.starts(a, np.random.default_rng(3), 17, R)


# ---------------------------------------------------------------------------------------------- cluttered
def test_cluttered_never_blocks_every_route_to_the_door():
    """For each of 100 seeds the layout is re-checked here, independently of the generator's own check."""
    scen = scenarios().create("cluttered-v0")
    layouts = set()
    for seed in range(100):
        a = scen.make_arena(np.random.default_rng(seed))
        obstacles = [b for b in a.boxes if b.kind == "obstacle"] + list(a.cylinders)
        assert len(obstacles) == 3
        assert unreachable_stages(a, R, start_clearance=scen.start_clearance) == [], seed
        for o in obstacles:
            assert np.hypot(o.cx - 0.0, o.cy - 0.5) >= 0.3 and abs(o.cx) < 0.5 and abs(o.cy) < 0.5
        layouts.add(tuple(round(o.cx, 6) for o in obstacles))
        assert a == scen.make_arena(np.random.default_rng(seed))  # one seed, one layout
    assert len(layouts) == 100


def test_cluttered_rejects_layouts_that_block_and_says_so_when_none_is_left():
    # a dense room: many layouts are rejected, the ones handed out are all still connected
    dense = scenarios().create("cluttered-v0", {"obstacles": "14", "min_size": "0.1", "max_size": "0.16"})
    kept = 0
    for seed in range(10):
        try:
            a = dense.make_arena(np.random.default_rng(seed))
        except ScenarioError as exc:
            assert "no layout of 14 obstacles" in str(exc)
            continue
        kept += 1
        assert unreachable_stages(a, R, start_clearance=dense.start_clearance) == []
    assert kept > 0
    impossible = scenarios().create(
        "cluttered-v0", {"obstacles": "60", "min_size": "0.15", "max_size": "0.2", "max_tries": "3"}
    )
    with pytest.raises(ScenarioError, match="no layout of 60 obstacles out of 3 leaves a route to the door"):
        impossible.make_arena(np.random.default_rng(0))


@pytest.mark.parametrize("gap, open_", [(2 * R + 0.03, True), (2 * R - 0.005, False)], ids=["wide", "narrow"])
def test_flood_fill_finds_a_gap_only_if_the_body_fits(gap, open_):
    walls = enclosure_walls(1.0, 1.0, doors={"north": [(0.0, 0.22)]})
    # a wall across the room with one gap of the given width
    left, right = -0.5, 0.5
    barrier = (
        Box("bar_l", (left + (-gap / 2)) / 2, 0.2, ((-gap / 2) - left) / 2, 0.01),
        Box("bar_r", ((gap / 2) + right) / 2, 0.2, (right - gap / 2) / 2, 0.01),
    )
    a = Arena(
        boxes=walls + barrier,
        start_regions=(Rect(-0.5, -0.5, 0.5, 0.0),),
        goals=(Rect(-10, 0.52, 10, 10),),
        doors=((0.0, 0.51, 0.22, np.pi / 2),),
        bounds=Rect(-0.52, -0.52, 0.52, 1.02),
    )
    assert (unreachable_stages(a, R) == []) is open_


# ---------------------------------------------------------------------------------------------- solvability
@pytest.mark.parametrize("scenario_id", scenarios().ids())
def test_every_scenario_is_solved_by_the_subsumption_arbiter(scenario_id):
    """Kinematic motion, 3 seeds, 200 s each at most: the built-in subsumption arbiter over the assisted behaviours
    (whose search and reach target are planners) passes every one, so every scenario can be solved."""
    scen = scenarios().create(scenario_id)
    cfg = SimConfig(world=WorldConfig(motion="kinematic"), time_limit=200.0, behaviour_set="assisted")
    for seed in range(3):
        m = run_episode(scen, arbiters().create("subsumption-v0"), seed, cfg).metrics
        assert m.passed, f"{scenario_id} seed {seed}: not passed in 200 s ({m})"


def test_swarm_holds_64_robots_that_see_each_other_and_pass_through_any_door():
    from dataclasses import replace

    from immunav.framework import SimConfig, Simulation, WorldConfig

    sc = scenarios().create("swarm-v0")
    assert sc.max_robots == 64 and len(sc.make_arena(np.random.default_rng(0)).doors) == 3
    world = WorldConfig()
    quiet = replace(world, motion="kinematic", laser=replace(world.laser, noise_std=0.0))
    cfg = SimConfig(world=quiet, time_limit=30.0)
    with Simulation(sc, 64, cfg) as sim, Simulation(sc, 1, cfg) as alone:
        obs = sim.reset(0)
        poses = np.array([r.pose for r in sim.world.robots])
        gaps = np.hypot(*(poses[:, None, :2] - poses[None, :, :2]).transpose(2, 0, 1)) + np.eye(64)
        assert gaps.min() >= 2 * 0.06 + sc.start_clearance - 1e-9  # every start clear of every other robot
        alone.reset(0)
        shorter = 0
        for i in range(16):  # each robot's laser, with and without the others in the room
            walls_only = alone.place(poses[i : i + 1])[0].readings.laser
            with_others = obs[i].readings.laser
            assert (with_others <= walls_only + 1e-12).all()  # other robots can only shorten a beam
            shorter += int((with_others < walls_only - 1e-6).sum())
        assert shorter > 100
    for x in (-0.75, 0.0, 0.75):  # a robot driven straight north through each door passes
        with Simulation(sc, 1, cfg) as sim:
            sim.reset(0)
            sim.place(np.array([[x, 1.2, np.pi / 2]]))
            while not sim.done():
                sim.step(wheels={0: np.array([8.0, 8.0])})
            assert sim.passed(0), x


def test_a_larger_swarm_enclosure_holds_256_robots_started_clear_of_each_other_and_refuses_257():
    from immunav.framework import ScenarioError, SimConfig, Simulation, WorldConfig

    sc = scenarios().create("swarm-v0", {"width": 6, "depth": 6, "doors": 8})
    assert sc.max_robots == 256 and scenarios().create("swarm-v0", {"width": 2, "depth": 2}).max_robots == 28
    cfg = SimConfig(world=WorldConfig(motion="kinematic"), time_limit=1.0)
    with Simulation(sc, 256, cfg) as sim:
        sim.reset(3)
        poses = np.array([r.pose for r in sim.world.robots])
        gaps = np.hypot(*(poses[:, None, :2] - poses[None, :, :2]).transpose(2, 0, 1)) + np.eye(256)
        assert gaps.min() >= 2 * 0.06 + sc.start_clearance - 1e-9
        while not sim.done():
            sim.step(behaviours={i: 0 for i in sim.active()})
        assert sim.time == pytest.approx(1.0)
    with pytest.raises(ScenarioError, match="at most 256"):
        Simulation(sc, 257, cfg)


@pytest.mark.parametrize("name", ["random-room-v0", "maze-v0"])
def test_procedural_families_are_deterministic_per_seed_and_always_solvable(name):
    from immunav.framework import RobotSpec
    from immunav.framework.sim.geometry import unreachable_stages

    sc = scenarios().create(name)
    radius = RobotSpec().radius
    arenas = [sc.make_arena(np.random.default_rng(s)) for s in range(200)]
    assert sc.make_arena(np.random.default_rng(17)) == arenas[17]  # one seed, one layout
    assert len(set(arenas)) > (150 if name == "random-room-v0" else 20)  # the seeds draw different layouts
    for s, arena in enumerate(arenas):
        assert not unreachable_stages(arena, radius, start_clearance=sc.start_clearance), (name, s)
        assert all(w >= 2 * radius + 0.02 for *_, w, _yaw in arena.doors), (name, s)
    if name == "random-room-v0":
        c = sc.config
        sides = {round(arena.doors[0][3], 3) for arena in arenas}
        assert len(sides) == 4  # doors in all four walls
        obstacles = [sum(b.kind == "obstacle" for b in a.boxes) + len(a.cylinders) for a in arenas]
        assert min(obstacles) == 0 and max(obstacles) == c.max_obstacles
        widths = [a.bounds.xmax - a.bounds.xmin for a in arenas]
        assert min(widths) >= c.min_side and max(widths) <= c.max_side + 0.6  # inside plus walls and the goal strip


def test_a_robot_passes_a_maze_by_its_exit():
    """Scripted through the drawn passages: the goal is reached through the exit only."""
    from immunav.framework import SimConfig, Simulation

    sc = scenarios().create("maze-v0")
    with Simulation(sc, 1, SimConfig(time_limit=20.0)) as sim:
        sim.reset(0)
        x, y, width, _ = sim.arena.doors[0]
        assert width == pytest.approx(0.22) and y > 0.7  # the exit is in the north wall
        sim.place(np.array([[x, y - 0.15, np.pi / 2]]))  # in the top-row cell below the exit, facing it
        while not sim.done():
            sim.step(wheels={0: np.array([8.0, 8.0])})
        assert sim.passed(0)
