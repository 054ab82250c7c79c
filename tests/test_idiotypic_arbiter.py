"""The ``idiotypic`` plugin end to end: registered, passes the door, traces, ablation, learning, compare.py."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from immunav.agents.idiotypic import IdiotypicArbiter, IdiotypicConfig, Mapping
from immunav.framework import (
    ConfigError,
    LaserSpec,
    SimConfig,
    Simulation,
    WorldConfig,
    arbiters,
    run_episode,
    scenarios,
)
from immunav.framework.cli import main

HEAVY = SimConfig(world=WorldConfig(laser=LaserSpec(noise_std=0.02), wheel_noise=0.2))


@pytest.fixture(scope="module")
def scen():
    return scenarios().create("one-door-v0")


def test_registered_under_its_id():
    assert arbiters().resolve("idiotypic") == "idiotypic-v1"
    assert arbiters().get("idiotypic") is IdiotypicArbiter


@pytest.mark.parametrize("noise", ["default", "heavy"])
def test_passes_the_door_quickly_without_collision(scen, noise):
    cfg = HEAVY if noise == "heavy" else SimConfig()
    sim = Simulation(scen, 1, cfg)
    arb = IdiotypicArbiter()
    try:
        for seed in range(5):
            m = run_episode(scen, arb, seed, cfg, sim=sim).metrics
            assert m.passed and m.time_s < 30.0 and m.collisions == 0, (seed, m)
    finally:
        sim.close()


def test_same_seed_same_decisions(scen):
    runs = [run_episode(scen, IdiotypicArbiter(), 3, record=True) for _ in range(2)]
    assert runs[0].behaviours == runs[1].behaviours
    np.testing.assert_array_equal(runs[0].trajectory, runs[1].trajectory)


def test_ablation_has_no_antibody_interaction_and_still_passes(scen):
    arb = arbiters().create("idiotypic", {"idiotope": "false"})
    edges = arb.interaction_graph().edges(data="kind")
    assert arb.config.idiotope is False and [k for *_e, k in edges if k == "idiotope"] == []
    assert [k for *_e, k in arbiters().create("idiotypic").interaction_graph().edges(data="kind")].count("idiotope")
    m = run_episode(scen, arb, 1).metrics
    assert m.passed and m.collisions == 0


def test_trace_has_antigens_every_concentration_and_the_winner(scen):
    recs = []
    run_episode(scen, IdiotypicArbiter(), 0, trace=recs.append)
    assert recs
    r = recs[-1]
    assert len([k for k in r if k.startswith("c_")]) == 12 and len([k for k in r if k.startswith("y_")]) == 9
    assert r["winner"] == "reach_target" and r["chosen"] == 6
    assert all(0 < v <= 1 for k, v in r.items() if k.startswith("c_"))


def test_cli_run_with_trace_file(tmp_path, capsys):
    path = tmp_path / "t.jsonl"
    assert main(["run", "--arbiter", "idiotypic", "--seed", "0", "--trace", str(path)]) == 0
    assert "passed" in capsys.readouterr().out
    header, *lines = [json.loads(x) for x in path.read_text().splitlines()]
    assert header["arbiter"] == "idiotypic-v1" and header["arbiter_options"] == {}  # what ran, then each decision
    assert lines[0]["seed"] == 0 and "c_search" in lines[0] and "winner" in lines[0]


def test_bad_options_are_errors_that_name_them(tmp_path):
    with pytest.raises(ConfigError, match="valid options"):
        arbiters().create("idiotypic", {"colour": "red"})
    with pytest.raises(ConfigError, match="time_scale"):
        arbiters().create("idiotypic", {"time_scale": "-1"})
    with pytest.raises(ConfigError, match="cannot read mapping"):
        arbiters().create("idiotypic", {"mapping": str(tmp_path / "missing.json")})


def test_learning_changes_the_mapping_and_it_reloads(scen, tmp_path):
    arb = IdiotypicArbiter(IdiotypicConfig(learn=True, learning_rate=0.05))
    before = arb.mapping.paratope.copy()
    for seed in range(2):
        assert run_episode(scen, arb, seed).metrics.passed
    assert arb.reinforcer.counts["rewards"] + arb.reinforcer.counts["penalties"] > 0
    assert not np.array_equal(before, arb.mapping.paratope)
    path = tmp_path / "learned.json"
    arb.save_mapping(path)
    again = arbiters().create("idiotypic", {"mapping": str(path)})
    np.testing.assert_allclose(again.mapping.paratope, arb.mapping.paratope, atol=1e-6)
    assert np.abs(Mapping.load(path).paratope).max() <= arb.config.affinity_limit


@pytest.mark.slow  # a benchmark's smoke run (~7 s); test_bench_benchmarks keeps a shorter one in the default run
def test_compare_benchmark_runs_small():
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "compare.py"
    spec = importlib.util.spec_from_file_location("compare", path)
    compare = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(compare)
    rows = compare.run(seeds=2, rows=("random-stimulated", "idiotypic", "idiotypic:idiotope=false"), heavy=True)
    by = {(r["arbiter"], r["noise"]): r for r in rows}
    full = by[("idiotypic", "default")]
    assert full["success_rate"] == 1.0 and full["collisions_per_episode"] == 0
    assert full["time_ratio_vs_rs"] < 1 and 0 <= full["idiotope_changed_share"] <= 1
    assert by[("idiotypic", "heavy")]["success_rate"] == 1.0
    assert "idiotope_changed_share" not in by[("idiotypic:idiotope=false", "default")]
    assert "| idiotypic" in compare.format_table(rows)


def test_idiotypic_v0_keeps_its_first_defaults_and_plays_as_they_do():
    from immunav.framework import SimConfig, WorldConfig, run_episode, scenarios

    v0, v1 = arbiters().create("idiotypic-v0"), arbiters().create("idiotypic")
    assert (v0.config.time_scale, v0.config.stall) == (3.0, False)
    assert (v1.config.time_scale, v1.config.stall) == (0.5, True) and arbiters().resolve("idiotypic") == "idiotypic-v1"
    scen, cfg = scenarios().create("dead-end-v0"), SimConfig(world=WorldConfig(motion="kinematic"))
    explicit = arbiters().create("idiotypic-v1", {"time_scale": "3", "stall": "false"})
    for seed in (0, 1):
        a = run_episode(scen, arbiters().create("idiotypic-v0"), seed, cfg, record=True)
        b = run_episode(scen, explicit, seed, cfg, record=True)
        assert a.metrics == b.metrics and np.array_equal(a.trajectory, b.trajectory)
