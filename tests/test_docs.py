"""The docs are reference: the README's first screen is short (what this is, the two commands, a narrow table),
``docs/cli.md`` lists every option ``immunav run --help`` does, and nothing in the code, tests or docs points at
places outside the repository or at its history (issue numbers, branches, commit ranges)."""

from __future__ import annotations

import argparse
import itertools
import re
from pathlib import Path

from immunav.framework.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = [
    "pip install -e . && python benchmarks/paper_table.py",
    "pip install -e '.[test,ray]' -e examples/wall_follower && pytest",
]


def test_the_readme_opens_with_three_lines_the_two_commands_and_a_narrow_table():
    lines = (ROOT / "README.md").read_text().splitlines()
    first_code = next(i for i, ln in enumerate(lines) if ln.startswith("    "))
    pitch = [ln for ln in lines[1:first_code] if ln.strip() and not ln.endswith(":")]
    assert len(pitch) == 3 and all(len(ln) <= 100 and ln.endswith(".") for ln in pitch), pitch  # three sentences
    assert [ln.strip() for ln in lines[first_code : first_code + 2]] == COMMANDS
    table_start = next(i for i in range(first_code, len(lines)) if lines[i].startswith("|"))
    table = list(itertools.takewhile(lambda ln: ln.startswith("|"), lines[table_start:]))
    assert table_start - first_code <= 3 and len(table) >= 3 and max(map(len, table)) <= 100, table


def _run_options() -> set[str]:
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return {a.option_strings[-1] for a in sub.choices["run"]._actions if a.option_strings and a.dest != "help"}


def test_docs_cli_lists_every_option_of_immunav_run():
    text = (ROOT / "docs" / "cli.md").read_text().split("## `immunav run`", 1)[1].split("\n## ", 1)[0]
    listed = {m.group(1) for m in re.finditer(r"^\| `(--[a-z-]+)", text, re.M)}
    assert listed == _run_options()


_INTERNAL = re.compile(
    r"SPEC\.md|SPEC §|\.\./shared|\b[Ii]ssue #?\d+|\bthis branch\b|of_the_" + r"issue|commits up to|the card's"
)


def test_no_code_test_or_doc_refers_outside_the_repository_or_to_its_history():
    files = [ROOT / "README.md", ROOT / "setup.py"]
    for top in ("framework", "agents", "scenarios", "docs", "tests", "benchmarks", "examples"):
        files += [p for p in (ROOT / top).rglob("*") if p.suffix in (".py", ".md", ".yaml", ".toml")]
    found = [
        f"{p.relative_to(ROOT)}:{k}: {ln.strip()}"
        for p in files
        if p != Path(__file__)
        for k, ln in enumerate(p.read_text(encoding="utf-8").splitlines(), 1)
        if _INTERNAL.search(ln)
    ]
    assert found == []
