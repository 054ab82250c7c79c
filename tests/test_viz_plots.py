"""Figures of a real trace: written, non-empty, and drawing what the trace says (collisions, winners, cycles)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from immunav.framework import SimConfig, Simulation, WorldConfig, scenarios
from immunav.framework.cli import main
from immunav.framework.viz.plots import arena_for, read_trace, timeline_figure, trajectory_figure, write_trace_plots

FAST = ["--motion", "kinematic"]


@pytest.fixture(scope="module")
def idiotypic_trace(tmp_path_factory):
    path = tmp_path_factory.mktemp("trace") / "t.jsonl"
    assert main(["run", "--arbiter", "idiotypic", "--cycles", "2", "--seed", "1", "--trace", str(path), *FAST]) == 0
    return path


def _image_ok(path) -> None:
    assert path.stat().st_size > 10_000
    with Image.open(path) as im:
        assert im.width > 400 and im.height > 300
        colours = im.convert("RGB").getcolors(maxcolors=1 << 20)
        assert colours is not None and len(colours) > 50  # a drawing, not a blank page


def test_immunav_plot_draws_trajectory_timeline_and_network_of_a_trace(idiotypic_trace, tmp_path, capsys) -> None:
    out = tmp_path / "figs"
    assert main(["plot", str(idiotypic_trace), "-o", str(out), "--json"]) == 0
    files = json.loads(capsys.readouterr().out)["files"]
    assert [p.rsplit("/", 1)[1] for p in files] == ["trajectory.png", "timeline.png", "network.png"]
    for f in files:
        _image_ok(out / f.rsplit("/", 1)[1])
    # the command drew that trace, all of it, in its own room: the same pixels as its records drawn directly
    tr = read_trace(idiotypic_trace)
    scen = scenarios().create(tr.header["scenario"])
    ref = write_trace_plots(
        tr.records, tmp_path / "ref", lambda seed: arena_for(scen, seed), label="idiotypic-v1 in one-door-v0"
    )
    for path in ref:
        with Image.open(path) as want, Image.open(out / path.name) as got:
            assert np.array_equal(np.asarray(want.convert("RGB")), np.asarray(got.convert("RGB"))), path.name


def test_the_figures_hold_what_the_trace_holds(idiotypic_trace) -> None:
    tr = read_trace(idiotypic_trace)
    assert tr.header is not None and tr.header["arbiter"] == "idiotypic-v1" and tr.seeds() == [1]
    arena = arena_for(scenarios().create(tr.header["scenario"]), 1)
    fig = trajectory_figure(tr.records, arena)
    assert [ax.get_title().split(":")[0] for ax in fig.axes if ax.get_title()] == ["cycle 1", "cycle 2"]
    tl = timeline_figure(tr.records)
    dots = [c for ax in tl.axes for c in ax.collections if c.get_label() == "winner"]
    assert len(dots) == 1 and len(dots[0].get_offsets()) == len(tr.records)  # a winner at every decision
    names = {k[2:] for k in tr.records[0] if k.startswith("c_")}
    assert len(names) == 12 and {ln.get_label() for ln in tl.axes[1].get_lines()} >= names  # a line per antibody


def test_collisions_are_marked_where_the_count_went_up(tmp_path) -> None:
    path = tmp_path / "r.jsonl"
    assert main(["run", "--arbiter", "random", "--time-limit", "40", "--trace", str(path), *FAST]) == 0
    tr = read_trace(path)
    ups = sum(b["collisions"] > a["collisions"] for a, b in zip(tr.records, tr.records[1:]))
    assert ups > 0  # the random arbiter hits the walls in 40 s (seed 0)
    fig = trajectory_figure(tr.records, arena_for(scenarios().create("one-door-v0"), 0))
    crosses = [ln for ln in fig.axes[0].get_lines() if ln.get_marker() == "x"]
    assert len(crosses) == ups


def test_run_plots_writes_figures_per_seed_and_csv_traces_need_a_scenario(tmp_path, capsys) -> None:
    out = tmp_path / "p"
    csv = tmp_path / "t.csv"
    argv = ["run", "--arbiter", "random", "--episodes", "2", "--time-limit", "3", *FAST]
    assert main([*argv, "--plots", str(out), "--trace", str(csv)]) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "seed0_timeline.png",
        "seed0_trajectory.png",
        "seed1_timeline.png",
        "seed1_trajectory.png",
    ]  # the random arbiter has no network
    capsys.readouterr()
    assert main(["plot", str(csv), "-o", str(tmp_path / "q")]) == 2
    err = capsys.readouterr().err.strip()
    assert "give --scenario" in err and len(err.splitlines()) == 1
    assert main(["plot", str(csv), "-o", str(tmp_path / "q"), "--scenario", "one-door-v0", "--seed", "1"]) == 0
    assert sorted(p.name for p in (tmp_path / "q").iterdir()) == ["timeline.png", "trajectory.png"]


def test_bad_trace_files_are_one_line_errors(tmp_path, capsys) -> None:
    bad = tmp_path / "b.jsonl"
    bad.write_text('{"immunav_trace": 1}\n{not json\n')
    for path, message in (
        (bad, "line 2 is not JSON"),
        (tmp_path / "none.jsonl", "cannot read"),
        (tmp_path / "t.txt", ".jsonl or .csv"),
    ):
        assert main(["plot", str(path)]) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("scenario", ["one-door-v0", "cluttered-v0"])
def test_the_room_of_a_plot_is_the_room_the_simulation_built(scenario) -> None:
    scen = scenarios().create(scenario)
    with Simulation(scen, 1, SimConfig(world=WorldConfig(motion="kinematic"))) as sim:
        for seed in (0, 7):
            sim.reset(seed)
            assert arena_for(scen, seed) == sim.arena
    if scenario == "cluttered-v0":  # its obstacles are drawn from the seed
        assert arena_for(scen, 0) != arena_for(scen, 7)
