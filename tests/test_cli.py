"""The command line: metrics out, one clear line and exit code 2 for every user error."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from immunav.agents import idiotypic
from immunav.framework.cli import main

PRIMITIVE = str(Path(idiotypic.__file__).parent / "primitive_mapping.json")


def _immunav(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "immunav.framework.cli", *args], capture_output=True, text=True)


def test_run_json_has_the_metrics(capsys) -> None:
    assert (
        main(
            [
                "run",
                "--scenario",
                "one-door-v0",
                "--arbiter",
                "random",
                "--seed",
                "0",
                "--json",
                "--motion",
                "kinematic",
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["seed"] == 0 and out["arbiter"] == "random" and out["scenario"] == "one-door-v0"
    # the figures are those of that run: the same seed, arbiter and motion run through the library
    from immunav.framework import SimConfig, WorldConfig, arbiters, run_cycles, scenarios

    ref = run_cycles(
        scenarios().create("one-door-v0"),
        arbiters().create("random"),
        0,
        SimConfig(world=WorldConfig(motion="kinematic")),
    ).metrics
    assert out["cycles"] == ref.cycles == 1 and out["passed"] == (ref.passes == 1)
    assert (out["time_s"], out["collisions"]) == (ref.time_s, ref.collisions)
    assert (out["path_m"], out["stuck_s"]) == pytest.approx((ref.path_m, ref.stuck_s), abs=1e-4)
    assert out["fitness"] == pytest.approx(ref.fitness)


def test_run_episodes_prints_each_and_a_summary(capsys) -> None:
    assert main(["run", "--episodes", "3", "--seed", "4", "--motion", "kinematic", "--time-limit", "20"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [ln.split()[1] for ln in lines[:3]] == ["4", "5", "6"]
    assert lines[3].startswith("summary: 3 episodes")


@pytest.mark.parametrize(
    "args,needle",
    [
        (["run", "--arbiter", "nope"], "unknown arbiter 'nope'; known: "),
        (["run", "--scenario", "moon-v0"], "unknown scenario 'moon-v0'"),
        (["run", "--seed", "-1"], "seeds are whole numbers 0 .. 9223372036854775807"),
        (["run", "--episodes", "0"], "--episodes: must be between 1 and 1000000, got '0'"),
        (["run", "--arbiter-opt", "hold_s=abc"], "hold_s='abc'"),
        (["run", "--arbiter-opt", "colour=red"], "valid options: hold_s"),
        (["run", "--laser-noise", "x"], "--laser-noise: must be a number, got 'x'"),
        (["run", "--trace", "t.txt"], "must end in .csv or .jsonl"),
        (["run", "--cycles", "0"], "--cycles: must be between 1 and 10000, got '0'"),
        (["run", "--budget-s", "0"], "--budget-s: must be > 0 and <= 1000000, got '0'"),
        (["run", "--budget-s", "-5"], "--budget-s: must be > 0 and <= 1000000"),
        (["run", "--budget-s", "inf"], "--budget-s: must be a finite number, got 'inf'"),
        (["run", "--laser-beams", "2"], "--laser-beams: must be between 3 and 3601"),
        (["run", "--behaviours", "planners"], "unknown behaviour set 'planners'; valid: primitive, assisted"),
        (
            ["run", "--arbiter", "idiotypic", "--behaviours", "assisted", "--arbiter-opt", f"mapping={PRIMITIVE}"],
            "is for the primitive behaviour set, but the simulation runs the assisted set",
        ),
        (
            ["bench", "--arbiters", "idiotypic:mapping=" + PRIMITIVE, "--behaviours", "assisted", "--db", "x.sqlite"],
            "is for the primitive behaviour set",
        ),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(args, needle) -> None:
    r = _immunav(*args)
    assert r.returncode == 2
    assert needle in r.stderr
    assert "Traceback" not in r.stderr
    assert [ln for ln in r.stderr.splitlines() if not ln.startswith("pybullet build time")] == [
        next(ln for ln in r.stderr.splitlines() if "error:" in ln)
    ]  # one line, no usage dump


def test_run_of_cycles_prints_passes_and_the_run_time(capsys) -> None:
    assert main(["run", "--arbiter", "idiotypic", "--cycles", "3", "--motion", "kinematic", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["cycles"] == 3 and out["passes"] == 3 and len(out["per_cycle"]) == 3
    assert out["fitness"] == pytest.approx(1 / sum(c["time_s"] for c in out["per_cycle"]))
    assert main(["run", "--arbiter", "idiotypic", "--budget-s", "20", "--motion", "kinematic"]) == 0
    line = capsys.readouterr().out
    assert "passes" in line and "time per pass" in line and "(0.3 min)" in line


def test_trace_writes_every_decision(tmp_path) -> None:
    path = tmp_path / "t.jsonl"
    assert main(["run", "--time-limit", "3", "--trace", str(path), "--motion", "kinematic"]) == 0
    header, *rows = [json.loads(ln) for ln in path.read_text().splitlines()]
    assert header["immunav_trace"] == 1 and header["scenario"] == "one-door-v0" and header["arbiter"] == "random-v0"
    assert len(rows) == 30 and {"t", "x", "y", "yaw", "collisions", "antigens", "chosen", "seed"} <= set(rows[0])
    assert [r["t"] for r in rows] == pytest.approx([k / 10 for k in range(30)])


def test_gui_without_a_display_is_a_clear_error(monkeypatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    r = subprocess.run(
        [sys.executable, "-m", "immunav.framework.cli", "run", "--gui", "--time-limit", "1"],
        capture_output=True,
        text=True,
        env={k: v for k, v in __import__("os").environ.items() if k != "DISPLAY"},
    )
    assert r.returncode == 2 and "needs a display" in r.stderr and "Traceback" not in r.stderr
