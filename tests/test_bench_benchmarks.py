"""Smoke runs of the batch benchmarks, small (their figures are measured by running them, not here)."""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"bench_{name}", ROOT / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_parallel_benchmark_reports_both_worker_counts():
    res = _load("parallel").run(episodes=4, workers=(1, 2), time_limit=20.0)
    one, two = res["rows"]
    assert (one["workers"], two["workers"]) == (1, 2) and one["episodes"] == two["episodes"] == 4
    for r in (one, two):  # the figures are what the timings say
        assert r["episodes_per_s"] == pytest.approx(r["episodes"] / r["wall_s"], rel=0.01)
    assert res["speedup"] == pytest.approx(two["episodes_per_s"] / one["episodes_per_s"], abs=0.01)
    assert res["meets_target"] == (res["speedup"] >= res["target"])
    # both ran the very same episodes: the same simulated seconds in all
    assert one["simulated_s_per_s"] * one["wall_s"] == pytest.approx(two["simulated_s_per_s"] * two["wall_s"], rel=0.01)


@pytest.mark.slow
def test_paper_table_puts_the_paper_beside_ours(tmp_path):
    mod = _load("paper_table")
    res = mod.run(runs=2, cycles=2, db=tmp_path / "p.sqlite")
    a = res["arbiters"]
    assert set(a) == {"idiotypic", "idiotypic, no learning", "random", "random-stimulated", "lookup"}
    assert a["idiotypic"]["runs"] == 2 and a["idiotypic"]["cycles"] == 4
    assert a["idiotypic"]["total_collisions"] == 0 and a["idiotypic"]["passes"] == 4
    assert a["random"]["mean_run_min"] > a["idiotypic"]["mean_run_min"] > 0
    text = mod.format_result(res)
    assert "17 min" in text and "25 min" in text and "ratio random / immune: paper 1.47x" in text
    again = mod.run(runs=2, cycles=2, db=tmp_path / "p.sqlite")  # from the store: the same figures
    assert again["arbiters"] == a


@pytest.mark.slow
def test_learning_benchmark_reports_curves_and_targets(tmp_path):
    mod = _load("learning")
    res = mod.run(runs=2, cycles=10, long_cycles=3, time_limit=20.0)
    assert set(res["conditions"]) == {"hand, learning", "hand, no learning", "naive, learning", "naive, no learning"}
    for key in ("hand", "naive"):
        assert set(mod.KEYS) <= set(res[key]) and set(res[key]["control"]) == set(mod.KEYS)
    assert len(res["conditions"]["hand, learning"]["curve_time_s"]) == 10
    assert res["long"]["cycles"] == 3 and res["long"]["at_limit"] == 0
    assert res["long"]["max_drift"] <= res["long"]["bound"] + 1e-9
    assert set(res["targets"]) >= {
        "a_hand_learning_no_worse",
        "b_naive_late_half_of_early",
        "b_naive_collisions_falling",
        "c_no_affinity_at_clip",
        "c_first_cycle_still_passes",
    }
    assert "targets:" in mod.format_result(res)
    assert mod.plot(res, tmp_path / "curve.png").stat().st_size > 1000


@pytest.mark.slow
def test_ablation_benchmark_pairs_every_cell():
    mod = _load("ablation")
    res = mod.run(seeds=2, cycles=1, scenarios=("one-door-v0",))
    block = res["scenarios"]["one-door-v0"]
    assert len(block["cells"]) == 5 and all(c["cycles"] == 2 for c in block["cells"].values())
    assert "lookup (no dynamics)" in block["cells"]
    assert block["tests"][-1]["comparison"] == "network vs lookup, no learning"
    assert next(t["comparison"] for t in block["tests"]) == "idiotope on vs off, no learning"
    assert all(0 <= t["wilcoxon_p"] <= 1 for t in block["tests"])
    assert block["cells"]["idiotope on, learning off"]["idiotope_changed_share"] is not None
    assert "Wilcoxon p" in mod.format_result(res)


def test_compare_benchmark_json_keeps_one_entry_per_arbiter():
    mod = _load("compare")
    rows = mod.run(seeds=2, rows=("random-stimulated", "idiotypic"), behaviours="primitive")
    assert [r["arbiter"] for r in rows] == ["random-stimulated", "idiotypic"]
    assert all(
        {"arbiter", "success_rate", "mean_time_s", "collisions_per_episode", "mean_fitness"} <= set(r) for r in rows
    )
    assert rows[0]["time_ratio_vs_rs"] == 1.0 and set(mod.targets(rows)) == set(mod.TARGETS)


@pytest.mark.slow
def test_offline_benchmark_trains_three_ways_and_judges_five_rows_held_out():
    mod = _load("offline")
    res = mod.run(popsize=2, generations=1, batch=1, select=1, time_limit=20.0, holdout_seeds=2, measure_speed=False)
    assert set(res["training"]) == {"optimised from naive", "optimised from hand", "optimised, idiotope off"}
    assert set(res["held_out"]) == {
        "hand-designed",
        "optimised from naive",
        "optimised from hand",
        "optimised from hand + online reinforcement",
        "optimised, idiotope off",
    }
    for by in res["held_out"].values():
        assert set(by) == set(mod.HELD_OUT) and all(b["runs"] == 2 for b in by.values())
    assert res["best_optimised"] in res["training"] and set(res["targets"]) == {
        "naive_reaches_hand_on_one_door",
        "best_passes_98_everywhere",
        "best_collisions_005_everywhere",
    }
    assert "held-out seeds 0–1" in mod.format_result(res)


@pytest.mark.slow
def test_offline_budget_trains_each_budget_and_judges_it_held_out(monkeypatch):
    mod = _load("offline_budget")
    monkeypatch.setattr(mod, "POPSIZE", 2)
    monkeypatch.setattr(mod, "HARD_ROOMS", ("dead-end-v0",))
    res = mod.run(budgets=(2, 4), holdout_seeds=2, hard_seeds=2, runs=2, cycles=2, workers=1)
    b = res["budget"]["budgets"]
    assert [b[k]["training"]["evaluations"] for k in ("2", "4")] == [2, 4]
    assert [len(b[k]["training"]["history"]) for k in ("2", "4")] == [1, 2]  # generations = budget / popsize
    for row in b.values():
        h = row["held_out"]
        assert h["runs"] == 2 and 0 <= h["passes"] <= h["cycles"] == 2
        assert h["reaches_hand"] == (h["mean_fitness"] >= res["budget"]["hand"]["fitness_ci"][0])
    assert set(res["hard"]["rooms"]) == {"dead-end-v0"} and res["hard"]["budget"] == 4
    assert 0.0 <= res["hard"]["rooms"]["dead-end-v0"]["fisher_p"] <= 1.0
    rows = res["twotimescale"]["rows"]
    assert len(rows) == 5 and all(r["runs"] == 2 and r["cycles"] == 4 for r in rows.values())
    assert rows["both (optimised, learning)"]["mann_whitney_p_vs_both"] == 1.0
    text = mod.format_result(res)
    assert "two timescales" in text and "naive, 4 candidates" in text


@pytest.mark.slow  # a benchmark's smoke run (~5 s)
def test_throughput_benchmark_reports_its_ratios_from_its_own_figures():
    res = _load("throughput").run(episodes=1, repeats=1, time_limit=5.0)
    for key in ("rtf_full", "rtf_bare", "rtf_kinematic", "rtf_full_361_beams"):
        assert res[key] > 0
    assert res["ratio"] == pytest.approx(res["rtf_full"] / res["rtf_bare"])
    assert res["cost_361_beams"] == pytest.approx(res["rtf_full"] / res["rtf_full_361_beams"])
    im = res["idiotypic"]
    assert im["ratio"] == pytest.approx(im["rtf_full"] / im["rtf_bare"]) and im["rtf_kinematic"] > 0
    multi = _load("throughput").run_multi([1, 3], seconds=1.0, repeats=1)
    for motion in ("dynamic", "kinematic"):
        one, three = multi[motion]
        assert (one["robots"], three["robots"]) == (1, 3)
        assert three["robot_s_per_s"] == pytest.approx(3 * three["rtf"], rel=0.05)  # 1 s: nobody passed
        assert three["scaling"] == pytest.approx(three["robot_s_per_s"] / one["robot_s_per_s"])
        assert three["meets_scaling_target"] == (three["scaling"] >= 0.5)


@pytest.mark.slow
def test_episodes_benchmark_reports_its_figures_and_targets():
    mod = _load("episodes")
    res = mod.run(seeds=3, repeats=1, cycles=2, memory_episodes=4)
    assert res["episodes_per_s_dynamic"] > 0 and res["episodes_per_s_kinematic"] > 0
    assert res["kinematic_over_dynamic"] == pytest.approx(
        res["episodes_per_s_kinematic"] / res["episodes_per_s_dynamic"], rel=0.01
    )
    assert res["ratio_to_bare_dynamic"] == pytest.approx(res["rtf_dynamic"] / res["rtf_bare_dynamic"], rel=0.01)
    assert res["ratio_to_stepping_only"] <= res["ratio_to_bare_dynamic"] + 1e-9  # stepping alone is the faster bound
    step, bare = res["us_per_step_dynamic"], res["us_per_step_bare"]
    # (each figure rounded to 0.1 or 0.001: tolerances a little over their rounding's worst case)
    assert step == pytest.approx(1e5 / res["rtf_dynamic"], rel=2e-3) and bare > 0  # a control step: 0.1 s
    assert res["overhead_us_per_step"] == pytest.approx(bare / res["ratio_to_bare_dynamic"] - bare, abs=0.5)
    assert res["overhead_us_per_step"] == pytest.approx(step - bare, abs=1.0)  # one pass: the same thing
    allowed = res["overhead_allowed_us_per_step"]
    assert allowed == pytest.approx(bare / mod.TARGETS["ratio_to_bare_dynamic"][1] - bare, abs=0.2)
    if abs(res["ratio_to_bare_dynamic"] - 0.75) > 3e-3:  # (not within the rounding of the target)
        assert (res["overhead_us_per_step"] <= allowed) == (res["ratio_to_bare_dynamic"] >= 0.75)
    free = res["us_per_step_without_decisions"]  # one pass: the ratio of its rates
    assert free == pytest.approx(1e5 / (res["ratio_without_decisions"] * res["rtf_bare_dynamic"]), rel=0.01)
    assert res["world_setup_ms"] > 0 and res["setup_ms"] > 0 and res["decision_us"] > 0
    assert res["memory_episodes"] == 4 and "memory_growth_mb" in res
    assert set(res["meets_targets"]) == set(mod.TARGETS)
    text = mod.format_result(res)
    assert "one idiotypic decision" in text and "seeds 0..2" in text


def test_teams_benchmark_reports_each_team_with_its_figures():
    res = _load("teams").run(
        seeds=2,
        sizes=(1, 2),
        arbiters=("subsumption",),
        scenarios=("one-door-v0",),
        mixed=("subsumption", "random-stimulated"),
        motion="kinematic",
        time_limit=60.0,
        workers=1,
    )
    rows = {r["team"]: r for r in res["rows"]}
    assert set(rows) == {"1x subsumption-v0", "2x subsumption-v0", "subsumption-v0+random-stimulated-v0"}
    for r in rows.values():
        assert r["runs"] == 2 and r["pass_rate"] == r["all_passed"] / 2
        assert r["ci95"][0] <= r["pass_rate"] <= r["ci95"][1]
        assert (r["mean_last_pass_s"] is None) == (r["all_passed"] == 0)
    assert rows["1x subsumption-v0"]["robot_collisions_per_robot"] == 0  # alone, there is no one to hit
    assert "all passed (95 % CI)" in _load("teams").format_table(res)


def test_throughput_bare_loop_replays_the_very_episodes_it_is_compared_with():
    """The ratio full/bare means something only if the bare loop redoes the same physics: the recorded wheel
    commands replayed with PyBullet alone bring the robot to the very pose the full loop did, in the same
    simulated time."""
    from immunav.framework import SimConfig, Simulation, arbiters, scenarios
    from immunav.framework.sim.quiet import pybullet as p

    mod = _load("throughput")
    sim = Simulation(scenarios().create("one-door-v0"), 1, SimConfig(time_limit=5.0))
    try:
        recorded: list = []
        ends = []
        for seed in (0, 1):
            full_s, _ = mod._full(sim, arbiters().create("random"), [seed], recorded)
            ends.append(p.getBasePositionAndOrientation(sim.world.body(0), physicsClientId=sim.world.client))
        for seed, cmds, end in zip((0, 1), recorded, ends):
            bare_s, _ = mod._bare(sim, [seed], [cmds])
            assert bare_s == pytest.approx(full_s) == pytest.approx(5.0)  # nobody passes in 5 s: the whole limit
            pose = p.getBasePositionAndOrientation(sim.world.body(0), physicsClientId=sim.world.client)
            assert np.allclose(np.concatenate(pose), np.concatenate(end), atol=1e-9), (seed, pose, end)
    finally:
        sim.close()


def test_episodes_bare_replay_redoes_the_workloads_physics():
    """The same for ``episodes.py``: its bare replay (the world rebuilt at the recorded start, the recorded
    commands stepped) ends each episode at the pose the idiotypic workload did, in the same simulated time."""
    from immunav.framework import Simulation, scenarios
    from immunav.framework.sim.quiet import pybullet as p

    mod = _load("episodes")
    cfg = dataclasses.replace(mod._config("dynamic"), time_limit=3.0)  # stopped before the door: the body stays
    sim = Simulation(scenarios().create("one-door-v0"), 1, cfg)
    try:
        for seed in (0, 1):
            recorded: list = []
            work_s, _ = mod._episodes(sim, [seed], recorded)
            end = p.getBasePositionAndOrientation(sim.world.body(0), physicsClientId=sim.world.client)
            bare_s, _wall, _stepping = mod._bare(sim, recorded)
            pose = p.getBasePositionAndOrientation(sim.world.body(0), physicsClientId=sim.world.client)
            assert bare_s == pytest.approx(work_s) == pytest.approx(3.0)
            assert np.allclose(np.concatenate(pose), np.concatenate(end), atol=1e-9), (seed, pose, end)
    finally:
        sim.close()


def test_rooms_benchmark_fills_every_cell_and_tests_the_reference_against_the_others(tmp_path):
    mod = _load("rooms")
    assert mod.split_arbiters("lookup,idiotypic:stall=false,time_scale=3,subsumption") == [
        "lookup",
        "idiotypic:stall=false,time_scale=3",
        "subsumption",
    ]
    res = mod.run(("one-door-v0",), ("lookup", "idiotypic"), seeds=2, first_seed=1000, workers=1)
    assert [c["arbiter"] for c in res["cells"]] == ["lookup", "idiotypic"]
    for c in res["cells"]:
        assert {"scenario", "success_rate", "mean_time_s", "mean_pass_time_s", "collisions_per_episode"} <= set(c)
        assert c["success_rate"] == 1.0 and c["success_ci"][0] < 1.0 == c["success_ci"][1]
    assert 0 <= res["cells"][1]["differs_argmax_share"] <= 1 and "differs_argmax_share" not in res["cells"][0]
    assert {(t["a"], t["b"], t["test"]) for t in res["tests"]} == {
        ("idiotypic", "lookup", "wilcoxon"),
        ("idiotypic", "lookup", "mcnemar"),
    }
    assert all(0 <= t["p"] <= 1 and t["better"] in ("a", "b", "tie") for t in res["tests"])
    lo, hi = res["iqm"][0]["iqm_ci"]
    assert lo <= res["iqm"][0]["iqm_time_s"] <= hi
    assert "IQM time" in mod.format_result(res)


def test_rooms_statistics_are_the_textbook_ones():
    import numpy as np

    mod = _load("rooms")
    assert mod.iqm(np.arange(8.0)) == 3.5  # the middle half: 2, 3, 4, 5
    assert mod.mcnemar([True] * 10, [False] * 10) == pytest.approx(2 * 0.5**10)
    assert mod.mcnemar([True, False], [True, False]) == 1.0
    point, lo, hi = mod.stratified_iqm([np.full(5, 2.0), np.full(5, 4.0)])
    assert point == lo == hi == 3.0


def test_shared_policy_benchmark_pairs_the_robots_of_each_team():
    mod = _load("shared_policy")
    res = mod.run(arbiters=("idiotypic", "random"), robots=2, seeds=2, time_limit=5.0)
    hand, rand = res["teams"]
    assert (hand["robot_episodes"], rand["robot_episodes"]) == (4, 4) and hand["arenas"] == 2
    assert hand["robots_passed"] == sum(hand["passed"]) and len(rand["fitness"]) == 4
    lo, hi = rand["ci95"]
    assert lo <= rand["pass_rate"] <= hi and 0 <= rand["vs_first"]["mcnemar_p"] <= 1
    assert res["pairs"] == [{"a": "idiotypic", "b": "random", **rand["vs_first"]}]
    assert mod.mcnemar([True] * 8, [False] * 8) == pytest.approx(2 / 256)  # all 8 discordant one way
    assert "robots passed (95 % CI)" in mod.format_table(res)
    with pytest.raises(ValueError, match="holds at most 4 robots"):
        mod.run(arbiters=("idiotypic",), robots=5, seeds=1)


def test_offline_budget_exports_the_mapping_its_evaluations_played(tmp_path):
    import json

    from immunav.agents.idiotypic.mappings import Mapping, naive_mapping
    from immunav.agents.idiotypic.training import _items, decode
    from immunav.framework.errors import DataError

    mod = _load("offline_budget")
    start = naive_mapping(0)
    vector = [float(v) for v in np.random.default_rng(3).uniform(-10, 10, 108)]  # more digits than a file keeps
    final = {"pick": "final mean", "scores": {"start": 0.0, "best seen": 0.1, "final mean": 0.2}, "vector": vector}
    state = {"settings": {"optimise": "paratope", "init": "naive"}, "start": start.to_dict(), "final": final}
    (tmp_path / "s.state").write_text(json.dumps(state))
    written = mod.export_mapping(tmp_path / "s.state", tmp_path / "m.json")
    loaded = Mapping.load(tmp_path / "m.json")
    settings = mod._settings("naive", 1, ("one-door-v0",), 1, 60.0, "kinematic")
    played = Mapping.from_dict(_items(decode(vector, start, "paratope"), settings, ["one-door-v0"], [0])[0]["mapping"])
    assert np.array_equal(loaded.paratope, played.paratope) and np.array_equal(written.paratope, played.paratope)
    assert np.array_equal(loaded.idiotope, played.idiotope) and loaded.provenance["pick"] == "final mean"
    assert not np.array_equal(loaded.paratope, decode(vector, start, "paratope").paratope)  # rounded, as played
    del state["final"]
    (tmp_path / "u.state").write_text(json.dumps(state))
    with pytest.raises(DataError, match="not a finished training state"):
        mod.export_mapping(tmp_path / "u.state", tmp_path / "n.json")
    state["final"] = {**final, "vector": vector[:5]}
    (tmp_path / "v.state").write_text(json.dumps(state))
    with pytest.raises(DataError, match="108 finite numbers"):
        mod.export_mapping(tmp_path / "v.state", tmp_path / "n.json")
    assert not (tmp_path / "n.json").exists()
