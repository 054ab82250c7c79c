"""benchmarks/learning.py: its control is exactly the learning-off arbiter; a tiny run of the curves and the sweep."""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path

import pytest

from immunav.framework import Protocol, SimConfig, arbiters, run_cycles, scenarios
from immunav.framework.batch import run_job

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def learning():
    spec = importlib.util.spec_from_file_location("bench_learning", ROOT / "benchmarks" / "learning.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


DIRECT = {"hand": {}, "naive": {"mapping": "naive", "naive_seed": 3}}


@pytest.mark.parametrize("start", ["hand", "naive"])
def test_the_control_is_the_learning_off_arbiter_and_differs_from_learning_in_learn_only(learning, start):
    conds = learning.conditions({start: 1}, first_seed=3)
    jobs = learning.plan(conds, cycles=2, first_seed=3)
    (control,) = jobs[f"{start}, no learning"]
    (learner,) = jobs[f"{start}, learning"]
    assert conds[f"{start}, no learning"][1] is False and conds[f"{start}, learning"][1] is True
    off, on = control.spec.members[0], learner.spec.members[0]
    direct = arbiters().create("idiotypic", DIRECT[start])
    assert off.id == on.id == "idiotypic-v1"
    assert off.options == dataclasses.asdict(direct.config) and off.options["learn"] is False
    assert {k: v for k, v in on.options.items() if k != "learn"} == {
        k: v for k, v in off.options.items() if k != "learn"
    }
    assert on.options["learn"] is True
    assert control.seed == learner.seed == 3 and control.spec.sim == learner.spec.sim


@pytest.mark.parametrize("start", ["hand", "naive"])
def test_the_controls_runs_equal_the_learning_off_arbiter_run_directly(learning, start):
    """Bit for bit: the benchmark's control job, as its workers run it, against the arbiter run by hand."""
    cfg = SimConfig(protocol=Protocol(cycles=2, time_limit=6.0))
    jobs = learning.plan(learning.conditions({start: 1}, first_seed=3), cycles=2, first_seed=3, time_limit=6.0)
    got = run_job(jobs[f"{start}, no learning"][0].to_dict(), reuse=False)["metrics"]
    direct = arbiters().create("idiotypic", {**DIRECT[start], "learn": False})
    want = run_cycles(scenarios().create("one-door-v0"), direct, 3, cfg).metrics
    assert got["per_cycle"] == list(want.per_cycle) and got["fitness"] == want.fitness
    assert got["collisions"] == want.collisions and got["passes"] == want.passes
    if start == "naive":  # and the comparison can fail: learning on changes these very runs
        learnt = run_job(jobs["naive, learning"][0].to_dict(), reuse=False)["metrics"]
        assert learnt["per_cycle"] != got["per_cycle"]


def test_learning_specs_add_learn_and_the_options_to_the_control(learning):
    assert learning.control_spec("hand", 5) == "idiotypic"
    assert learning.learning_spec("hand", 5, "tie_tol=0.01") == "idiotypic:learn=true,tie_tol=0.01"
    assert learning.learning_spec("naive", 5) == "idiotypic:mapping=naive,naive_seed=5,learn=true"
    assert learning.sweep_spec("naive", 5, 0.0, 3) == "idiotypic:mapping=naive,naive_seed=5,time_scale=3"
    assert learning.sweep_spec("hand", 5, 0.04, 0.5) == "idiotypic:time_scale=0.5,learn=true,learning_rate=0.04"
    with pytest.raises(ValueError, match=r"'tabula'.*hand, naive"):
        learning.control_spec("tabula", 0)
    with pytest.raises(ValueError, match="--sweep-rates 'a,b'"):
        learning.parse_floats("a,b", "--sweep-rates")
    with pytest.raises(ValueError, match=r"\[0, 100\]"):
        learning.parse_floats("0.1,-1", "--sweep-rates")


@pytest.mark.slow
def test_a_tiny_run_reports_every_start_with_its_control_and_the_sweep(learning, tmp_path):
    res = learning.run(runs=2, cycles=10, long_cycles=0, workers=1, time_limit=6.0, db=tmp_path / "l.sqlite")
    keys = {"early_time_s", "late_time_s", "early_pass_rate", "late_pass_rate", "collisions_early", "collisions_late"}
    for start in ("hand", "naive"):
        assert set(res[start]) == keys | {"control"} and set(res[start]["control"]) == keys
        off = res["conditions"][f"{start}, no learning"]
        assert res[start]["control"]["early_time_s"] == off["early_time_s"] and off["runs"] == 2
        assert len(off["curve_time_ci"]) == len(off["curve_pass_ci"]) == 10
        assert all(lo <= m <= hi for m, (lo, hi) in zip(off["curve_time_s"], off["curve_time_ci"]))
    assert {"a_hand_learning_no_worse", "b_naive_late_half_of_early", "b_naive_collisions_falling"} <= set(
        res["targets"]
    )
    assert "targets:" in learning.format_result(res)
    assert learning.plot(res, tmp_path / "curves.png").stat().st_size > 1000
    sw = learning.sweep([0.0, 0.04], [0.5, 3.0], runs=1, cycles=10, workers=1, time_limit=6.0)
    assert [(c["time_scale"], c["learning_rate"]) for c in sw["cells"]] == [
        (0.5, 0.0),
        (0.5, 0.04),
        (3.0, 0.0),
        (3.0, 0.04),
    ]
    assert all(0 <= c["pass_rate"] <= 1 and c["runs"] == 1 for c in sw["cells"])
    assert "learning rate" in learning.format_sweep(sw)
    assert learning.plot_sweep(sw, tmp_path / "sweep.png").stat().st_size > 1000
