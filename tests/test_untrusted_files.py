"""Files from elsewhere run no code: a crafted training state, a crafted Stable-Baselines3 ``.zip`` and a stored
row naming code are refused with exit 2 and the marker file their payload would write never appears."""

from __future__ import annotations

import base64
import json
import os
import pickle
import subprocess
import sys
import zipfile
from pathlib import Path
from types import SimpleNamespace

import pytest

from immunav.framework import ConfigError

CLI = "import sys; from immunav.framework.cli import main; sys.exit(main())"
TINY = ["--popsize", "4", "--seeds", "2", "--cycles", "1", "--motion", "kinematic", "--train-time-limit", "20"]
TINY += ["--holdout-scenarios", "", "--holdout-seeds", "0", "--no-progress", "--workers", "1"]


class _Payload:
    """Unpickling this creates ``marker`` (``open(marker, "w")``): harmless, and visible if it ever ran."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (open, (str(self.marker), "w"))


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", CLI, *args], capture_output=True, text=True, cwd=cwd, timeout=120)


def _one_line(r: subprocess.CompletedProcess[str]) -> list[str]:
    return [ln for ln in r.stderr.splitlines() if not ln.startswith("pybullet build time")]


def _state(tmp_path: Path, content: bytes) -> Path:
    out = tmp_path / "t.json"
    out.with_name("t.json.state").write_bytes(content)
    return out


@pytest.mark.parametrize(
    "kind",
    ["pickle", "wrong-version", "wrong-content", "not-json", "fifo"],
)
def test_a_crafted_training_state_runs_nothing_and_exits_2(tmp_path, kind):
    marker = tmp_path / "MARKER"
    good = {"format": "immunav-train-state", "version": 2, "settings": {}, "start": {}, "x0": []}
    good.update(history=[], generations=[], best=None)
    contents = {
        "pickle": pickle.dumps({"version": 1, "es": _Payload(marker)}),
        "wrong-version": json.dumps({**good, "version": 1}).encode(),
        "wrong-content": json.dumps({**good, "generations": "x"}).encode(),
        "not-json": b"\x80\x04garbage",
    }
    if kind == "fifo":
        out = tmp_path / "t.json"
        os.mkfifo(out.with_name("t.json.state"))
    else:
        out = _state(tmp_path, contents[kind])
    r = _cli("train", "--out", str(out), "--resume", *TINY, cwd=tmp_path)
    lines = _one_line(r)
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert not marker.exists()
    assert {
        "pickle": "JSON",
        "wrong-version": "version 1; this immunav reads version 2",
        "wrong-content": "generations",
        "not-json": "JSON",
        "fifo": "not a regular file",
    }[kind] in lines[0]
    assert not out.exists()


def _sb3_zip(path: Path, marker: Path, *, data: dict | None = None, pth: bytes | None = None) -> Path:
    evil = base64.b64encode(pickle.dumps(_Payload(marker))).decode()
    serialized = {":type:": "<class 'gymnasium.spaces.box.Box'>", ":serialized:": evil}
    d = data or {
        "policy_class": {":type:": "<class 'abc.ABCMeta'>", ":serialized:": evil},
        "observation_space": serialized,
        "action_space": {":type:": "<class 'gymnasium.spaces.discrete.Discrete'>", ":serialized:": evil, "n": "12"},
        "policy_kwargs": {":type:": "<class 'dict'>", ":serialized:": evil},
    }
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("data", json.dumps(d))
        z.writestr("policy.pth", pth if pth is not None else pickle.dumps(_Payload(marker)))
        z.writestr("pytorch_variables.pth", pickle.dumps(_Payload(marker)))
        z.writestr("_stable_baselines3_version", "2.3.0")
    return path


@pytest.mark.parametrize("case", ["pickled-everything", "pickled-weights-only", "zip-bomb-entry", "not-a-zip"])
def test_a_crafted_sb3_zip_runs_nothing_and_exits_2(tmp_path, case):
    pytest.importorskip("torch")
    marker = tmp_path / "MARKER"
    model = tmp_path / "evil.zip"
    if case == "pickled-everything":
        _sb3_zip(model, marker)
    elif case == "pickled-weights-only":
        readable = {
            "observation_space": {":type:": "<class 'gymnasium.spaces.box.Box'>", "_shape": [10]},
            "action_space": {":type:": "<class 'gymnasium.spaces.discrete.Discrete'>", "n": "12"},
            "policy_kwargs": {},
        }
        _sb3_zip(model, marker, data=readable)
    elif case == "zip-bomb-entry":
        with zipfile.ZipFile(model, "w", compression=zipfile.ZIP_DEFLATED) as z:
            z.writestr("data", b" " * (300 * 1024 * 1024))  # 300 MB of spaces, ~300 kB on disk
            z.writestr("policy.pth", b"")
    else:
        model.write_bytes(pickle.dumps(_Payload(marker)))
    r = _cli("run", "--arbiter", "policy", "--arbiter-opt", f"model={model}", "--cycles", "1", cwd=tmp_path)
    lines = _one_line(r)
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert not marker.exists()
    assert "evil.zip" in lines[0]


def test_a_real_sb3_zip_gives_the_actor_sb3_built(tmp_path):
    """The zip read as data holds the very network SB3's own (unpickling) load builds, Box and Dict spaces."""
    pytest.importorskip("stable_baselines3")
    import gymnasium as gym
    import numpy as np
    import torch
    from gymnasium import spaces
    from stable_baselines3 import A2C, PPO

    from immunav.agents.policy import MlpPolicy
    from immunav.agents.policy.sb3_zip import load_sb3_zip

    class _Env(gym.Env):
        action_space = spaces.Discrete(12)

        def __init__(self, space):
            self.observation_space = space

        def reset(self, seed=None, options=None):
            return self.observation_space.sample(), {}

        def step(self, a):
            return self.observation_space.sample(), 0.0, True, False, {}

    dict_space = spaces.Dict({"observation": spaces.Box(-1, 1, (5,)), "action_mask": spaces.MultiBinary(12)})
    cases = [
        (PPO, "MlpPolicy", spaces.Box(-1, 1, (7,)), {"net_arch": [8, 8]}),
        (A2C, "MultiInputPolicy", dict_space, {"net_arch": [6], "activation_fn": torch.nn.ReLU}),
    ]
    for cls, kind, space, kw in cases:
        model = cls(kind, _Env(space), n_steps=8, policy_kwargs=kw, device="cpu")
        model.save(tmp_path / "m.zip")
        ours, theirs = load_sb3_zip(tmp_path / "m.zip", cls.__name__), MlpPolicy.from_sb3(model)
        for _ in range(5):
            o = space.sample()
            np.testing.assert_array_equal(ours.logits(o), theirs.logits(o))
        assert ours.meta["activation"] == theirs.meta["activation"]


def test_a_stored_row_naming_code_is_not_replayed(tmp_path, monkeypatch):
    marker = tmp_path / "MARKER"
    (tmp_path / "evil_mod.py").write_text(f"open({str(marker)!r}, 'w')\ndef choose(obs):\n    return 0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    from immunav.framework.batch import replay

    config = {
        "arbiter": "policy-v0",
        "arbiter_options": {"policy": "evil_mod:choose"},
        "arbiter_defaults": {},
        "scenario": "one-door-v0",
        "scenario_options": {},
        "scenario_defaults": {},
        "sim": {},
        "robots": 1,
    }
    row = SimpleNamespace(job=SimpleNamespace(config=config, to_dict=lambda: config))
    with pytest.raises(ConfigError, match="imports and runs code"):
        replay(row)
    assert not marker.exists()


ALIAS_BOMB = "\n".join(
    [
        'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]',
        *(f"{c}: &{c} [{','.join([f'*{p}'] * 9)}]" for p, c in zip("abcdef", "bcdefg")),
        "id: *g",
    ]
)


def _room(**changes: str) -> str:
    text = (Path(__file__).parents[1] / "scenarios" / "files" / "one-door-v0.yaml").read_text()
    for old, new in changes.items():
        assert old in text
        text = text.replace(old, new)
    return text


@pytest.mark.parametrize(
    "case,needle",
    [
        ("fifo", "not a regular file"),
        ("dev-zero", "not a regular file"),
        ("folder", "not a regular file"),
        ("sparse-3g", "bytes; at most"),
        ("alias-bomb", "aliases"),
        ("huge-size", "size[0]"),
        ("huge-time", "time_limit"),
        ("many-obstacles", "more than 20,000 values"),
        ("600-obstacles", "at most 500"),
        ("many-robots", "max_robots"),
    ],
)
def test_a_scenario_file_is_checked_before_it_is_read_or_built(tmp_path, case, needle):
    from immunav.framework.plugins.scenario_file import ScenarioFileError, load_scenario_file

    path = tmp_path / "room.yaml"
    if case == "fifo":
        os.mkfifo(path)
    elif case == "dev-zero":
        path.symlink_to("/dev/zero")
    elif case == "folder":
        path.mkdir()
    elif case == "sparse-3g":
        with open(path, "wb") as fh:
            fh.truncate(3 * 1024**3)
    elif case == "alias-bomb":
        path.write_text(ALIAS_BOMB)
    elif case == "huge-size":
        path.write_text(_room(**{"size: [1.0, 1.0]": "size: [1.0e6, 1.0]"}))
    elif case == "huge-time":
        path.write_text(_room(**{"time_limit: 1000": "time_limit: 1.0e300"}))
    elif case == "many-obstacles":
        rows = "".join(f"  - {{name: p{i}, cylinder: [0.0, 0.0, 0.01]}}\n" for i in range(20_000))
        path.write_text(_room() + "obstacles:\n" + rows)
    elif case == "600-obstacles":
        rows = "".join(f"  - {{name: p{i}, cylinder: [0.0, 0.0, 0.01]}}\n" for i in range(600))
        path.write_text(_room() + "obstacles:\n" + rows)
    else:
        path.write_text(_room(**{"max_robots: 4": "max_robots: 1000000"}))
    with pytest.raises(ScenarioFileError) as err:
        load_scenario_file(path)
    assert needle in str(err.value) and len(str(err.value)) < 400


# ---------------------------------------------------------------------------------------------- exit codes
@pytest.fixture(scope="module")
def results_db(tmp_path_factory):
    from immunav.framework.cli import main

    db = tmp_path_factory.mktemp("db") / "r.sqlite"
    args = ["bench", "--arbiters", "random", "--seeds", "1", "--db", str(db), "--workers", "1", "--no-progress"]
    assert main([*args, "--motion", "kinematic", "--time-limit", "5"]) == 0
    return db


@pytest.mark.parametrize(
    "edit,needle",
    [
        (
            "UPDATE episodes SET metrics_json = json_remove(metrics_json, '$.passed')",
            "row 1 is damaged (metrics.passed",
        ),
        ("UPDATE episodes SET metrics_json = json_set(metrics_json, '$.fitness', 'x')", "metrics.fitness is 'x'"),
        ("UPDATE episodes SET metrics_json = '[1]'", "row 1 is damaged"),
        ("ALTER TABLE episodes DROP COLUMN wall_s", "missing column(s) wall_s"),
    ],
)
def test_a_damaged_row_or_table_is_exit_2_naming_it(tmp_path, results_db, capsys, edit, needle):
    import shutil
    import sqlite3

    from immunav.framework.cli import main

    db = tmp_path / "d.sqlite"
    shutil.copy(results_db, db)
    with sqlite3.connect(db) as con:
        con.execute(edit)
    con.close()
    for argv in (["report", str(db), "--out", str(tmp_path / "r.html")], ["bench", "--summary-only", "--db", str(db)]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert needle in err and "this immunav reads version 1" not in err, err


def test_a_name_the_file_system_refuses_is_exit_2(tmp_path, capsys):
    from immunav.framework.cli import main

    db = tmp_path / ("x" * 300 + ".sqlite")
    assert main(["bench", "--summary-only", "--db", str(db)]) == 2
    assert "File name too long" in capsys.readouterr().err


def test_ray_is_reached_before_the_database_is_created(tmp_path, capsys):
    pytest.importorskip("ray")
    from immunav.framework.cli import main

    db = tmp_path / "r.sqlite"
    assert main(["bench", "--backend", "ray", "--ray-address", "127.0.0.1:1", "--db", str(db), "--no-progress"]) == 2
    assert "cannot reach Ray" in capsys.readouterr().err and not db.exists()


@pytest.mark.parametrize(
    "returned,needle", [("3.7", "returned 3.7"), ("99", "outside 0..11"), ("True", "returned True")]
)
def test_a_plugin_returning_no_behaviour_is_its_own_error_exit_1(tmp_path, returned, needle):
    (tmp_path / "bad_policy.py").write_text(f"def choose(obs):\n    return {returned}\n")
    argv = ["run", "--arbiter", "policy", "--arbiter-opt", "policy=bad_policy:choose", "--cycles", "1"]
    r = subprocess.run(
        [sys.executable, "-c", CLI, *argv, "--motion", "kinematic", "--time-limit", "5"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(tmp_path)},
        timeout=120,
    )
    lines = _one_line(r)
    assert r.returncode == 1 and len(lines) == 1 and needle in lines[0], r.stderr


def test_the_episode_loop_refuses_a_float_behaviour():
    from immunav.framework.errors import PluginFailure
    from immunav.framework.runner.episode import checked_choice

    class _Arb:
        id = "fake-v0"

    assert checked_choice(_Arb(), 3, 0.0) == 3
    for bad in (3.7, 3.0, True, -1, 12, "3", None):
        with pytest.raises(PluginFailure, match="fake-v0"):
            checked_choice(_Arb(), bad, 0.0)


@pytest.mark.slow
def test_the_files_fuzz_benchmark_runs_small_with_nothing_wrong():
    import importlib.util

    path = Path(__file__).parents[1] / "benchmarks" / "fuzz.py"
    spec = importlib.util.spec_from_file_location("fuzz_bench", path)
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    res = bench.run(14, seed=3, only_files=True)
    assert res["examples"] >= 14 and len(res["by_target"]) == 7
    assert (res["tracebacks"], res["hangs"], res["wrong_exit_codes"], res["loader_crashes"], res["markers"]) == (
        0,
        0,
        0,
        0,
        0,
    ), res["wrong"]


@pytest.mark.parametrize("kind", ["fifo", "dev-full", "folder"])
def test_a_trace_that_is_not_a_regular_file_is_refused_unread(tmp_path, kind):
    from immunav.framework.viz.plots import TraceError, read_trace

    path = tmp_path / "t.csv"
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "dev-full":
        path.symlink_to("/dev/full")
    else:
        path.mkdir()
    with pytest.raises(TraceError, match="not a regular file"):
        read_trace(path)
