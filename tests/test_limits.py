"""Work limits (runner/limits.py): inside them simulations are capped, the run past ``runs`` is refused and
batch tasks run in this process; outside them nothing changes."""

from __future__ import annotations

import json

import pytest

from immunav.framework import SimConfig, Simulation, scenarios
from immunav.framework.batch import InProcessExecutor, ProcessExecutor, make_executor
from immunav.framework.cli import main
from immunav.framework.runner.limits import LimitReached, WorkLimits, work_limits

CAP = WorkLimits(cycle_s=2.0, cycles=2, budget_s=4.0, runs=2, in_process=True)


def test_a_simulation_built_inside_is_capped_and_one_outside_is_not():
    cfg = SimConfig(time_limit=100.0, cycles=10)
    with work_limits(CAP):
        inside = Simulation(scenarios().create("one-door-v0"), 1, cfg)
    outside = Simulation(scenarios().create("one-door-v0"), 1, cfg)
    assert (inside.time_limit, inside.config.cycles) == (2.0, 2)
    assert (outside.time_limit, outside.config.cycles) == (100.0, 10)
    assert SimConfig(budget_s=50.0) == Simulation(scenarios().create("one-door-v0"), 1, SimConfig(budget_s=50.0)).config
    with work_limits(CAP):
        assert Simulation(scenarios().create("one-door-v0"), 1, SimConfig(budget_s=50.0)).config.budget_s == 4.0


def test_the_run_past_the_limit_is_refused(capsys):
    argv = ["run", "--arbiter", "random", "--motion", "kinematic", "--json"]
    assert main([*argv, "--episodes", "2"], limits=CAP) == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [r["seed"] for r in rows[:2]] == [0, 1] and all(r["time_s"] <= 2.0 for r in rows[:2])
    with pytest.raises(LimitReached):
        main([*argv, "--episodes", "3"], limits=CAP)


def test_executors_run_in_this_process_only_when_asked():
    with work_limits(CAP):
        ex = make_executor("process", 2)
        assert isinstance(ex, InProcessExecutor)
        assert [o.value for o in ex.imap_unordered(abs, [-1, -2, 3], timeout=5)] == [1, 2, 3]
    with make_executor("process", 1) as ex:
        assert isinstance(ex, ProcessExecutor)
