"""Scenario files: every built-in shipped as a file builds the same arena as its plugin, the examples load and
are passable, a file's id carries its content hash (into bench rows), and every mistake is one line naming the
file and the key path, exit code 2."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from immunav.framework import ConfigError, scenarios
from immunav.framework.batch import plan_jobs, run_job
from immunav.framework.cli import main
from immunav.framework.plugins.scenario import impassable
from immunav.framework.plugins.scenario_file import (
    ScenarioFileError,
    arena_differences,
    load_scenario_file,
    scenario_from_text,
)

ROOT = Path(__file__).resolve().parents[1]
BUILT_IN = sorted((ROOT / "scenarios" / "files").glob("*.yaml"))
EXAMPLES = sorted((ROOT / "examples" / "scenarios").glob("*.yaml"))
PAPER = (ROOT / "scenarios" / "files" / "one-door-v0.yaml").read_text()


def test_every_fixed_built_in_is_shipped_as_a_file():
    procedural = {"cluttered-v0", "random-room-v0", "maze-v0"}  # their layouts are drawn from the seed
    assert {p.stem for p in BUILT_IN} == set(scenarios().ids()) - procedural


@pytest.mark.parametrize("path", BUILT_IN, ids=lambda p: p.stem)
def test_the_file_and_the_plugin_build_the_same_arena(path):
    from_file = scenarios().create(str(path))
    plugin = scenarios().create(path.stem)
    for seed in (0, 1):
        rng = np.random.default_rng(seed)
        assert arena_differences(from_file.make_arena(rng), plugin.make_arena(np.random.default_rng(seed))) == []
    for attr in ("door_width", "time_limit", "max_robots", "description"):
        assert getattr(from_file, attr) == getattr(plugin, attr), attr


def test_arena_differences_sees_a_moved_wall():
    a = scenarios().create("one-door-v0").make_arena(np.random.default_rng(0))
    b = scenarios().create("one-door-v0", {"door_offset": "0.01"}).make_arena(np.random.default_rng(0))
    assert any("north_0" in d for d in arena_differences(a, b)) and any("doors" in d for d in arena_differences(a, b))


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_every_example_loads_and_every_start_reaches_the_goal(path):
    scen = load_scenario_file(path)
    assert impassable(scen.make_arena(np.random.default_rng(0)), 0.06, start_clearance=0.03) == []
    assert scen.id.startswith(f"{path.stem}@") and scen.door_width == 0.22


def test_the_examples_are_the_five_example_rooms():
    assert {p.stem for p in EXAMPLES} >= {"paper-room", "l-room", "corridor-two-doors", "u-dead-end", "corner-jambs"}


def test_round_trip_id_hash_and_rebuilding_from_the_text(tmp_path):
    path = tmp_path / "room.yaml"
    path.write_text(PAPER)
    scen = scenarios().create(str(path))
    assert scen.id == scenarios().resolve(str(path)) and scen.id.split("@")[0] == "one-door"
    again = scenarios().create(scen.id, {"source": PAPER})  # what a worker does with a bench row
    assert arena_differences(again.make_arena(None), scen.make_arena(None)) == [] and again.id == scen.id
    path.write_text(PAPER.replace("time_limit: 1000", "time_limit: 500"))
    changed = scenarios().create(str(path))
    assert changed.id != scen.id and changed.time_limit == 500.0
    with pytest.raises(ScenarioFileError, match=f"hashes to {changed.id[-12:]}, not {scen.id[-12:]}"):
        scenarios().create(scen.id, {"source": path.read_text()})
    with pytest.raises(ScenarioFileError, match="takes no options"):
        scenarios().create(str(path), {"door_width": "0.3"})


def test_bench_rows_carry_the_files_id_and_hash_and_a_changed_file_is_another_configuration(tmp_path):
    path = tmp_path / "room.yaml"
    path.write_text(PAPER)
    [job, plugin_job] = plan_jobs(["subsumption"], [str(path), "one-door-v0"], [0])
    assert job.config["scenario"] == scenarios().create(str(path)).id and job.label[1] == job.config["scenario"]
    assert job.config["scenario_options"] == {"source": PAPER}
    path.write_text(PAPER + "# a comment changes the hash\n")
    [job2] = plan_jobs(["subsumption"], [str(path)], [0])
    assert job2.config_key != job.config_key and job2.config["scenario"] != job.config["scenario"]
    path.unlink()  # the row is self-contained: the file is not needed to run it
    out = run_job(job.to_dict(), reuse=False)["metrics"]
    ref = run_job(plugin_job.to_dict(), reuse=False)["metrics"]
    assert out == ref  # the same arena, seed and arbiter: the same run as the plugin's


def _mutate(old: str, new: str) -> str:
    assert old in PAPER
    return PAPER.replace(old, new)


@pytest.mark.parametrize(
    "text, message",
    [
        (_mutate("rooms:\n", "roomz:\n"), "roomz: unknown key; allowed: bounds, "),
        (_mutate("goals: [[-10.5, 0.52, 10.5, 10.52]]\n", ""), r"goals: missing \(required\)"),
        (
            _mutate("{size: [1.0, 1.0]}", "{size: [1.0, -1.0]}"),
            r"rooms\[0\]\.size\[1\]: a room's inside must be > 0\.3 m",
        ),
        (
            _mutate("{size: [1.0, 1.0]}", "{size: [1.0, wide]}"),
            r"rooms\[0\]\.size\[1\]: must be a finite number, got 'wide'",
        ),
        (
            _mutate("{size: [1.0, 1.0]}", "{size: 1.0}"),
            r"rooms\[0\]\.size: must be a list of 2 numbers \[width, depth\]",
        ),
        (
            _mutate(
                "  - {wall: north, offset: 0.0, width: 0.22}\n",
                "  - {wall: north, offset: 0.0, width: 0.22}\n  - {wall: south, offset: 0.0, width: 1.5}\n",
            ),
            r"doors\[1\]\.width: a 1\.5 m door at offset 0 does not fit in the 1 m south wall of room 0",
        ),
        (
            _mutate(
                "  - {wall: north, offset: 0.0, width: 0.22}\n",
                "  - {wall: north, offset: 0.0, width: 0.22}\n  - {wall: south, offset: 0.0, width: 0.1}\n",
            ),
            r"doors\[1\]\.width: 0\.1 m is narrower than the robot's diameter \(0\.12 m\) plus 0\.02 m: no robot can pass",
        ),
        (_mutate("wall: north,", "wall: up,"), r"doors\[0\]\.wall: must be one of north, south, east, west, got 'up'"),
        (
            _mutate("width: 0.22}", "width: 0.22, height: 1}"),
            r"doors\[0\]\.height: unknown key; allowed: offset, room, wall, width",
        ),
        (_mutate("max_robots: 4", "max_robots: four"), "max_robots: must be a whole number >= 1, got 'four'"),
        (_mutate("time_limit: 1000", "time_limit: -5"), "time_limit: must be > 0, got -5"),
        (
            _mutate("time_limit: 1000", "time_limit: 1e3"),
            r"time_limit: must be a finite number, got '1e3' \(YAML reads 1e-3 as text",
        ),
        (
            PAPER
            + "obstacles:\n  - {name: a, box: [-0.25, 0.1, 0.5, 0.05]}\n  - {name: b, box: [0.25, 0.1, 0.5, 0.05]}\n",
            r"goals\[0\]: impassable for the robot \(0\.12 m across\): .* cells of stage 0 cannot reach goal 0",
        ),
        (
            PAPER + "obstacles:\n  - {name: north_0, cylinder: [0.0, 0.0, 0.05]}\n",
            r"obstacles\[0\]\.name: 'north_0' is already the name",
        ),
        (
            PAPER + "walls:\n  - {name: w, polyline: [[0, 0], [0.2, 0.2]]}\n",
            r"walls\[0\]\.polyline\[1\]: each segment must be horizontal or vertical",
        ),
        (
            _mutate("start_regions: [[-0.5, -0.5, 0.5, 0.0]]", "start_regions: [[0.5, -0.5, -0.5, 0.0]]"),
            r"start_regions\[0\]: needs xmin < xmax",
        ),
        ("rooms: [\n", "not valid YAML at line 2"),
        ("- just a list\n", "must be a mapping"),
    ],
    ids=[
        "unknown-key",
        "missing-key",
        "negative-size",
        "wrong-type",
        "not-a-list",
        "door-wider-than-its-wall",
        "door-narrower-than-robot",
        "bad-side",
        "unknown-door-key",
        "max-robots-type",
        "negative-time",
        "yaml-exponent",
        "obstacles-block-every-path",
        "repeated-name",
        "diagonal-polyline",
        "empty-rect",
        "bad-yaml",
        "not-a-mapping",
    ],
)
def test_every_mistake_names_the_key_path(text, message):
    with pytest.raises(ScenarioFileError, match=message):
        scenario_from_text(text, label="room.yaml")
    assert issubclass(ScenarioFileError, ConfigError)


def test_a_bad_file_is_one_line_and_exit_2_from_run_and_bench(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(PAPER.replace("width: 0.22}", "width: 0.10}"))
    assert main(["run", "--scenario", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{bad}: doors[0].width: 0.1 m is narrower" in err
    assert main(["bench", "--scenarios", f"{bad},one-door-v0", "--db", str(tmp_path / "r.sqlite")]) == 2
    assert "doors[0].width" in capsys.readouterr().err and not (tmp_path / "r.sqlite").exists()
    assert main(["run", "--scenario", str(tmp_path / "missing.yaml")]) == 2
    assert "cannot read scenario file" in capsys.readouterr().err


def test_immunav_run_takes_a_file_where_it_takes_a_name(capsys):
    path = ROOT / "examples" / "scenarios" / "paper-room.yaml"
    args = ["--arbiter", "subsumption", "--motion", "kinematic", "--seed", "0", "--json"]
    assert main(["run", "--scenario", str(path), *args]) == 0
    from_file = json.loads(capsys.readouterr().out)
    assert main(["run", "--scenario", "one-door-v0", *args]) == 0
    plugin = json.loads(capsys.readouterr().out)
    assert from_file["passed"] and {k: v for k, v in from_file.items() if k != "scenario"} == {
        k: v for k, v in plugin.items() if k != "scenario"
    }


# One door-placement rule: the same doors in the same wall, given to a built-in room (RoomConfig.check_doors) and
# to a scenario file, get the same verdict, and a refused file names the door's key path.
_LAYOUTS = [
    ((1.0, 1.0), "north", [0.0], None),
    ((1.0, 1.0), "north", [0.37], None),  # 0.02 m of wall left at the end: the least allowed
    ((1.0, 1.0), "north", [-0.25, 0.25], None),
    ((1.0, 1.0), "north", [0.0, 0.27], None),  # 0.05 m of wall between the doors: the least allowed
    ((1.0, 1.0), "north", [0.39], 0),  # flush with the wall's end
    ((1.0, 1.0), "north", [-0.38], 0),  # 0.01 m of wall at the end
    ((1.0, 1.0), "north", [0.0, 0.22], 1),  # touching
    ((1.0, 1.0), "north", [0.26, 0.0], 1),  # 0.04 m between them, the later one in the file named
    ((1.0, 1.0), "north", [0.0, 0.1], 1),  # overlapping
    ((1.4, 0.8), "east", [0.27], None),
    ((1.4, 0.8), "east", [0.3], 0),  # would fit the 1.4 m north wall, not the 0.8 m east wall
]


def _room_file(size: tuple[float, float], side: str, offsets: list[float]) -> str:
    w, d = size
    goal = {"north": f"[-10, {d / 2 + 0.02}, 10, 10]", "east": f"[{w / 2 + 0.02}, -10, 10, 10]"}[side]
    doors = "".join(f"  - {{wall: {side}, offset: {o}, width: 0.22}}\n" for o in offsets)
    return (
        f"rooms:\n  - {{size: [{w}, {d}]}}\ndoors:\n{doors}"
        f"start_regions: [[{-w / 2}, {-d / 2}, {w / 2}, {d / 2}]]\ngoals: [{goal}]\n"
    )


@pytest.mark.parametrize("size, side, offsets, refused", _LAYOUTS, ids=lambda v: str(v))
def test_built_in_rooms_and_scenario_files_follow_one_door_rule(size, side, offsets, refused):
    from immunav.framework.plugins.scenario import RoomConfig

    room = RoomConfig(width=size[0], depth=size[1])
    try:
        room.check_doors({f"door{k}": o for k, o in enumerate(offsets)}, side)
        built_in = None
    except ValueError as exc:
        built_in = int(str(exc).split()[0].removeprefix("door"))
    try:
        scenario_from_text(_room_file(size, side, offsets), label="room.yaml")
        from_file = None
    except ScenarioFileError as exc:
        assert str(exc).startswith(f"room.yaml: doors[{refused}]"), exc
        from_file = refused
    assert built_in == from_file == refused
