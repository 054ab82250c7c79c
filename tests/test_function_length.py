"""Every function of the package is at most 60 lines (a function a reader can hold at once), but for the
argparse tables below, which are one declaration per option."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAX_LINES = 60
ARGPARSE_TABLES = {
    "framework/cli/bench.py::_configure",
    "agents/idiotypic/train_cli.py::_configure",
}


def _long_functions() -> dict[str, int]:
    out = {}
    for top in ("framework", "agents", "scenarios"):
        for path in sorted((ROOT / top).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    lines = node.end_lineno - node.lineno + 1  # type: ignore[operator]
                    if lines > MAX_LINES:
                        out[f"{path.relative_to(ROOT).as_posix()}::{node.name}"] = lines
    return out


def test_every_function_is_at_most_60_lines_but_the_argparse_tables():
    long = {k: v for k, v in _long_functions().items() if k not in ARGPARSE_TABLES}
    assert not long, f"functions over {MAX_LINES} lines: {long}"


def test_the_argparse_tables_are_argparse_tables():
    for name in ARGPARSE_TABLES:
        path, _, func = name.partition("::")
        node = next(n for n in ast.walk(ast.parse((ROOT / path).read_text())) if getattr(n, "name", None) == func)
        calls = [c for c in ast.walk(node) if isinstance(c, ast.Call)]
        options = [c for c in calls if getattr(c.func, "attr", "") == "add_argument"]
        assert len(options) >= len(calls) // 3, f"{name} is not mostly add_argument calls"
