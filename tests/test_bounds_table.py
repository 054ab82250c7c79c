"""The bounds tables of ``docs/cli.md`` (## Bounds) against the code: every row's range is probed where the code
enforces it (the option's own parser, the scenario file's reader) just inside and just outside each end, and
every bounded number of the code has a row. A mismatch, a row for nothing, or a bound without a row fails,
naming the row."""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml

from immunav.framework.cli import build_parser, commands
from immunav.framework.errors import ImmunavError

DOCS = Path(__file__).resolve().parents[1] / "docs" / "cli.md"
_SUPER = str.maketrans("⁰¹²³⁴⁵⁶⁷⁸⁹", "0123456789")


# ------------------------------------------------------------------------------------------- the tables
def _table(heading: str) -> list[list[str]]:
    """The rows (cells, stripped, code marks removed) of the first table after ``heading`` in docs/cli.md."""
    text = DOCS.read_text(encoding="utf-8")
    start = text.index(heading)
    rows, seen = [], False
    for line in text[start:].splitlines()[1:]:
        if line.startswith("|"):
            seen = True
            cells = [c.strip().replace("`", "") for c in line.strip().strip("|").split("|")]
            if not set("".join(cells)) <= set("-: "):
                rows.append(cells)
        elif seen:
            break
    return rows[1:]  # without the header


def number(text: str) -> float:
    """``10,000``, ``0.99``, ``1e-9``, ``10⁶``, ``2⁶³ − 1``, ``−100`` as a number (exact for whole numbers)."""
    t = text.strip().replace(",", "").replace("−", "-")
    m = re.fullmatch(r"(-?)(\d+)([⁰¹²³⁴⁵⁶⁷⁸⁹]+)(?:\s*-\s*(\d+))?", t)
    if m:
        value = int(m[2]) ** int(m[3].translate(_SUPER)) - int(m[4] or 0)
        return -value if m[1] else value
    return int(t) if re.fullmatch(r"-?\d+", t) else float(t)


def allowed(text: str) -> tuple[float | None, bool, float | None]:
    """``A … B``, ``> A, ≤ B``, ``≥ A``, ``> A``, ``≤ B`` as (low, low is strict, high); None: no bound."""
    t = text.strip()
    if "…" in t:
        lo, hi = t.split("…")
        return number(lo), False, number(hi)
    m = re.fullmatch(r"([>≥])\s*([^,]+?)(?:,\s*≤\s*(.+))?", t)
    if m:
        return number(m[2]), m[1] == ">", (number(m[3]) if m[3] else None)
    m = re.fullmatch(r"≤\s*(.+)", t)
    if m:
        return None, False, number(m[1])
    raise AssertionError(f"docs/cli.md: cannot read the range {text!r}")


def _steps(value: float, whole: bool) -> tuple[float, float]:
    """The numbers just below and just above ``value``."""
    if whole:
        return value - 1, value + 1
    d = max(abs(value), 1.0) * 1e-6
    return value - d, value + d


def check_range(
    accepts: Callable[[float], bool], spec: tuple[float | None, bool, float | None], whole: bool
) -> list[str]:
    """What ``accepts`` does differently from ``spec`` just inside and just outside each end."""
    lo, strict, hi = spec
    wrong = []
    if lo is not None:
        below, above = _steps(lo, whole)
        if strict and (accepts(lo) or not accepts(above)):
            wrong.append(f"low end: {lo} is {'taken' if accepts(lo) else 'refused'}, {above} {accepts(above)}")
        if not strict and (not accepts(lo) or accepts(below)):
            wrong.append(f"low end: {lo} taken {accepts(lo)}, {below} taken {accepts(below)}")
    if hi is not None:
        below, above = _steps(hi, whole)
        if not accepts(hi) or accepts(above):
            wrong.append(f"high end: {hi} taken {accepts(hi)}, {above} taken {accepts(above)}")
    else:
        big = 10**15 if whole else 1e15
        if not accepts(big):
            wrong.append(f"no high end documented, but {big} is refused")
    return wrong


def _text(v: float, whole: bool) -> str:
    return str(int(v)) if whole else repr(float(v))


# ------------------------------------------------------------------------------------------- options
def _parsers() -> dict[str, argparse.ArgumentParser]:
    sub = next(a for a in build_parser(commands())._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def _takes(fn: Callable[[str], object], text: str) -> bool:
    try:
        fn(text)
    except (argparse.ArgumentTypeError, ValueError, ImmunavError):
        return False
    return True


def _train_bounds(parser: argparse.ArgumentParser) -> Callable[[str], object]:
    """``train --bounds LO,HI``: each end, checked where the command reads it (``settings_from_args``)."""
    from immunav.agents.idiotypic.train_cli import settings_from_args

    def parse(v: str) -> object:  # LO probed with HI 1, HI with LO -1 (LO < HI)
        pair = f"{v},1" if float(v) <= 0 else f"-1,{v}"
        return settings_from_args(parser.parse_args(["--out", "x.json", f"--bounds={pair}"]))

    return parse


def _option_probes() -> dict[tuple[str, str], tuple[Callable[[str], object], bool]]:
    """``{(command, option): (parse one value, whole numbers)}`` for every bounded number of every command."""
    out: dict[tuple[str, str], tuple[Callable[[str], object], bool]] = {}
    for name, parser in _parsers().items():
        for action in parser._actions:
            bounds = getattr(action.type, "bounds", None)
            if bounds is not None:
                out[(name, action.option_strings[-1])] = (action.type, bounds[0] == "int")
            elif action.dest == "size" and name == "run":  # WxH, each side bounded
                out[(name, "--size")] = ((lambda t, f=action.type: f(f"{t}x{t}")), True)
            elif action.dest == "bounds" and name == "train":
                out[(name, "--bounds")] = (_train_bounds(parser), False)
    return out


def test_every_bounded_option_has_a_row_and_every_row_matches_what_the_option_enforces():
    probes = _option_probes()
    rows: dict[tuple[str, str], str] = {}
    problems = []
    for cmds, option, rng, *_ in _table("### Options"):
        for cmd in (c.strip() for c in cmds.split(",")):
            key = (cmd, option.split()[0])
            if key in rows:
                problems.append(f"{cmd} {key[1]}: two rows")
            rows[key] = rng
    for key in sorted(set(rows) - set(probes)):
        problems.append(f"row {key[0]} {key[1]}: no such bounded option")
    for key in sorted(set(probes) - set(rows)):
        problems.append(f"{key[0]} {key[1]}: bounded in the code, no row in docs/cli.md")
    for key in sorted(set(rows) & set(probes)):
        parse, whole = probes[key]
        wrong = check_range(lambda v, p=parse, w=whole: _takes(p, _text(v, w)), allowed(rows[key]), whole)
        problems += [f"{key[0]} {key[1]} ({rows[key]}): {w}" for w in wrong]
    assert not problems, "\n".join(problems)


def test_the_run_tables_allowed_column_agrees_with_the_bounds_table():
    """The ``immunav run`` table's ranges (before the default in parentheses) are the bounds table's."""
    bounds = {}
    for cmds, option, rng, *_ in _table("### Options"):
        if "run" in [c.strip() for c in cmds.split(",")]:
            bounds[option.split()[0]] = allowed(rng)
    checked = 0
    for option, _what, cell in _table("## `immunav run`"):
        name = option.split()[0]
        if name in bounds:
            rng = cell.split(" (")[0].split(" and ")[0].removesuffix(" each side")
            assert allowed(rng) == bounds[name], f"run {name}: {cell!r} in the run table"
            checked += 1
    assert checked >= 10


# ------------------------------------------------------------------------------------------- scenario files
BASE = yaml.safe_load((Path(__file__).resolve().parents[1] / "scenarios" / "files" / "one-door-v0.yaml").read_text())


def _load(doc: dict | str) -> str | None:
    """The error of loading a scenario file (as text or a document), or None."""
    from immunav.framework.plugins.scenario_file import scenario_from_text

    text = doc if isinstance(doc, str) else yaml.safe_dump(doc)
    try:
        scenario_from_text(text, label="probe.yaml")
    except ImmunavError as exc:
        return str(exc)
    return None


def _file_key(key: str, marker: str) -> Callable[[float], bool]:
    """Whether a scenario file with ``key`` set to the value loads without an error mentioning ``marker``."""

    def accepts(v: float) -> bool:
        doc = {**BASE}
        if key == "time_limit":
            doc["time_limit"] = v
        elif key == "max_robots":
            doc["max_robots"] = int(v)
        elif key == "rooms[].size":
            doc["rooms"] = [{"size": [v, 1.0]}]
        elif key == "doors[].offset":
            doc["doors"] = [{"wall": "north", "offset": v, "width": 0.22}]
        err = _load(doc)
        return err is None or marker not in err

    return accepts


def _elements(v: float) -> bool:
    """A file of ``v`` rooms, doors, walls, obstacles, points and regions: no "holds at most" error."""
    from immunav.framework.plugins.scenario_file import _count_elements

    extra = int(v) - _count_elements(BASE)
    doc = {**BASE, "obstacles": [{"name": f"o{i}", "cylinder": [-50.0 + 0.2 * i, 50.0, 0.05]} for i in range(extra)]}
    err = _load(doc)
    return err is None or "holds at most" not in err


def _characters(v: float) -> bool:
    text = yaml.safe_dump(BASE)
    err = _load(text + "#" * (int(v) - len(text) - 1) + "\n")
    return err is None or "characters" not in err


def _nesting(v: float) -> bool:
    depth = int(v)  # brackets: the block-style mapping around them is not counted
    err = _load(yaml.safe_dump(BASE) + "extra: " + "[" * depth + "]" * depth + "\n")
    return err is None or "nested more than" not in err


FILE_PROBES: dict[str, tuple[Callable[[float], bool], bool]] = {
    "time_limit": (_file_key("time_limit", "time_limit"), False),
    "max_robots": (_file_key("max_robots", "max_robots"), True),
    "rooms[].size": (_file_key("rooms[].size", "rooms[0].size[0]"), False),
    "doors[].offset": (_file_key("doors[].offset", "must be between"), False),
    "elements": (_elements, True),
    "characters": (_characters, True),
    "nesting": (_nesting, True),
}


@pytest.mark.parametrize("key", sorted(FILE_PROBES))
def test_every_scenario_file_bound_has_a_row_that_matches_the_reader(key):
    rows = {k.split()[0]: rng for k, rng, *_ in _table("### Scenario files")}
    assert key in rows, f"scenario files: {key} is bounded in the code, no row in docs/cli.md"
    accepts, whole = FILE_PROBES[key]
    assert not check_range(accepts, allowed(rows[key]), whole), rows[key]


def test_no_scenario_file_row_is_for_nothing():
    rows = [k.split()[0] for k, *_ in _table("### Scenario files")]
    assert sorted(rows) == sorted(FILE_PROBES), "docs/cli.md's scenario file rows and the bounds the test knows"


def test_the_range_reader_itself():
    assert allowed("1 … 10,000") == (1, False, 10_000)
    assert allowed("0 … 2⁶³ − 1") == (0, False, 2**63 - 1)
    assert allowed("> 0, ≤ 10⁶") == (0, True, 10**6)
    assert allowed("≥ 0") == (0, False, None) and allowed("≤ 500") == (None, False, 500)
    assert allowed("−100 … 100") == (-100, False, 100)
    assert number("1e-9") == 1e-9 and math.isclose(number("0.99"), 0.99)
    assert check_range(lambda v: 1 <= v <= 10, (1, False, 10), True) == []
    assert check_range(lambda v: 1 <= v <= 11, (1, False, 10), True) != []  # a wrong row is caught
    assert check_range(lambda v: 0 <= v <= 10, (0, True, 10), False) != []
