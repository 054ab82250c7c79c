"""One base for every user-facing error (immunav.framework.errors), the old bases kept, and the command line's
one table of exit codes: ``main`` catches the base once and exits with its kind's code."""

from __future__ import annotations

import pytest

from immunav.agents.idiotypic.mappings import MappingError
from immunav.agents.idiotypic.training import TrainError
from immunav.agents.policy.mlp import PolicyFileError
from immunav.framework import cli
from immunav.framework.batch import BackendError, StoreError
from immunav.framework.cli import Command, UsageError
from immunav.framework.errors import EXIT_CODES, DataError, ImmunavError, InputError, PluginFailure, exit_code
from immunav.framework.plugins.config import ConfigError
from immunav.framework.plugins.registry import PluginError
from immunav.framework.plugins.scenario import ScenarioError
from immunav.framework.plugins.scenario_file import ScenarioFileError
from immunav.framework.sim.world import DisplayError
from immunav.framework.testing import ConformanceError
from immunav.framework.viz.plots import TraceError
from immunav.framework.viz.video import VideoError

OLD_BASES = [
    (PluginError, LookupError),
    (ScenarioError, ValueError),
    (ConfigError, ValueError),
    (ScenarioFileError, ConfigError),
    (TraceError, ValueError),
    (VideoError, ValueError),
    (DisplayError, RuntimeError),
    (BackendError, RuntimeError),
    (PolicyFileError, ValueError),
    (MappingError, ValueError),
    (TrainError, ValueError),
    (ConformanceError, AssertionError),
    (StoreError, Exception),
    (UsageError, Exception),
]
CODES = [
    (UsageError, 2),
    (ConfigError, 2),
    (PluginError, 2),
    (StoreError, 2),
    (TraceError, 2),
    (PolicyFileError, 2),
    (DisplayError, 2),
    (ConformanceError, 1),
    (PluginFailure, 1),
]


@pytest.mark.parametrize("cls,old", OLD_BASES, ids=lambda v: v.__name__)
def test_every_user_error_is_an_immunav_error_and_keeps_its_old_base(cls, old):
    assert issubclass(cls, ImmunavError) and issubclass(cls, old)


@pytest.mark.parametrize("cls,code", CODES, ids=lambda v: getattr(v, "__name__", str(v)))
def test_the_exit_code_of_each_kind_comes_from_the_one_table(cls, code):
    assert exit_code(cls("x")) == code
    assert set(EXIT_CODES) == {ImmunavError, InputError, DataError, PluginFailure}


@pytest.mark.parametrize(
    "exc,code", [(StoreError("the db is locked"), 2), (PluginFailure("plugin x broke its contract"), 1)]
)
def test_main_prints_one_line_and_exits_with_the_kind_s_code(monkeypatch, capsys, exc, code):
    def handler(a):
        raise exc

    class Installed(cli._Commands):  # only the command "boom", as if it were the one installed
        def __init__(self) -> None:
            self.entry_points, self.names = [], ["boom"]
            self._loaded = {"boom": Command("boom", "raises", lambda ap: None, handler)}

    monkeypatch.setattr(cli, "_Commands", Installed)
    assert cli.main(["boom"]) == code
    err = capsys.readouterr().err
    assert err == f"immunav boom: error: {exc}\n"
