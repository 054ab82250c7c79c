"""``immunav plugins`` and the ``--arbiter-opt`` / ``--scenario-opt`` options, through the CLI's main()."""

from __future__ import annotations

import pytest

from immunav.framework import Arbiter, Registry, cli
from immunav.framework.cli import plugins as plugins_command


def test_plugins_lists_every_builtin_with_version_origin_and_description(capsys):
    assert cli.main(["plugins"]) == 0
    out = capsys.readouterr().out
    lines = {line.split()[0]: line for line in out.splitlines() if line.startswith("  ")}
    for plugin_id in (
        "random-v0",
        "subsumption-v0",
        "one-door-v0",
        "two-door-v0",
        "cluttered-v0",
        "two-room-v0",
        "arena-v0",
    ):
        assert plugin_id in lines, out
        assert " v0 " in lines[plugin_id] and "built in" in lines[plugin_id]
    assert "Brooks-style layers" in lines["subsumption-v0"]


def test_plugins_lists_a_plugin_that_failed_with_its_error(capsys, monkeypatch):
    from test_registry import FakeDistribution, eps

    broken = FakeDistribution("broken-dist", {"broken-v0": "no_such_module_xyz:Thing"}, version="0.1")
    monkeypatch.setattr(plugins_command, "arbiters", lambda: Registry("arbiter", Arbiter, entry_points=eps(broken)))
    assert cli.main(["plugins"]) == 0
    out = capsys.readouterr().out
    [line] = [ln for ln in out.splitlines() if "broken-v0" in ln]
    assert "broken-dist 0.1" in line and "FAILED TO LOAD" in line and "No module named 'no_such_module_xyz'" in line
    assert "one-door-v0" in out  # the scenarios still list


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--arbiter-opt", "hold_s=soon"], "option hold_s='soon' for arbiter random-v0 must be a number"),
        (["--arbiter-opt", "speed=1"], "unknown option(s) speed for arbiter random-v0; valid options: hold_s"),
        (["--scenario-opt", "door_width=wide"], "option door_width='wide' for scenario one-door-v0 must be a number"),
        (["--scenario-opt", "doors=2"], "unknown option(s) doors for scenario one-door-v0; valid options:"),
        (["--arbiter", "nope"], "unknown arbiter 'nope'; known:"),
    ],
    ids=["arbiter-type", "arbiter-unknown", "scenario-type", "scenario-unknown", "unknown-plugin"],
)
def test_bad_options_are_one_line_errors(argv, message, capsys):
    assert cli.main(["run", "--motion", "kinematic", "--time-limit", "1", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_options_reach_the_plugins(capsys):
    argv = [
        "run",
        "--arbiter",
        "subsumption",
        "--arbiter-opt",
        "escape_turn_deg=25",
        "--scenario",
        "one-door",
        "--scenario-opt",
        "door_width=0.3",
        "--motion",
        "kinematic",
        "--time-limit",
        "60",
        "--json",
    ]
    assert cli.main(argv) == 0
    import json

    row = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert row["passed"] is True and row["arbiter"] == "subsumption"


def test_a_distribution_adds_a_command_through_an_entry_point(capsys, monkeypatch):
    from test_registry import FakeDistribution, eps

    from immunav.framework.cli import Command

    def hello(a) -> int:
        print(f"hello {a.name}")
        return 0

    def configure(ap) -> None:
        ap.add_argument("--name", default="world")

    import sys
    import types

    mod = types.ModuleType("fake_cmd_mod")
    mod.COMMAND = Command("hello", "say hello", configure, hello)
    mod.NOT_A_COMMAND = object()
    monkeypatch.setitem(sys.modules, "fake_cmd_mod", mod)
    dist = FakeDistribution(
        "greeter",
        {"hello": "fake_cmd_mod:COMMAND", "broken": "fake_cmd_mod:NOT_A_COMMAND"},
        version="2.0",
        group="immunav.commands",
    )
    real = cli.metadata.entry_points
    monkeypatch.setattr(
        cli.metadata, "entry_points", lambda group: list(real(group=group)) + list(eps(dist, group="immunav.commands"))
    )
    assert cli.main(["hello", "--name", "robots"]) == 0
    assert "hello robots" in capsys.readouterr().out
    assert cli.main(["plugins"]) == 0
    captured = capsys.readouterr()
    assert "hello" in captured.out and "greeter 2.0" in captured.out
    assert "command 'broken' could not be loaded" in captured.err  # skipped, the others still run
