"""The batch library: jobs and their identity, the store, the executors (processes and Ray), the statistics."""

from __future__ import annotations

import math
import sqlite3
from dataclasses import replace
from types import SimpleNamespace

import pytest

from immunav.framework import ConfigError, PluginError, SimConfig, WorldConfig
from immunav.framework.batch import (
    Job,
    ProcessExecutor,
    ResultStore,
    StoreError,
    pairwise,
    plan_jobs,
    run_batch,
    run_job,
    sim_config_from_dict,
    sim_config_to_dict,
    summarise,
    wilson_interval,
)
from immunav.framework.batch.store import APPLICATION_ID

FAST = SimConfig(world=replace(WorldConfig(), motion="kinematic"), time_limit=40.0)


def _jobs(seeds=(0, 1), arbiters=("idiotypic", "random")) -> list[Job]:
    return plan_jobs(list(arbiters), ["one-door-v0"], list(seeds), FAST)


# ---------------------------------------------------------------------------------------------- jobs
def test_config_identity_is_the_resolved_configuration():
    """A bare name and its full id, defaults given or not: one experiment; another option value: another."""
    a = plan_jobs(["random"], ["one-door"], [0], FAST)[0]
    b = plan_jobs(["random-v0:hold_s=1.0"], ["one-door-v0"], [0], FAST)[0]
    c = plan_jobs(["random:hold_s=0.5"], ["one-door-v0"], [0], FAST)[0]
    assert a.config_key == b.config_key != c.config_key
    assert a.label == ("random-v0", "one-door-v0", "time_limit=40.0,motion=kinematic")
    assert c.label[0] == "random-v0:hold_s=0.5"
    assert len(plan_jobs(["random", "random-v0"], ["one-door"], [0, 1], FAST)) == 2  # duplicates collapse


def test_sim_config_round_trips_through_json():
    cfg = replace(FAST, door_tol=0.07, world=replace(FAST.world, laser=replace(FAST.world.laser, noise_std=0.02)))
    assert sim_config_from_dict(sim_config_to_dict(cfg)) == cfg
    with pytest.raises(ConfigError, match="no field"):
        sim_config_from_dict({**sim_config_to_dict(cfg), "warp": 9})


@pytest.mark.parametrize(
    "args, exc, match",
    [
        ((["no-such-arbiter"], ["one-door-v0"], [0]), PluginError, "unknown arbiter 'no-such-arbiter'"),
        ((["random"], ["no-such-room"], [0]), PluginError, "unknown scenario 'no-such-room'"),
        ((["random:warp=9"], ["one-door-v0"], [0]), ConfigError, "unknown option"),
        ((["random"], ["one-door-v0"], []), ConfigError, "no seeds"),
    ],
    ids=["arbiter", "scenario", "option", "no-seeds"],
)
def test_plan_rejects_bad_input_before_running(args, exc, match):
    with pytest.raises(exc, match=match):
        plan_jobs(*args)


# ---------------------------------------------------------------------------------------------- store
def _fake_result(t: float = 5.0) -> dict:
    return {
        "metrics": {"passed": True, "time_s": t, "collisions": 0, "path_m": 1.0, "fitness": 1 / t},
        "wall_s": 0.1,
        "versions": {"python": "3"},
    }


def test_store_adds_each_episode_once_and_reports_what_is_missing(tmp_path):
    jobs = _jobs(seeds=(0, 1, 2))
    with ResultStore(tmp_path / "r.sqlite") as st:
        assert st.add(jobs[0], _fake_result(), backend="test", git_commit="abc")
        assert not st.add(jobs[0], _fake_result(9.0), backend="test", git_commit="abc")  # duplicate: kept first
        assert st.missing(jobs) == jobs[1:]
    with ResultStore(tmp_path / "r.sqlite") as st2, ResultStore(tmp_path / "r.sqlite") as st3:  # two writers
        assert st2.add(jobs[1], _fake_result(), backend="a", git_commit=None)
        assert not st3.add(jobs[1], _fake_result(), backend="b", git_commit=None)
        row = st3.row(1)
    assert row.metrics["time_s"] == 5.0 and row.job == jobs[0] and row.git_commit == "abc"
    con = sqlite3.connect(tmp_path / "r.sqlite")
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert con.execute("PRAGMA application_id").fetchone()[0] == APPLICATION_ID
    assert con.execute("SELECT count(*) FROM episodes").fetchone()[0] == 2


def test_store_refuses_foreign_and_other_schema_files_without_touching_them(tmp_path):
    foreign = tmp_path / "foreign.sqlite"
    con = sqlite3.connect(foreign)
    con.execute("CREATE TABLE t (x)")
    con.commit()
    con.close()
    other = tmp_path / "v99.sqlite"
    with ResultStore(other):
        pass
    con = sqlite3.connect(other)
    con.execute("PRAGMA user_version = 99")
    con.close()
    for path, match in ((foreign, "not an immunav results database"), (other, "schema version 99")):
        before = path.read_bytes()
        for ro in (False, True):
            with pytest.raises(StoreError, match=match):
                ResultStore(path, readonly=ro)
        assert path.read_bytes() == before


# ---------------------------------------------------------------------------------------------- executors
def test_process_executor_yields_every_outcome_and_errors_as_text():
    with ProcessExecutor(2) as ex:
        outs = list(ex.imap_unordered(math.sqrt, [4.0, -1.0, 9.0, 16.0, 25.0]))
    assert sorted(o.value for o in outs if o.ok) == [2.0, 3.0, 4.0, 5.0]
    bad = [o for o in outs if not o.ok]
    assert len(bad) == 1 and bad[0].item == -1.0 and bad[0].error.startswith("ValueError")
    with pytest.raises(ValueError, match="fork"):
        ProcessExecutor(1, start_method="fork")


@pytest.mark.slow
def test_worker_rows_equal_a_fresh_run_in_this_process(tmp_path):
    """Workers reuse their PyBullet client between episodes; a fresh client gives the very same metrics."""
    jobs = _jobs(seeds=(0, 1, 2))
    with ResultStore(tmp_path / "r.sqlite") as st, ProcessExecutor(1) as ex:
        report = run_batch(jobs, st, ex, progress=False)
        rows = st.rows()
    assert (report.ran, report.stored, report.failed) == (6, 6, [])
    for row in rows:
        assert row.metrics == run_job(row.job.to_dict(), reuse=False)["metrics"], row.id


@pytest.mark.slow
@pytest.mark.xdist_group("ray")  # one Ray at a time: several on 2 cores starve each other
def test_ray_and_processes_give_identical_rows(tmp_path):
    ray = pytest.importorskip("ray", reason="Ray is not installed (pip install 'immunav[ray]')")
    from immunav.framework.batch import RayExecutor

    jobs = _jobs(seeds=(0, 1))
    with ResultStore(tmp_path / "p.sqlite") as sp, ProcessExecutor(2) as ex:
        run_batch(jobs, sp, ex, progress=False)
        by_process = {(r.job.config_key, r.seed): (r.metrics, r.config) for r in sp.rows()}
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        with ResultStore(tmp_path / "r.sqlite") as sr, RayExecutor(2) as ex:
            report = run_batch(jobs, sr, ex, progress=False)
            rows = sr.rows()
    finally:
        ray.shutdown()
    assert report.stored == len(jobs) == 4
    assert {r.backend for r in rows} == {"ray"}
    assert {(r.job.config_key, r.seed): (r.metrics, r.config) for r in rows} == by_process


# ---------------------------------------------------------------------------------------------- statistics
def test_wilson_interval_matches_known_values():
    lo, hi = wilson_interval(10, 10)
    assert (round(lo, 4), hi) == (0.7225, 1.0)
    lo, hi = wilson_interval(5, 10)
    assert (round(lo, 4), round(hi, 4)) == (0.2366, 0.7634)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def _row(arb: str, t: float, passed: bool = True, coll: int = 0):
    return SimpleNamespace(
        arbiter=arb,
        scenario="s",
        settings="default",
        metrics={"passed": passed, "time_s": t, "collisions": coll, "path_m": 1.0, "fitness": 1 / (t + 500 * coll)},
    )


def test_summary_and_pairwise_tests():
    rows = [_row("fast", 5 + i * 0.1) for i in range(10)]
    rows += [_row("slow", 200 + i, coll=i % 3) for i in range(9)] + [_row("slow", 1000, passed=False, coll=4)]
    fast, slow = summarise(rows)
    assert (fast.arbiter, fast.passes, fast.runs, fast.cycles, fast.total_collisions) == ("fast", 10, 10, 10, 0)
    assert slow.passes == 9 and slow.mean_pass_time_s == pytest.approx(204.0) and slow.median_pass_time_s == 204
    # mean_time_s counts the failure at its time (the limit): the same figure as immunav run's and compare.py's
    assert slow.mean_time_s == pytest.approx((sum(200 + i for i in range(9)) + 1000) / 10)
    assert slow.median_time_s == pytest.approx(204.5)
    assert slow.collisions_per_run == pytest.approx((3 * (0 + 1 + 2) + 4) / 10)
    tests = pairwise(rows)
    assert [t.measure for t in tests] == ["time", "fitness"]
    assert all(t.p < 1e-3 and t.p_holm >= t.p for t in tests)
