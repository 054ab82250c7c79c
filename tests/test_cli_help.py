"""``immunav --help`` built from each command's one-line help read from its source: the same text as the parser
with every command loaded, no command module (nor numpy) imported; a command runs with only its own module."""

from __future__ import annotations

import contextlib
import io
import json
import subprocess
import sys
from importlib import metadata

import pytest

from immunav.framework import cli
from immunav.framework.cli.summaries import source_file, static_help


def _main_out(argv: list[str]) -> tuple[int, str]:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = cli.main(argv)
    return code, buf.getvalue()


@pytest.mark.parametrize("argv", [["--help"], ["-h"], ["-v", "--help"], ["-h", "run"], ["--debug", "--he", "run"]])
def test_the_help_is_the_text_of_the_parser_with_every_command_loaded(argv):
    code, out = _main_out(argv)
    assert code == 0
    assert out == cli.build_parser(cli.commands()).format_help()
    assert all(f"    {name} " in out for name in cli.commands())


def test_a_commands_own_help_and_errors_are_unchanged(capsys):
    code, out = _main_out(["run", "--help"])
    full = cli.build_parser(cli.commands())
    sub = next(a for a in full._actions if isinstance(a.choices, dict)).choices
    assert code == 0 and out == sub["run"].format_help()
    assert cli.main(["nosuch"]) == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'nosuch'" in err and all(f"'{name}'" in err for name in cli.commands())
    assert cli.main([]) == 2 and "the following arguments are required: COMMAND" in capsys.readouterr().err


def test_every_installed_commands_summary_is_read_from_its_source_as_it_loads():
    eps = metadata.entry_points(group=cli.GROUP)
    assert {ep.name for ep in eps} >= {"run", "bench", "report", "plot", "graph", "plugins", "train"}
    for ep in eps:
        assert static_help(ep.value) == ep.load().help, ep.value


_PROBE = """
import contextlib, io, json, sys
from importlib import metadata
from immunav.framework import cli
with contextlib.redirect_stdout(io.StringIO()):
    code = cli.main({argv!r})
mods = [ep.value.partition(":")[0] for ep in metadata.entry_points(group=cli.GROUP)]
print(json.dumps({{"code": code, "loaded": sorted(m for m in mods if m in sys.modules), "numpy": "numpy" in sys.modules}}))
"""


def _probe(argv: list[str]) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", _PROBE.format(argv=argv)], capture_output=True, text=True, check=True, timeout=300
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_the_help_imports_no_command_module_and_a_command_only_its_own():
    assert _probe(["--help"]) == {"code": 0, "loaded": [], "numpy": False}
    run = _probe(["run", "--help"])
    assert run["code"] == 0 and run["loaded"] == ["immunav.framework.cli.run"]


def _write(tmp_path, monkeypatch, name: str, text: str) -> str:
    (tmp_path / f"{name}.py").write_text(text)
    monkeypatch.syspath_prepend(str(tmp_path))
    return f"{name}:COMMAND"


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ('from x import Command\nCOMMAND = Command("a", "the help", f, g)\n', "the help"),
        ('import x\nCOMMAND = x.Command("a", help="kw " "joined", configure=f, handler=g)\n', "kw joined"),
        ('HELP = "h"\nCOMMAND = Command("a", HELP, f, g)\n', None),  # not a literal: the module is imported
        ('COMMAND = Command("a", "first", f, g)\ndef COMMAND(): pass\n', None),  # rebound
        ('COMMAND = Command("a", "first", f, g)\nCOMMAND, X = 1, 2\n', None),
        ('COMMAND = Command("a", "first", f, g)\nfrom y import COMMAND\n', None),
        ('COMMAND = Other("a", "first", f, g)\n', None),
        ("COMMAND = Command(\n", None),  # a syntax error
        ("X = 1\n", None),
    ],
)
def test_a_summary_is_read_only_from_a_plain_literal_assignment(tmp_path, monkeypatch, source, expected):
    value = _write(tmp_path, monkeypatch, f"cmdmod_{abs(hash(source))}", source)
    assert static_help(value) == expected
    assert static_help("no_such_module_here:COMMAND") is None and static_help("json:") is None


def test_finding_a_source_imports_no_package(tmp_path, monkeypatch):
    pkg = tmp_path / "lazypkg"
    (pkg / "inner").mkdir(parents=True)
    (pkg / "__init__.py").write_text("raise RuntimeError('imported')\n")
    (pkg / "inner" / "__init__.py").write_text("raise RuntimeError('imported')\n")
    (pkg / "inner" / "cmd.py").write_text('COMMAND = Command("x", "deep help", f, g)\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    assert source_file("lazypkg.inner.cmd") == pkg / "inner" / "cmd.py"
    assert static_help("lazypkg.inner.cmd:COMMAND") == "deep help"
    assert "lazypkg" not in sys.modules
