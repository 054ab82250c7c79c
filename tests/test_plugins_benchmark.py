"""benchmarks/compare.py smoke-runs small with the plugin rows (subsumption, wall-follower) and --scenarios."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from immunav.framework import arbiters


def _compare():
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "compare.py"
    spec = importlib.util.spec_from_file_location("compare_for_plugins", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_default_rows_include_the_plugins_that_are_installed():
    rows = _compare().default_rows()
    assert "subsumption" in rows
    assert ("wall-follower" in rows) == ("wall-follower" in arbiters())


@pytest.mark.slow
def test_compare_runs_rows_on_several_scenarios(capsys):
    compare = _compare()
    assert compare.main(["--seeds", "1", "--rows", "subsumption", "--scenarios", "two-door-v0", "two-room-v0"]) == 0
    out = capsys.readouterr().out
    assert "two-door-v0, primitive behaviours" in out and "two-room-v0, primitive behaviours" in out
    assert out.count("| subsumption") == 2
    [row] = compare.run(seeds=1, rows=("subsumption",), scenario="cluttered-v0", behaviours="assisted")
    assert row["scenario"] == "cluttered-v0" and row["behaviours"] == "assisted" and row["success_rate"] == 1.0
