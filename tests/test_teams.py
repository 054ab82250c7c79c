"""Teams in `immunav run` and `immunav bench`: per-robot and per-team figures, wall and robot-robot collisions
counted apart, team rows keyed by their team, and robots that have passed never touched by those inside."""

from __future__ import annotations

import json

import pytest

from immunav.framework import SimConfig, Simulation, WorldConfig, arbiters, run_cycles, run_episode, scenarios
from immunav.framework.batch import plan_jobs, run_job
from immunav.framework.cli import main
from immunav.framework.runner.teams import team_metrics

FAST = ["--motion", "kinematic", "--time-limit", "120"]


def test_a_four_robot_run_gives_each_robot_and_the_team(capsys):
    assert main(["run", "--robots", "4", "--arbiter", "subsumption", "--seed", "0", "--json", *FAST]) == 0
    row = json.loads(capsys.readouterr().out)
    robots, team = row["robots"], row["team"]
    assert len(robots) == 4 and team["size"] == 4 and team["label"] == "4x subsumption-v0"
    for r in robots:
        assert r["wall_collisions"] + r["robot_collisions"] == r["collisions"]
    assert team["collisions"] == row["collisions"] == sum(r["collisions"] for r in robots)
    assert team["robot_collisions"] == sum(r["robot_collisions"] for r in robots)
    assert team["all_passed"] == all(r["passed"] for r in robots) == row["passed"]
    assert team["all_passed"] and team["robots_passed"] == 4  # four subsumption robots all pass, seed 0
    assert team["last_pass_s"] == row["time_s"] == max(r["time_s"] for r in robots) < 120


def test_a_team_cut_by_the_time_limit_has_no_last_pass_time(capsys):
    argv = ["run", "--robots", "4", "--arbiter", "subsumption", "--seed", "0", "--json", "--motion", "kinematic"]
    assert main([*argv, "--time-limit", "9"]) == 0  # seed 0: two robots pass by 9 s (8.0 s, 5.8 s), two do not
    row = json.loads(capsys.readouterr().out)
    robots, team = row["robots"], row["team"]
    assert [r["passed"] for r in robots] == [True, False, True, False] and team["robots_passed"] == 2
    assert not team["all_passed"] and not row["passed"] and team["last_pass_s"] is None
    assert row["time_s"] == 9.0 and [r["time_s"] for r in robots if not r["passed"]] == [9.0, 9.0]


def test_a_mixed_team_from_the_command_line_and_its_mistakes(capsys):
    args = ["run", "--team", "idiotypic:learn=true,subsumption", "--seed", "1", *FAST]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "idiotypic-v1" in out and "subsumption-v0" in out and "team     idiotypic-v1+subsumption-v0" in out
    assert main(["run", "--robots", "5", *FAST]) == 2
    assert "holds at most 4 robot(s), asked for 5" in capsys.readouterr().err
    assert main(["run", "--robots", "2", "--team", "random,random", *FAST]) == 2
    assert "not both" in capsys.readouterr().err


def test_team_rows_carry_the_team_in_their_key_and_single_rows_keep_theirs():
    single = plan_jobs(["random"], ["one-door-v0"], [0])[0]
    assert set(single.config) == {
        "arbiter", "arbiter_options", "arbiter_defaults", "scenario", "scenario_options", "scenario_defaults",
        "sim", "robots",
    } and single.config["robots"] == 1  # fmt: skip
    jobs = plan_jobs(["random"], ["one-door-v0"], [0], robots=2, teams=[["random", "random"], ["idiotypic", "random"]])
    labels = [j.label[0] for j in jobs]
    assert labels == ["2x random-v0", "idiotypic-v1+random-v0"]  # --robots 2 and --team random,random: one team
    assert jobs[0].config["robots"] == 2 and jobs[1].config["team"][0][0] == "idiotypic-v1"
    assert len({single.config_key, jobs[0].config_key, jobs[1].config_key}) == 3
    with pytest.raises(ValueError, match="holds at most 4"):
        plan_jobs(["random"], ["one-door-v0"], [0], robots=5)


def test_a_team_bench_row_is_the_team_run_it_describes():
    [job] = plan_jobs([], ["one-door-v0"], [2], SimConfig(world=WorldConfig(motion="kinematic"), time_limit=120.0),
                      teams=[["subsumption", "random-stimulated"]])  # fmt: skip
    out = run_job(job.to_dict(), reuse=False)["metrics"]
    arbs = [arbiters().create("subsumption"), arbiters().create("random-stimulated")]
    cfg = SimConfig(world=WorldConfig(motion="kinematic"), time_limit=120.0)
    ref = team_metrics(
        run_cycles(scenarios().create("one-door-v0"), arbs, 2, cfg), ["subsumption-v0", "random-stimulated-v0"], 120.0
    )
    assert json.loads(json.dumps(ref)) == {k: v for k, v in out.items() if k != "arbiter_stats"}
    assert out["team"]["arbiters"] == ["subsumption-v0", "random-stimulated-v0"]


@pytest.mark.parametrize("motion", ["dynamic", "kinematic"])
def test_robots_that_passed_are_never_touched_by_those_still_inside(motion):
    """Random robots collide a lot; no collision ever involves a robot after it passed, and it has left."""
    sim = Simulation(
        scenarios().create("one-door-v0"), 4, SimConfig(world=WorldConfig(motion=motion), time_limit=150.0)
    )
    checked = 0
    try:
        for seed in range(3):
            arbs = [arbiters().create("random-stimulated") for _ in range(4)]
            res = run_episode(sim.scenario, arbs, seed, sim=sim)
            states = sim.world.robots
            passed = {i: st.passed_time for i, st in enumerate(states)}
            for i, st in enumerate(states):
                for c in st.collisions:
                    if c.other.startswith("robot_"):
                        j = int(c.other.removeprefix("robot_"))
                        assert passed[j] is None or c.time <= passed[j], (seed, i, c, passed[j])
                        checked += 1
                if passed[i] is not None:
                    assert i not in sim.active() and not st.active
                    assert all(c.time <= passed[i] for c in st.collisions)
            assert sum(m.passed for m in res.robots) >= 1
    finally:
        sim.close()
    assert checked > 0  # the robots did meet: the check was not vacuous
