"""Scenarios written as YAML files: ``immunav run --scenario room.yaml``, ``bench --scenarios a.yaml,one-door-v0``.

YAML (read with PyYAML's ``safe_load``, which builds only plain lists, dicts, numbers and strings) rather than
TOML: the package supports Python 3.10, whose standard library has no TOML reader, an arena is mostly short
lists of coordinates, which YAML's flow style writes as ``[0.0, 0.5]`` on one line, and it is the form IR-SIM's
world files made familiar. A file describes one arena (``docs/plugins.md`` has the full schema)::

    id: l-room                      # optional (default: the file's stem)
    description: An L-shaped room   # optional
    time_limit: 1000                # s, optional (default 1000)
    max_robots: 4                   # optional (default 4)
    told_door_width: 0.22           # the door width the robots are told (default: the narrowest door)
    wall: {height: 0.5, thickness: 0.02}            # optional, the defaults shown
    rooms:                          # enclosures: inside width x depth, centred at `centre`
      - {size: [1.0, 1.0], centre: [0.0, 0.0], name: "", omit: []}
    doors:                          # openings cut in a room's wall: offset from the wall's middle, width
      - {room: 0, wall: north, offset: 0.0, width: 0.22}
    walls:                          # further walls: boxes [cx, cy, width, depth] or axis-aligned polylines
      - {name: jamb, box: [-0.12, 0.425, 0.02, 0.15], kind: door_frame}
      - {name: cut, polyline: [[-0.5, 0.0], [0.0, 0.0], [0.0, 0.5]], thickness: 0.02}
    obstacles:                      # boxes [cx, cy, width, depth] or cylinders [cx, cy, radius]
      - {name: pillar, cylinder: [0.2, -0.2, 0.05]}
    start_regions: [[-0.5, -0.5, 0.5, 0.0]]        # [xmin, ymin, xmax, ymax]
    goals: [[-10.5, 0.52, 10.5, 10.52]]            # reached in order; whole body inside
    bounds: [-0.52, -0.52, 0.52, 1.02]             # optional (default: the rooms' outer faces, 0.5 m beyond)

The file is checked on load, and every mistake is one :class:`ScenarioFileError` naming the file, the key path
(``doors[1].width``) and what is allowed: a missing or unknown key, a wrong type, a negative size, a door wider
than its wall or narrower than the robot plus :data:`~.scenario.DOOR_MARGIN_M`, a door placed against the rule the
built-in rooms follow (:func:`~.scenario.door_problems`: 0.02 m of wall at both ends of its wall, 0.05 m between two
doors), element names that repeat, and an arena in which some start cannot reach a goal
(:func:`~.scenario.impassable`).

A file-backed scenario's id is ``<id>@<first 12 hex digits of the file's SHA-256>``, and its one option is the
file's text, so a bench row carries both (a changed file is a different configuration) and a worker process or
a later ``bench --replay`` rebuilds it without the file.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import itertools
import math
import re
import stat
from pathlib import Path
from typing import Any

import numpy as np

from ..sim.geometry import Arena, Box, Cylinder, Rect, enclosure_walls
from ..sim.robot import RobotSpec
from ..validation import MAX_ROBOTS, MAX_SIM_S, describe, json_depth
from .config import ConfigError
from .scenario import RoomConfig, Scenario, door_problems, door_record, impassable

__all__ = [
    "ScenarioFileError",
    "FileScenario",
    "ScenarioFiles",
    "create_file_scenario",
    "load_scenario_file",
    "scenario_from_text",
    "is_scenario_file",
    "is_file_id",
    "arena_differences",
    "SUFFIXES",
]

SUFFIXES = (".yaml", ".yml")
_FILE_ID = re.compile(r"^(?P<name>[A-Za-z0-9][A-Za-z0-9_.-]*)@(?P<sha>[0-9a-f]{12})$")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_SIDES = ("north", "south", "east", "west")
_KINDS = ("wall", "door_frame", "obstacle")
_TOP = {
    "id",
    "description",
    "time_limit",
    "max_robots",
    "told_door_width",
    "wall",
    "rooms",
    "doors",
    "walls",
    "obstacles",
    "start_regions",
    "goals",
    "bounds",
}


_MAX_TEXT = 1_000_000  # characters: the shipped files are ~1 kB
_MAX_BYTES = 4 * _MAX_TEXT  # a file's size on disk, checked before it is read (UTF-8: <= 4 bytes a character)
_MAX_DEPTH = 64  # levels of [ ] and { } nesting
_MAX_NODES = 20_000  # YAML values (each number, text, list, mapping): MAX_ELEMENTS elements need < 10,000
# The cost of an arena, bounded before anything is built (each like its command-line twin).
MAX_SIDE_M = RoomConfig.max_side  # a room's inside side, as the built-in rooms' --width/--depth
MAX_COORD_M = 100.0  # any coordinate, offset or size: the arena lies within +-100 m
MAX_ELEMENTS = 500  # rooms + doors + walls + obstacles + polyline points + regions (the shipped files: < 30)


class ScenarioFileError(ConfigError):
    """A scenario file that cannot be read or describes no valid arena; the message names the file and key."""


def is_scenario_file(name: str) -> bool:
    """Whether a scenario name is a path to a scenario file (by its suffix)."""
    return name.lower().endswith(SUFFIXES)


def is_file_id(name: str) -> bool:
    """Whether a scenario name is a file-backed scenario's id (``name@0123456789ab``)."""
    return bool(_FILE_ID.match(name))


# ---------------------------------------------------------------------------------------------- the scenario
class FileScenario(Scenario):
    """A scenario described by a file: the arena is the same for every seed, starts are drawn as usual."""

    description = "a scenario file"

    def __init__(self, config: Any, arena: Arena, *, file_id: str, sha256: str, info: dict[str, Any]) -> None:
        self.Config = type(config)  # type: ignore[misc]  # per file: its one field, the text, defaults to this file's (labels stay short)
        super().__init__(config)
        self._arena = arena
        self.id = file_id
        self.sha256 = sha256
        self.description = info["description"]  # type: ignore[misc]
        self.time_limit = info["time_limit"]
        self.max_robots = info["max_robots"]
        self.told_door_width = info["told_door_width"]

    def make_arena(self, rng: np.random.Generator) -> Arena:
        return self._arena


def load_scenario_file(path: str | Path, options: dict[str, Any] | None = None) -> FileScenario:
    """The scenario that the YAML file ``path`` describes (checked: :class:`ScenarioFileError`)."""
    if options:
        raise ScenarioFileError(
            f"{path}: a scenario file takes no options (got {', '.join(sorted(options))}); edit the file instead"
        )
    p = Path(path)
    try:
        text = _read_text(p)
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise ScenarioFileError(f"cannot read scenario file {str(p)!r}: {reason}") from None
    return scenario_from_text(text, label=str(p), default_id=p.stem)


def _read_text(p: Path) -> str:
    """A regular file of at most :data:`_MAX_BYTES`, checked before it is opened (a FIFO or a device is refused
    at once, never read) and read no further than the limit."""
    st = p.stat()
    if not stat.S_ISREG(st.st_mode):
        raise ScenarioFileError(f"cannot read scenario file {describe(str(p))}: it is not a regular file")
    if st.st_size > _MAX_BYTES:
        raise ScenarioFileError(
            f"cannot read scenario file {describe(str(p))}: {st.st_size:,} bytes; at most {_MAX_BYTES:,}"
        )
    with p.open("rb") as fh:
        data = fh.read(_MAX_BYTES + 1)
    if len(data) > _MAX_BYTES:
        raise ScenarioFileError(f"cannot read scenario file {describe(str(p))}: larger than {_MAX_BYTES:,} bytes")
    return data.decode("utf-8")


@functools.cache
def _loader() -> type:
    """PyYAML's safe loader, refusing anchors and aliases: a scenario file needs neither, and an alias bomb
    (aliases of aliases, a few hundred bytes expanding to gigabytes) is stopped at its first alias."""
    import yaml

    class NoAliasLoader(yaml.SafeLoader):
        nodes = 0

        def compose_node(self, parent: Any, index: Any) -> Any:
            event = self.peek_event()
            self.nodes += 1
            if self.nodes > _MAX_NODES:  # stops the parse itself (events are read as nodes are composed)
                raise yaml.composer.ComposerError(
                    None, None, f"more than {_MAX_NODES:,} values: a scenario file is far smaller", event.start_mark
                )
            if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None) is not None:
                raise yaml.composer.ComposerError(
                    None,
                    None,
                    "anchors and aliases (&name, *name) are not allowed in a scenario file",
                    event.start_mark,
                )
            return super().compose_node(parent, index)

    return NoAliasLoader


def _count_elements(data: Any) -> int:
    if not isinstance(data, dict):
        return 0
    n = 0
    for key in ("rooms", "doors", "walls", "obstacles", "start_regions", "goals"):
        items = data.get(key)
        if isinstance(items, list):
            n += len(items)
            for item in items:
                if isinstance(item, dict) and isinstance(item.get("polyline"), list):
                    n += len(item["polyline"])
    return n


def scenario_from_text(
    text: str, *, label: str = "<text>", default_id: str = "scenario", expect_id: str | None = None
) -> FileScenario:
    """The scenario a file's ``text`` describes; ``expect_id`` (``name@sha``) must match the text's hash."""
    import yaml

    sha = hashlib.sha256(text.encode("utf-8")).hexdigest()
    if expect_id is not None and expect_id.rsplit("@", 1)[1] != sha[:12]:
        raise ScenarioFileError(
            f"{label}: the text given for {expect_id} hashes to {sha[:12]}, not {expect_id.rsplit('@', 1)[1]}"
        )
    if len(text) > _MAX_TEXT:
        raise ScenarioFileError(f"{label}: {len(text):,} characters; a scenario file holds at most {_MAX_TEXT:,}")
    if json_depth(text, _MAX_DEPTH) > _MAX_DEPTH:
        raise ScenarioFileError(f"{label}: nested more than {_MAX_DEPTH} levels deep (a scenario file needs 4)")
    try:
        data = yaml.load(text, Loader=_loader())  # a SafeLoader that also refuses aliases
    except RecursionError:  # block nesting (by indentation) deeper than the parser can follow
        raise ScenarioFileError(f"{label}: nested too deeply (a scenario file needs 4 levels)") from None
    except ValueError as exc:  # a number the parser cannot convert (e.g. an integer of over 4,300 digits)
        raise ScenarioFileError(f"{label}: not a readable number: {str(exc).split(';')[0]}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ScenarioFileError(f"{label}: not valid YAML{where}: {problem}") from None
    n = _count_elements(data)
    if n > MAX_ELEMENTS:
        raise ScenarioFileError(
            f"{label}: {n:,} rooms, doors, walls, obstacles, points and regions; a scenario file holds at most "
            f"{MAX_ELEMENTS}"
        )
    arena, info = _Reader(label).scenario(data, default_id)
    file_id = f"{info['id']}@{sha[:12]}"
    config_cls = dataclasses.make_dataclass(
        "FileScenarioConfig", [("source", str, dataclasses.field(default=text))], frozen=True
    )
    return FileScenario(config_cls(), arena, file_id=file_id, sha256=sha, info=info)


class ScenarioFiles:
    """What the scenario registry (:func:`~.registry.scenarios`) does with a name that is a file's path or id."""

    plugin_class = FileScenario

    @staticmethod
    def claims(name: str) -> bool:
        return is_scenario_file(name) or is_file_id(name)

    @staticmethod
    def resolve(name: str) -> str:
        return load_scenario_file(name).id if is_scenario_file(name) else name

    @staticmethod
    def create(name: str, options: dict[str, Any] | None = None) -> FileScenario:
        return create_file_scenario(name, options)


def create_file_scenario(name: str, options: dict[str, Any] | None) -> FileScenario:
    """A path, or a file id whose ``source`` option is the file's text."""
    if is_scenario_file(name):
        return load_scenario_file(name, options)
    source = (options or {}).get("source")
    extra = sorted(set(options or {}) - {"source"})
    if not isinstance(source, str) or extra:
        raise ScenarioFileError(
            f"scenario {name} is a file's id: it needs the file's text as its one option 'source'"
            + (f" (unknown option(s) {', '.join(extra)})" if extra else "")
        )
    return scenario_from_text(source, label=name, default_id=name.rsplit("@", 1)[0], expect_id=name)


# ---------------------------------------------------------------------------------------------- reading
class _Reader:
    """Checks a file's parsed data, raising :class:`ScenarioFileError` with the key path of the first problem."""

    def __init__(self, label: str) -> None:
        self.label = label

    def fail(self, where: str, what: str) -> ScenarioFileError:
        return ScenarioFileError(f"{self.label}: {where}: {what}" if where else f"{self.label}: {what}")

    def mapping(self, obj: Any, where: str, allowed: set[str], required: set[str] = frozenset()) -> dict[str, Any]:  # type: ignore[assignment]
        if not isinstance(obj, dict):
            raise self.fail(where, f"must be a mapping (key: value), got {_show(obj)}")
        unknown = sorted(str(k) for k in obj if k not in allowed)
        if unknown:
            key = f"{where}.{unknown[0]}" if where else unknown[0]
            raise self.fail(key, f"unknown key; allowed: {', '.join(sorted(allowed))}")
        for k in sorted(required):
            if k not in obj:
                raise self.fail(f"{where}.{k}" if where else k, "missing (required)")
        return obj

    def number(self, obj: Any, where: str, *, low: float | None = None, positive: bool = False) -> float:
        if isinstance(obj, bool) or not isinstance(obj, (int, float)) or not math.isfinite(obj):
            hint = " (YAML reads 1e-3 as text: write 1.0e-3)" if isinstance(obj, str) and "e" in obj.lower() else ""
            raise self.fail(where, f"must be a finite number, got {_show(obj)}{hint}")
        if positive and not obj > 0:
            raise self.fail(where, f"must be > 0, got {obj}")
        if low is not None and obj < low:
            raise self.fail(where, f"must be >= {low:g}, got {obj}")
        top = MAX_SIM_S if where == "time_limit" else MAX_COORD_M
        if abs(obj) > top:
            raise self.fail(where, f"must be between {-top:g} and {top:g}, got {describe(obj)}")
        return float(obj)

    def numbers(self, obj: Any, where: str, n: int, what: str) -> list[float]:
        if not isinstance(obj, list) or len(obj) != n:
            raise self.fail(where, f"must be a list of {n} numbers {what}, got {_show(obj)}")
        return [self.number(v, f"{where}[{i}]") for i, v in enumerate(obj)]

    def rect(self, obj: Any, where: str) -> Rect:
        xmin, ymin, xmax, ymax = self.numbers(obj, where, 4, "[xmin, ymin, xmax, ymax]")
        if not (xmin < xmax and ymin < ymax):
            raise self.fail(where, f"needs xmin < xmax and ymin < ymax, got {obj}")
        return Rect(xmin, ymin, xmax, ymax)

    def items(self, obj: Any, where: str, *, required: bool = False) -> list[Any]:
        if obj is None and not required:
            return []
        if not isinstance(obj, list) or (required and not obj):
            raise self.fail(where, f"must be a {'non-empty ' if required else ''}list, got {_show(obj)}")
        return obj

    def name(self, obj: Any, where: str) -> str:
        if not isinstance(obj, str) or not _NAME.match(obj):
            raise self.fail(where, f"must be a name of letters, digits, '_', '-' or '.', got {_show(obj)}")
        if obj.startswith("robot_"):
            raise self.fail(where, f"names starting with 'robot_' are the robots' own, got {obj!r}")
        return obj

    # ------------------------------------------------------------------ the whole file
    def scenario(self, data: Any, default_id: str) -> tuple[Arena, dict[str, Any]]:
        top = self.mapping(data, "", _TOP, {"rooms", "start_regions", "goals"})
        info = self.header(top, default_id)
        wall = self.mapping(top.get("wall", {}), "wall", {"height", "thickness"})
        height = self.number(wall.get("height", 0.5), "wall.height", positive=True)
        t = self.number(wall.get("thickness", 0.02), "wall.thickness", positive=True)
        rooms = [
            self.room(r, f"rooms[{i}]") for i, r in enumerate(self.items(top.get("rooms"), "rooms", required=True))
        ]
        cuts, records = self.doors(top.get("doors"), rooms, t)
        boxes: list[Box] = []
        for room, doors in zip(rooms, cuts):
            boxes += enclosure_walls(
                room["width"],
                room["depth"],
                thickness=t,
                height=height,
                doors=doors,
                cx=room["centre"][0],
                cy=room["centre"][1],
                prefix=room["name"],
                omit=room["omit"],
            )
        where_of = {b.name: f"rooms[{i}]" for i, r in enumerate(rooms) for b in boxes if b.name.startswith(r["name"])}
        cylinders: list[Cylinder] = []
        for group, kind in (("walls", "wall"), ("obstacles", "obstacle")):
            for k, item in enumerate(self.items(top.get(group), group)):
                for solid in self.solid(item, f"{group}[{k}]", height, t, kind, where_of):
                    if isinstance(solid, Cylinder):
                        cylinders.append(solid)
                    else:
                        boxes.append(solid)
        starts, goals = (
            tuple(self.rect(r, f"{key}[{i}]") for i, r in enumerate(self.items(top.get(key), key, required=True)))
            for key in ("start_regions", "goals")
        )
        if "told_door_width" in top:
            info["told_door_width"] = self.number(top["told_door_width"], "told_door_width", positive=True)
        elif records:
            info["told_door_width"] = min(r[2] for r in records)
        else:
            raise self.fail("told_door_width", "missing: with no doors, say which door width the robots look for")
        arena = Arena(
            boxes=tuple(boxes),
            cylinders=tuple(cylinders),
            start_regions=starts,
            goals=goals,
            doors=tuple(records),
            bounds=self.rect(top["bounds"], "bounds") if "bounds" in top else _bounds_of(boxes),
        )
        self.passable(arena)
        return arena, info

    def header(self, top: dict[str, Any], default_id: str) -> dict[str, Any]:
        """The scenario's id, description, time limit and robot count."""
        info: dict[str, Any] = {
            "id": self.name(top.get("id", default_id), "id"),
            "description": top.get("description", f"scenario file {self.label}"),
        }
        if not isinstance(info["description"], str):
            raise self.fail("description", f"must be text, got {_show(info['description'])}")
        info["time_limit"] = self.number(top.get("time_limit", 1000.0), "time_limit", positive=True)
        robots = top.get("max_robots", 4)
        if isinstance(robots, bool) or not isinstance(robots, int) or robots < 1:
            raise self.fail("max_robots", f"must be a whole number >= 1, got {_show(robots)}")
        if robots > MAX_ROBOTS:
            raise self.fail("max_robots", f"must be at most {MAX_ROBOTS} (as --robots), got {_show(robots)}")
        info["max_robots"] = robots
        return info

    def doors(
        self, obj: Any, rooms: list[dict[str, Any]], t: float
    ) -> tuple[list[dict[str, list[tuple[float, float]]]], list[tuple[float, float, float, float]]]:
        """The openings to cut in each room's walls and the doors' records, placed by the built-ins' rule
        (:func:`~.scenario.door_problems`): a problem names the door's key path (``doors[1]``)."""
        cuts: list[dict[str, list[tuple[float, float]]]] = [{} for _ in rooms]
        keys: dict[tuple[int, str], dict[str, tuple[float, float]]] = {}
        records = []
        for k, d in enumerate(self.items(obj, "doors")):
            w = f"doors[{k}]"
            d = self.mapping(d, w, {"room", "wall", "offset", "width"}, {"wall", "offset", "width"})
            ri = d.get("room", 0)
            if isinstance(ri, bool) or not isinstance(ri, int) or not 0 <= ri < len(rooms):
                raise self.fail(f"{w}.room", f"must be a room's index, 0..{len(rooms) - 1}, got {_show(ri)}")
            side = d["wall"]
            if side not in _SIDES:
                raise self.fail(f"{w}.wall", f"must be one of {', '.join(_SIDES)}, got {_show(side)}")
            if side in rooms[ri]["omit"]:
                raise self.fail(f"{w}.wall", f"room {ri} has no {side} wall (it is in its omit list)")
            off = self.number(d["offset"], f"{w}.offset")
            width = self.number(d["width"], f"{w}.width", positive=True)
            keys.setdefault((ri, side), {})[w] = (off, width)
            room = rooms[ri]
            length = room["width"] if side in ("north", "south") else room["depth"]
            problems = door_problems(length, keys[(ri, side)], wall=f"the {length:g} m {side} wall of room {ri}")
            if problems:
                name, field, why = problems[0]
                raise self.fail(f"{name}.{field}" if field else name, why)
            cuts[ri].setdefault(side, []).append((off, width))
            records.append(
                door_record(side, off, width, inside=(room["width"], room["depth"]), thickness=t, centre=room["centre"])
            )
        return cuts, records

    def passable(self, arena: Arena) -> None:
        """Refuses an arena in which some start cannot reach a goal (:func:`~.scenario.impassable`)."""
        problems = impassable(arena, RobotSpec().radius, start_clearance=Scenario.start_clearance)
        if problems:
            n = len(arena.goals)
            where = next((f"goals[{k}]" for k in range(n) if f"goal {k}" in problems[0]), "start_regions")
            raise self.fail(where, f"impassable for the robot ({2 * RobotSpec().radius:g} m across): {problems[0]}")

    def room(self, obj: Any, where: str) -> dict[str, Any]:
        r = self.mapping(obj, where, {"size", "centre", "name", "omit"}, {"size"})
        width, depth = self.numbers(r["size"], f"{where}.size", 2, "[width, depth]")
        for i, v in enumerate((width, depth)):
            if not 0.3 < v <= MAX_SIDE_M:
                raise self.fail(
                    f"{where}.size[{i}]", f"a room's inside must be > 0.3 m and <= {MAX_SIDE_M:g} m a side, got {v}"
                )
        centre = self.numbers(r.get("centre", [0.0, 0.0]), f"{where}.centre", 2, "[x, y]")
        name = r.get("name", "")
        if not isinstance(name, str) or (name and not _NAME.match(name)):
            raise self.fail(f"{where}.name", f"must be a prefix of letters, digits, '_', '-' or '.', got {_show(name)}")
        omit = self.items(r.get("omit"), f"{where}.omit")
        for i, side in enumerate(omit):
            if side not in _SIDES:
                raise self.fail(f"{where}.omit[{i}]", f"must be one of {', '.join(_SIDES)}, got {_show(side)}")
        return {"width": width, "depth": depth, "centre": centre, "name": name, "omit": tuple(omit)}

    def solid(
        self, obj: Any, where: str, height: float, t: float, kind: str, seen: dict[str, str]
    ) -> list[Box | Cylinder]:
        allowed = {"name", "box", "cylinder", "polyline", "thickness", "height", "kind"}
        item = self.mapping(obj, where, allowed, {"name"})
        shapes = [k for k in ("box", "cylinder", "polyline") if k in item]
        if len(shapes) != 1:
            raise self.fail(where, f"needs exactly one of box, cylinder, polyline, got {shapes or 'none'}")
        name = self.name(item["name"], f"{where}.name")
        h = self.number(item.get("height", height), f"{where}.height", positive=True)
        k = item.get("kind", kind)
        if k not in _KINDS:
            raise self.fail(f"{where}.kind", f"must be one of {', '.join(_KINDS)}, got {_show(k)}")
        shape = shapes[0]
        out: list[Box | Cylinder] = []
        if shape == "box":
            cx, cy, w, d = self.numbers(item["box"], f"{where}.box", 4, "[cx, cy, width, depth]")
            for i, v in ((2, w), (3, d)):
                if not v > 0:
                    raise self.fail(f"{where}.box[{i}]", f"a box's width and depth must be > 0, got {v}")
            out.append(Box(name, cx, cy, w / 2, d / 2, h, k))
        elif shape == "cylinder":
            cx, cy, radius = self.numbers(item["cylinder"], f"{where}.cylinder", 3, "[cx, cy, radius]")
            if not radius > 0:
                raise self.fail(f"{where}.cylinder[2]", f"a cylinder's radius must be > 0, got {radius}")
            out.append(Cylinder(name, cx, cy, radius, h, k))
        else:
            thick = self.number(item.get("thickness", t), f"{where}.thickness", positive=True)
            pts = self.items(item["polyline"], f"{where}.polyline", required=True)
            if len(pts) < 2:
                raise self.fail(f"{where}.polyline", f"needs at least two points, got {len(pts)}")
            xy = [self.numbers(p, f"{where}.polyline[{i}]", 2, "[x, y]") for i, p in enumerate(pts)]
            for i, ((x0, y0), (x1, y1)) in enumerate(itertools.pairwise(xy)):
                if (x0 != x1) == (y0 != y1):
                    raise self.fail(
                        f"{where}.polyline[{i + 1}]",
                        "each segment must be horizontal or vertical and of non-zero length "
                        f"(the arena is made of axis-aligned boxes), got {xy[i]} to {xy[i + 1]}",
                    )
                hx = abs(x1 - x0) / 2 + thick / 2  # each piece runs half a thickness past its ends: corners close
                hy = abs(y1 - y0) / 2 + thick / 2
                out.append(Box(f"{name}_{i}", (x0 + x1) / 2, (y0 + y1) / 2, hx, hy, h, k))
        if "thickness" in item and shape != "polyline":
            raise self.fail(f"{where}.thickness", "only a polyline has a thickness")
        for s in out:
            if s.name in seen:
                raise self.fail(f"{where}.name", f"{s.name!r} is already the name of an element of {seen[s.name]}")
            seen[s.name] = where
        return out


def _bounds_of(boxes: list[Box]) -> Rect:
    """The default bounds: the walls' outer faces, 0.5 m beyond."""
    xs = [b.bounds[0] for b in boxes] + [b.bounds[2] for b in boxes]
    ys = [b.bounds[1] for b in boxes] + [b.bounds[3] for b in boxes]
    return Rect(min(xs) - 0.5, min(ys) - 0.5, max(xs) + 0.5, max(ys) + 0.5)


def _show(obj: Any) -> str:
    return describe(obj)


# ---------------------------------------------------------------------------------------------- comparing
def arena_differences(a: Arena, b: Arena, tol: float = 1e-9) -> list[str]:
    """How two arenas differ (empty: the same, element by element and within ``tol`` metres)."""
    out: list[str] = []

    def close(x: Any, y: Any) -> bool:
        return all(abs(float(p) - float(q)) <= tol for p, q in zip(x, y)) and len(x) == len(y)

    solids: list[tuple[str, tuple[Any, ...], tuple[Any, ...]]] = [
        ("box", a.boxes, b.boxes),
        ("cylinder", a.cylinders, b.cylinders),
    ]
    for what, xs, ys in solids:
        left, right = {s.name: s for s in xs}, {s.name: s for s in ys}
        for name in sorted(set(left) ^ set(right)):
            out.append(f"{what} {name!r} is in only one of them")
        for name in sorted(set(left) & set(right)):
            p, q = dataclasses.astuple(left[name]), dataclasses.astuple(right[name])
            if p[-1] != q[-1] or not close(p[1:-1], q[1:-1]):
                out.append(f"{what} {name!r}: {left[name]} != {right[name]}")
    rects: list[tuple[str, tuple[Rect, ...], tuple[Rect, ...]]] = [
        ("start regions", a.start_regions, b.start_regions),
        ("goals", a.goals, b.goals),
        ("bounds", (a.bounds,), (b.bounds,)),
    ]
    for what, xs, ys in rects:
        if len(xs) != len(ys) or not all(close(dataclasses.astuple(p), dataclasses.astuple(q)) for p, q in zip(xs, ys)):
            out.append(f"{what}: {xs} != {ys}")
    if len(a.doors) != len(b.doors) or not all(close(p, q) for p, q in zip(a.doors, b.doors)):
        out.append(f"doors: {a.doors} != {b.doors}")
    return out
