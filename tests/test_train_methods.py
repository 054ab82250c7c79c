"""``immunav train --method NAME``: the methods are plugins of ``immunav.train_methods``; each writes a file its
arbiter loads, with provenance and a held-out judgement, and a resumed run ends where an uninterrupted one does."""

from __future__ import annotations

import json
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from immunav.framework import SimConfig, WorldConfig, arbiters, run_episode, scenarios
from immunav.framework.cli import main
from immunav.framework.cli import train as train_command
from immunav.framework.runner.simulation import Protocol

# a few seconds of PPO: 4 rollouts of 2 arenas x 32 decisions, kinematic motion, 4 s training episodes
PPO_TINY = [
    "--method",
    "ppo",
    "--budget",
    "256",
    "--no-progress",
    *("--method-opt", "n_steps=32", "--method-opt", "batch_size=32", "--method-opt", "n_epochs=2"),
    *("--method-opt", "max_cycles=40", "--method-opt", "motion=kinematic", "--method-opt", "judge_time_limit=20"),
]


def test_help_and_plugins_list_every_method_with_its_budget_unit(capsys):
    assert main(["train", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())  # argparse wraps the help
    assert "--method {cma,ppo}" in out and "cma: candidate evaluations" in out and "ppo: simulated decisions" in out
    assert "n_steps" in out and "--popsize" in out  # ppo's --method-opt keys, cma's own flags
    assert main(["plugins"]) == 0
    lines = {
        ln.split()[0]: ln
        for ln in capsys.readouterr().out.split("train methods (immunav train --method NAME):")[1].splitlines()
        if ln.strip()
    }
    assert "built in" in lines["cma"] and "Stable-Baselines3" in lines["ppo"]


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--method", "ppo", "--popsize", "4"], "--popsize is an option of --method cma, not of --method ppo"),
        (["--method", "ppo", "--method-opt", "colour=red"], "unknown --method-opt colour for --method ppo; valid:"),
        (["--method", "ppo", "--method-opt", "n_steps=1"], "n_steps must be a whole number 2..1048576"),
        (["--method", "ppo", "--method-opt", "scenario=moon-v0"], "unknown scenario 'moon-v0'"),
        (["--method", "ppo", "--budget", "0"], "--budget: must be between 1 and 10000000000"),
        (["--method", "ppo", "--seed", str(2**32)], "seed must be a whole number 0..4294967295 for PPO"),
        (["--method", "cma", "--method-opt", "a=1"], "--method cma takes no --method-opt"),
        (["--method", "sgd"], "invalid choice: 'sgd'"),
    ],
)
def test_a_bad_choice_is_one_line_exit_2_and_nothing_written(tmp_path, capsys, args, needle):
    out = tmp_path / ("m.npz" if "ppo" in args else "m.json")
    assert main(["train", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert list(tmp_path.iterdir()) == []


def test_ppo_without_stable_baselines3_names_the_extra(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # import fails as if it were not installed
    assert main(["train", "--out", str(tmp_path / "m.npz"), *PPO_TINY]) == 2
    assert "pip install 'immunav[rl]'" in capsys.readouterr().err


def _weights(path: Path) -> list[np.ndarray]:
    from immunav.agents.policy import MlpPolicy

    return [a for pair in MlpPolicy.load(path).weights for a in pair]


def _interrupt_after(module, monkeypatch, first: int | None, seen: list | None = None) -> None:
    """The progress hook of ``module`` records what it is shown in ``seen`` and raises KeyboardInterrupt once
    ``first`` steps (or generations) are done, after the checkpoint of that point is written: a run stopped as
    by Ctrl-C."""
    real = module._progress

    def progress(*args):
        shown, bar = real(*args)

        def stop(row):
            shown(row)
            done = row if isinstance(row, int) else row["generation"] + 1
            if seen is not None:
                seen.append(done)
            if first is not None and done >= first:
                raise KeyboardInterrupt

        return stop, bar

    monkeypatch.setattr(module, "_progress", progress)


@pytest.fixture
def sb3():
    return pytest.importorskip("stable_baselines3", reason="Stable-Baselines3 is not installed (the rl extra)")


def test_a_tiny_ppo_run_writes_a_policy_with_provenance_that_plays(sb3, tmp_path, capsys):
    out = tmp_path / "p.npz"
    assert main(["train", "--out", str(out), "--holdout-seeds", "2", "--json", *PPO_TINY]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["method"] == "ppo" and rep["steps"] == 256 and rep["train_seeds_from"] == 1000
    assert rep["holdout"]["eval_seeds"] == "0-1" and 0 <= rep["holdout"]["success_rate"] <= 1
    assert not (tmp_path / "p.npz.state").exists()
    arb = arbiters().create("policy", {"model": str(out)})  # what immunav run loads
    prov = arb.net.meta["provenance"]
    assert prov["method"] == "ppo" and prov["settings"]["steps"] == 256 and "immunav train" in prov["command"]
    assert prov["holdout"]["success_rate"] == rep["holdout"]["success_rate"] and prov["budget_unit"]
    assert prov["train_episodes_on_seeds_0_999"] == 0 and len(prov["history"]) == 4
    res = run_episode(
        scenarios().create("one-door-v0"), arb, 0, SimConfig(world=WorldConfig(motion="kinematic"), time_limit=10.0)
    )
    assert 0 < res.metrics.time_s <= 10.0


def test_a_ppo_run_stopped_and_resumed_gives_the_same_weights(sb3, tmp_path, monkeypatch):
    from immunav.agents.policy import train_method

    ref, out = tmp_path / "ref.npz", tmp_path / "out.npz"
    argv = ["train", *PPO_TINY, "--holdout-seeds", "0"]
    assert main([*argv, "--out", str(ref)]) == 0
    with monkeypatch.context() as m:
        _interrupt_after(train_method, m, 128)
        assert main([*argv, "--out", str(out)]) == 130
    assert (tmp_path / "out.npz.state").is_file() and not out.exists()
    assert main([*argv, "--out", str(out)]) == 2  # an unfinished run is not overwritten
    seen: list[int] = []
    with monkeypatch.context() as m:
        _interrupt_after(train_method, m, None, seen)
        assert main([*argv, "--out", str(out), "--resume"]) == 0
    assert seen == [192, 256]  # it went on from the checkpoint at 128 decisions, not from the start
    for a, b in zip(_weights(ref), _weights(out), strict=True):
        np.testing.assert_array_equal(a, b)
    assert not (tmp_path / "out.npz.state").exists()


def test_resuming_with_other_settings_or_a_damaged_state_is_refused(sb3, tmp_path, monkeypatch, capsys):
    from immunav.agents.policy import train_method

    out = tmp_path / "out.npz"
    argv = ["train", *PPO_TINY, "--holdout-seeds", "0", "--out", str(out)]
    with monkeypatch.context() as m:
        _interrupt_after(train_method, m, 64)
        assert main(argv) == 130
    capsys.readouterr()
    assert main([*argv, "--resume", "--seed", "3"]) == 2
    assert "other settings (they differ in seed)" in capsys.readouterr().err
    state = tmp_path / "out.npz.state"
    with np.load(state) as f:
        arrays = {k: f[k] for k in f.files}
    meta = json.loads(str(arrays["meta"]))
    meta["envs"][0]["actions"].append(99)  # not a behaviour
    with open(state, "wb") as fh:
        np.savez(fh, **{**arrays, "meta": np.array(json.dumps(meta))})
    assert main([*argv, "--resume"]) == 2
    assert "an action is not a behaviour" in capsys.readouterr().err


def test_a_distribution_adds_a_train_method_that_is_listed_and_runs(tmp_path, capsys, monkeypatch):
    from test_registry import FakeDistribution, eps

    from immunav.agents.idiotypic import Mapping, default_mapping

    def handler(a, options) -> int:  # "trains" by scaling the hand mapping, and says what it was given
        m = default_mapping()
        m.paratope = m.paratope * float(options.get("scale", 1))
        m.provenance = {"method": "scaled", "budget": a.budget, "seed": a.seed, "steps": a.scaled_steps}
        m.save(a.out)
        print(f"scaled by {options.get('scale')}")
        return 0

    def configure(group) -> None:
        group.add_argument("--scaled-steps", type=int, default=1)

    mod = types.ModuleType("fake_train_method")
    mod.METHOD = train_command.TrainMethod(
        "scaled", "scale the hand mapping", "nothing", "a mapping", configure, handler
    )
    monkeypatch.setitem(sys.modules, "fake_train_method", mod)
    dist = FakeDistribution("scaler", {"scaled": "fake_train_method:METHOD"}, version="0.3", group=train_command.GROUP)
    real = train_command.metadata.entry_points
    monkeypatch.setattr(
        train_command.metadata,
        "entry_points",
        lambda group=None, **kw: (
            list(real(group=group)) + (list(eps(dist, group=group)) if group == train_command.GROUP else [])
        ),
    )
    assert main(["train", "--help"]) == 0
    assert "--method {cma,ppo,scaled}" in capsys.readouterr().out
    assert main(["plugins"]) == 0
    assert "scaler 0.3" in capsys.readouterr().out.split("train methods (immunav train --method NAME):")[1]
    out = tmp_path / "m.json"
    args = ["train", "--method", "scaled", "--out", str(out), "--budget", "7", "--scaled-steps", "3"]
    assert main([*args, "--method-opt", "scale=2"]) == 0
    assert "scaled by 2" in capsys.readouterr().out
    m = Mapping.load(out)
    np.testing.assert_allclose(m.paratope, 2 * default_mapping().paratope)
    assert m.provenance == {"method": "scaled", "budget": 7, "seed": 0, "steps": 3}
    assert arbiters().create("idiotypic", {"mapping": str(out)}).mapping.paratope.shape == m.paratope.shape
    assert main(["train", "--method", "cma", "--out", str(tmp_path / "x.json"), "--scaled-steps", "2"]) == 2
    assert "--scaled-steps is an option of --method scaled" in capsys.readouterr().err


@pytest.mark.slow  # a training stopped and resumed (~6 s); PPO's stop and resume stays in the default run
def test_a_cma_run_stopped_and_resumed_gives_the_same_mapping(tmp_path, monkeypatch):
    """The fast twin of test_train.py's kill -9 test (slow): stopped as by Ctrl-C after its first generation."""
    from test_train import TINY

    from immunav.agents.idiotypic import Mapping, train_cli

    ref, out = tmp_path / "ref.json", tmp_path / "out.json"
    argv = ["train", "--init", "naive", "--generations", "2", "--holdout-seeds", "0", "--workers", "1", *TINY]
    assert main([*argv, "--out", str(ref)]) == 0
    with monkeypatch.context() as m:
        _interrupt_after(train_cli, m, 1)
        assert main([*argv, "--out", str(out)]) == 130
    assert (tmp_path / "out.json.state").is_file() and not out.exists()
    seen: list[int] = []
    with monkeypatch.context() as m:
        _interrupt_after(train_cli, m, None, seen)
        assert main([*argv, "--out", str(out), "--resume"]) == 0
    assert seen == [2]  # only the second generation was run again
    a, b = Mapping.load(ref), Mapping.load(out)
    np.testing.assert_array_equal(a.paratope, b.paratope)
    assert a.provenance["history"] == b.provenance["history"] and a.provenance["method"] == "cma"


def test_the_example_script_trains_the_same_model_as_the_method(sb3, tmp_path):
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "examples" / "train_ppo.py"
    spec = importlib.util.spec_from_file_location("train_ppo_example", path)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    short = {"n_steps": 32, "batch_size": 32, "n_epochs": 2}
    res = example.run(256, max_cycles=40, motion="kinematic", ppo=short, seed=1, export=str(tmp_path / "ex.npz"))
    assert res["train_seeds_from"] == 2000 and res["train_episodes_on_seeds_0_999"] == 0
    argv = ["train", *PPO_TINY, "--seed", "1", "--holdout-seeds", "0", "--out", str(tmp_path / "cli.npz")]
    assert main(argv) == 0
    for a, b in zip(_weights(tmp_path / "ex.npz"), _weights(tmp_path / "cli.npz"), strict=True):
        np.testing.assert_array_equal(a, b)


# PPO shared by the 4 robots of one arena (SuperSuit): 4 rollouts of 4 robots x 16 decisions
PPO_SHARED = [
    *PPO_TINY[:5],
    *("--method-opt", "robots=4", "--method-opt", "envs=1", "--method-opt", "n_steps=16"),
    *PPO_TINY[7:],
]


def test_a_tiny_shared_ppo_run_writes_a_policy_with_provenance_that_four_robots_play(sb3, tmp_path, capsys):
    pytest.importorskip("supersuit", reason="SuperSuit is not installed (the rl extra)")
    out = tmp_path / "p4.npz"
    assert main(["train", "--out", str(out), "--holdout-seeds", "2", "--json", *PPO_SHARED]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["via"] == "supersuit" and rep["robots_per_arena"] == 4 and rep["steps"] == 256
    assert rep["train_seeds_from"] == 1000 and rep["train_episodes_on_seeds_0_999"] == 0
    assert rep["episodes_passed"] + rep["episodes_truncated"] >= 4  # robot-episodes ended by the 40-decision limit
    held = rep["holdout"]
    assert held["robots"] == 4 and held["robot_episodes"] == 8 and 0 <= held["success_rate"] <= 1
    assert "collisions_per_robot_episode" in held and 0 <= held["all_passed"] <= 2
    arb = arbiters().create("policy", {"model": str(out)})
    prov = arb.net.meta["provenance"]
    assert prov["settings"]["robots"] == 4 and prov["holdout"]["robots"] == 4 and len(prov["history"]) == 4
    team = [arbiters().create("policy", {"model": str(out)}) for _ in range(4)]
    res = run_episode(
        scenarios().create("one-door-v0"),
        team,
        0,
        SimConfig(world=WorldConfig(motion="kinematic"), protocol=Protocol(time_limit=10.0)),
    )
    assert len(res.robots) == 4 and all(0 < m.time_s <= 10.0 for m in res.robots)


def test_a_shared_ppo_run_stopped_and_resumed_gives_the_same_weights(sb3, tmp_path, monkeypatch, capsys):
    pytest.importorskip("supersuit", reason="SuperSuit is not installed (the rl extra)")
    from immunav.agents.policy import train_method

    ref, out = tmp_path / "ref.npz", tmp_path / "out.npz"
    argv = ["train", *PPO_SHARED, "--holdout-seeds", "0"]
    assert main([*argv, "--out", str(ref)]) == 0
    with monkeypatch.context() as m:
        _interrupt_after(train_method, m, 128)
        assert main([*argv, "--out", str(out)]) == 130
    state = tmp_path / "out.npz.state"
    with np.load(state, allow_pickle=False) as f:
        meta = json.loads(str(f["meta"]))
    assert meta["settings"]["robots"] == 4 and len(meta["envs"]) == 1
    acts = meta["envs"][0]["actions"]
    assert len(acts) == 32 and all(len(step) == 4 for step in acts)  # mid-episode: one action per robot per decision
    saved = state.read_bytes()
    with np.load(state, allow_pickle=False) as f:
        arrays = {k: f[k] for k in f.files}
    acts[5][2] = 99  # not a behaviour
    with open(state, "wb") as fh:
        np.savez(fh, **{**arrays, "meta": np.array(json.dumps(meta))})
    capsys.readouterr()
    assert main([*argv, "--out", str(out), "--resume"]) == 2
    assert "arena 0: an action is not a behaviour 0..11" in capsys.readouterr().err
    state.write_bytes(saved)
    seen: list[int] = []
    with monkeypatch.context() as m:
        _interrupt_after(train_method, m, None, seen)
        assert main([*argv, "--out", str(out), "--resume"]) == 0
    assert seen == [192, 256]
    for a, b in zip(_weights(ref), _weights(out), strict=True):
        np.testing.assert_array_equal(a, b)
    prov_ref = _provenance(ref)
    prov_out = _provenance(out)
    assert prov_ref["history"] == prov_out["history"] and prov_ref["episodes_passed"] == prov_out["episodes_passed"]


def _provenance(path: Path) -> dict:
    from immunav.agents.policy import MlpPolicy

    return MlpPolicy.load(path).meta["provenance"]


@pytest.mark.parametrize(
    ("value", "needle"),
    [
        ("0", "robots must be a whole number 1..16, got 0"),
        ("17", "robots must be a whole number 1..16, got 17"),
        ("5", "robots must be 1..4 for one-door-v0 (it holds at most 4), got 5"),
        ("two", "option robots='two' for --method ppo must be a whole number"),
    ],
)
def test_a_bad_number_of_robots_names_the_value_and_the_range(sb3, tmp_path, capsys, value, needle):
    out = tmp_path / "p.npz"
    assert main(["train", "--out", str(out), *PPO_TINY, "--method-opt", f"robots={value}"]) == 2
    assert needle in capsys.readouterr().err
    assert not out.exists() and not (tmp_path / "p.npz.state").exists()


def test_one_robot_settings_keep_their_keys(sb3):
    from immunav.agents.policy.ppo import PPOSettings

    assert "robots" not in PPOSettings().to_dict() and PPOSettings(robots=4).to_dict()["robots"] == 4


def test_the_example_via_supersuit_trains_the_same_model_as_the_method_with_robots(sb3, tmp_path):
    pytest.importorskip("supersuit", reason="SuperSuit is not installed (the rl extra)")
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "examples" / "train_ppo.py"
    spec = importlib.util.spec_from_file_location("train_ppo_example_ss", path)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    short = {"n_steps": 16, "batch_size": 32, "n_epochs": 2}
    res = example.run(128, "supersuit", envs=1, robots=4, max_cycles=40, motion="kinematic", ppo=short,
                      export=str(tmp_path / "ex.npz"))  # fmt: skip
    assert res["via"] == "supersuit" and res["robots_per_arena"] == 4
    argv = ["train", *PPO_SHARED, "--budget", "128", "--holdout-seeds", "0", "--out", str(tmp_path / "cli.npz")]
    assert main(argv) == 0
    for a, b in zip(_weights(tmp_path / "ex.npz"), _weights(tmp_path / "cli.npz"), strict=True):
        np.testing.assert_array_equal(a, b)
