"""Smoke runs of the env benchmarks, small (their figures are measured by running them, not here)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"bench_{name}", ROOT / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_rewards_benchmark_gives_each_policys_return_under_each_option():
    res = _load("rewards").run(seeds=2, max_episode_s=10.0, motion="kinematic")
    search = res["always-search"]
    if search["passed"] == 0:  # no collision, no pass: 10 s of time and the failure, nothing else
        assert search["fitness"]["mean"] == pytest.approx(-(0.001 * 10 + 0.8))
        assert search["success"]["mean"] == 0.0
    two = res["two-line"]
    assert two["passed"] == 1.0 and two["progress"]["mean"] > 5.0 > search["progress"]["mean"]
    assert 0 < two["success"]["mean"] <= 1


@pytest.mark.slow
def test_startup_benchmark_reports_its_three_figures_and_no_heavy_import():
    res = _load("startup").run(repeats=1)
    assert set(res) >= {"help_s", "import_s", "first_make_s"}
    assert all(res[k] > 0 for k in ("help_s", "import_s", "first_make_s"))
    assert res["modules"] == dict.fromkeys(("numba", "networkx", "gymnasium", "pettingzoo"), False)
