"""``immunav train``: a tiny run improves a poor mapping and writes a loadable file; a killed run resumes to the
same end; Ray gives the same history as processes; bad input is one line, exit 2, nothing written."""

from __future__ import annotations

import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from immunav.agents import idiotypic
from immunav.agents.idiotypic import Mapping
from immunav.agents.idiotypic.training import TrainSettings, decode, encode, train
from immunav.framework import SimConfig, WorldConfig, arbiters
from immunav.framework.batch import sim_config_to_dict
from immunav.framework.cli import main

ASSISTED = str(Path(idiotypic.__file__).parent / "assisted_mapping.json")
TINY = [
    "--popsize",
    "4",
    "--seeds",
    "2",
    "--cycles",
    "1",
    "--motion",
    "kinematic",
    "--train-time-limit",
    "20",
    "--holdout-scenarios",
    "",
    "--no-progress",
]
CLI = "import sys; from immunav.framework.cli import main; sys.exit(main())"


def _settings(**kw) -> TrainSettings:
    sim = sim_config_to_dict(SimConfig(world=WorldConfig(motion="kinematic"), time_limit=20.0))
    return TrainSettings(**{"init": "naive", "popsize": 4, "generations": 2, "seeds": (1000, 1001), "sim": sim, **kw})


def test_encode_and_decode_are_inverse_on_each_parameter_set():
    m = idiotypic.default_mapping()
    for optimise, n in (("paratope", 108), ("idiotope", 132), ("both", 240)):
        x = encode(m, optimise)
        assert x.shape == (n,)
        back = decode(x + 1.0, m, optimise)
        np.testing.assert_allclose(encode(back, optimise), x + 1.0)
    assert np.array_equal(decode(encode(m, "paratope"), m, "paratope").idiotope, m.idiotope)  # untouched


def test_a_tiny_run_improves_a_poor_mapping_and_writes_a_loadable_file(tmp_path, capsys):
    out = tmp_path / "m.json"
    assert (
        main(
            [
                "train",
                "--out",
                str(out),
                "--init",
                "naive",
                "--generations",
                "2",
                "--holdout-seeds",
                "2",
                "--report",
                str(tmp_path / "rep"),
                "--json",
                *TINY,
            ]
        )
        == 0
    )
    rep = json.loads(capsys.readouterr().out)
    assert rep["best_fitness"] > rep["start_fitness"] and rep["evaluations"] == 8  # a naive start is easy to beat
    assert len(rep["history"]) == 2 and rep["holdout"]["one-door-v0"]["optimised"]["runs"] == 2
    m = Mapping.load(out)
    assert m.provenance["best_fitness"] == rep["best_fitness"] and m.provenance["settings"]["init"] == "naive"
    assert "immunav train" in m.provenance["command"] and m.provenance["method"] == "cma"
    judged = m.provenance["holdout"]  # the held-out judgement, printed and kept with the mapping
    assert judged["seeds"] == "0-1" and judged["scenarios"] == rep["holdout"]
    arb = arbiters().create("idiotypic", {"mapping": str(out)})  # what run, bench and compare.py load
    np.testing.assert_allclose(arb.mapping.paratope, m.paratope)
    for name in ("learning_curve.png", "learning_curve.csv", "holdout.png", "holdout.csv"):
        assert (tmp_path / "rep" / name).stat().st_size > 100
    assert not (tmp_path / "m.json.state").exists()  # done: the mapping holds the result, a rerun starts afresh
    assert m.behaviours == "primitive"  # trained with the primitive set: refused by the assisted one


def test_a_search_that_finds_nothing_better_keeps_the_start(tmp_path, capsys):
    out = tmp_path / "m.json"
    assert (
        main(
            [
                "train",
                "--out",
                str(out),
                "--init",
                "hand",
                "--sigma",
                "1e-9",
                "--generations",
                "1",
                "--batch",
                "1",
                "--select",
                "2",
                "--holdout-seeds",
                "0",
                "--json",
                *TINY,
            ]
        )
        == 0
    )
    rep = json.loads(capsys.readouterr().out)
    assert rep["best_fitness"] == rep["start_fitness"]
    np.testing.assert_array_equal(Mapping.load(out).paratope, idiotypic.default_mapping().paratope)
    assert [len(h["seeds"]) for h in rep["history"]] == [1]  # --batch: one seed drawn for the generation


def _generations(state: Path) -> int:
    try:
        return len(json.loads(state.read_text())["history"])
    except (FileNotFoundError, ValueError, KeyError):
        return 0


@pytest.mark.slow
def test_a_killed_run_resumes_to_the_same_end(tmp_path):
    args = ["train", "--init", "naive", "--generations", "4", "--holdout-seeds", "0", "--workers", "1", *TINY]
    ref = tmp_path / "ref.json"
    assert main([*args, "--out", str(ref)]) == 0
    out = tmp_path / "killed.json"
    state = out.with_name(out.name + ".state")
    proc = subprocess.Popen(
        [sys.executable, "-c", CLI, *args, "--out", str(out)],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.time() + 120
        while _generations(state) < 2 and time.time() < deadline and proc.poll() is None:
            time.sleep(0.05)
        assert proc.poll() is None, "the run ended before it could be killed"
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(10)
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    done = _generations(state)
    assert 2 <= done < 4 and not out.exists()
    assert main([*args, "--out", str(out), "--resume"]) == 0
    a, b = Mapping.load(ref), Mapping.load(out)
    np.testing.assert_array_equal(a.paratope, b.paratope)
    assert (
        a.provenance["history"] == b.provenance["history"]
        and a.provenance["best_fitness"] == b.provenance["best_fitness"]
    )


@pytest.mark.xdist_group("ray")  # one Ray at a time: several on 2 cores starve each other
@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="the [ray] extra is not installed")
def test_ray_gives_the_same_history_as_processes(tmp_path):
    s = _settings()
    on_processes = train(s, tmp_path / "p.state", workers=2)
    on_ray = train(s, tmp_path / "r.state", backend="ray", workers=2)
    assert on_processes.history == on_ray.history
    np.testing.assert_array_equal(on_processes.best.paratope, on_ray.best.paratope)


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--budget", "0"], "--budget: must be between 1 and 1000000"),
        (["--popsize", "1"], "--popsize: must be between 2 and 10000"),
        (["--popsize", "1000000"], "--popsize: must be between 2 and 10000"),
        (["--bounds=-1e308,1e308"], "two numbers within +-1e+06"),
        (["--sigma", "1e300"], "--sigma: must be between"),
        (["--optimise", "everything"], "invalid choice: 'everything'"),
        (["--init", "/no/such/mapping.json"], "cannot read mapping file"),
        (["--init", ASSISTED], "is for the assisted behaviour set"),
        (["--budget", "8", "--generations", "2"], "not both"),
        (["--bounds", "5,-5"], "lower < upper"),
        (["--arbiter-opt", "learn=true"], "learning off"),
        (["--scenarios", "moon-v0"], "unknown scenario 'moon-v0'"),
        (["--resume"], "nothing to resume"),
        (["--seed-start", "5"], "overlap the training seeds"),
        (["--optimise", "both", "--arbiter-opt", "idiotope=false"], "optimise the paratope"),
        (["--arbiter-opt", "mapping=x.json"], "give the start with --init"),
        (["--select", "3"], "select must be between 1 and the 2 training seeds"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_nothing_written(tmp_path, args, needle):
    """(Each case fails before any run, so the whole table takes seconds.)"""
    out = tmp_path / "m.json"
    r = subprocess.run(
        [sys.executable, "-c", CLI, "train", "--out", str(out), *TINY, *args], capture_output=True, text=True
    )
    lines = [ln for ln in r.stderr.splitlines() if not ln.startswith("pybullet build time")]
    assert r.returncode == 2 and len(lines) == 1 and needle in lines[0], r.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("where,needle", [("folder", "is a folder"), ("missing/m.json", "does not exist")])
def test_an_out_that_cannot_be_written_is_refused_before_training(tmp_path, where, needle):
    (tmp_path / "folder").mkdir()
    r = subprocess.run(
        [sys.executable, "-c", CLI, "train", "--out", str(tmp_path / where), *TINY], capture_output=True, text=True
    )
    assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder"] and not any((tmp_path / "folder").iterdir())
