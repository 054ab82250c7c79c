"""SimConfig in groups (protocol, door beside world, behaviours, antigens), the flat names of before kept as
deprecated aliases, flags and flat keywords generated from the fields' metadata, ``world.gui`` in no batch key,
and a results file written before the groups resuming as it was."""

from __future__ import annotations

import dataclasses
import shutil
import sqlite3
import warnings
from pathlib import Path

import pytest

from immunav.framework import SimConfig, WorldConfig
from immunav.framework.batch import Job, ResultStore, plan_jobs
from immunav.framework.cli import build_parser, commands, main
from immunav.framework.errors import InputError
from immunav.framework.runner import config
from immunav.framework.runner.sim_options import sim_config, sim_options
from immunav.framework.runner.simulation import DoorParams, Protocol

OLD_STORE = Path(__file__).parent / "data" / "store-before-config-groups.sqlite"
# the batch that wrote it, with the immunav of before SimConfig's groups
OLD_ARGS = ["--arbiters", "random", "--scenarios", "one-door-v0", "--motion", "kinematic", "--time-limit", "20"]
OLD_ARGS += ["--cycles", "2", "--workers", "1", "--no-progress"]


def test_the_flat_names_of_before_still_build_and_read_with_one_warning_each(monkeypatch):
    monkeypatch.setattr(config, "_WARNED", set())
    with pytest.warns(DeprecationWarning, match="protocol.time_limit"):
        cfg = SimConfig(time_limit=40.0, cycles=3, door_confirm=5)
    assert cfg.protocol == Protocol(time_limit=40.0, cycles=3) and cfg.door == DoorParams(confirm=5)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        assert (cfg.time_limit, cfg.cycles, cfg.door_confirm) == (40.0, 3, 5)  # warned already: once per name
        assert dataclasses.replace(cfg, budget_s=10.0).protocol.budget_s == 10.0
    assert [str(w.message) for w in seen] == [str(seen[0].message)] and "budget_s" in str(seen[0].message)
    assert cfg == SimConfig(protocol=Protocol(time_limit=40.0, cycles=3), door=DoorParams(confirm=5))
    with pytest.raises(TypeError, match="door_width"):
        SimConfig(door_width=1.0)


def test_flat_keywords_build_a_sim_config_from_the_same_list_as_the_flags():
    cfg = sim_config(laser_noise=0.02, time_limit=40, motion="kinematic", behaviours="assisted", cycles=None)
    assert cfg.world.laser.noise_std == 0.02 and cfg.protocol.time_limit == 40.0 and cfg.protocol.cycles is None
    assert cfg.world.motion == "kinematic" and cfg.behaviour_set == "assisted"
    with pytest.raises(InputError, match=r"valid: .*laser_noise"):
        sim_config(laser_nosie=0.02)
    with pytest.raises(InputError, match=r"laser_noise must be .*10"):
        sim_config(laser_noise=11)
    with pytest.raises(InputError, match="unknown behaviour set 'planners'"):
        sim_config(behaviours="planners")
    run = next(c for c in build_parser(commands())._actions if isinstance(c.choices, dict)).choices["run"]
    flags = {a.option_strings[0]: a for a in run._actions if a.option_strings}
    for o in sim_options():  # one flag per named setting, with the field's bounds
        action = flags[f"--{o.spec.name}"]
        if o.spec.kind != "choice":
            assert action.type.bounds == (o.spec.kind, o.spec.minimum, o.spec.maximum)
        else:
            assert tuple(action.type.values) == o.spec.choices


def test_gui_is_in_no_batch_key():
    shown = SimConfig(world=WorldConfig(gui=True, motion="kinematic"))
    hidden = SimConfig(world=WorldConfig(motion="kinematic"))
    a, b = (plan_jobs(["random"], ["one-door-v0"], [0], c)[0] for c in (shown, hidden))
    assert a.config_key == b.config_key and "gui" not in a.config["sim"]["world"]


def test_a_results_file_written_before_the_groups_resumes(tmp_path, capsys):
    db = tmp_path / "old.sqlite"
    shutil.copy(OLD_STORE, db)
    with sqlite3.connect(db) as con:
        (old_key,) = {k for (k,) in con.execute("SELECT config_key FROM episodes")}
        assert '"time_limit":20.0' in con.execute("SELECT config_json FROM episodes").fetchone()[0]
    jobs = plan_jobs(["random"], ["one-door-v0"], [0, 1, 2], sim_config(motion="kinematic", time_limit=20, cycles=2))
    assert jobs[0].config_key != old_key and jobs[0].legacy_key == old_key
    with ResultStore(db) as store:
        assert [j.seed for j in store.missing(jobs)] == [2]
        assert len(store.rows({jobs[0].config_key})) == 2  # the old rows are this configuration's
        assert {r.job.config_key for r in store.rows()} == {jobs[0].config_key}
    assert main(["bench", *OLD_ARGS, "--seeds", "2", "--db", str(db)]) == 0
    assert "2 runs planned, 2 already in" in capsys.readouterr().err
    assert main(["bench", *OLD_ARGS, "--seeds", "3", "--db", str(db), "--json"]) == 0
    cap = capsys.readouterr()
    assert "3 runs planned, 2 already in" in cap.err and '"runs": 3' in cap.out  # one group, old and new rows
    with ResultStore(db) as store:
        assert store.count() == 3 and len({r.settings for r in store.rows()}) == 1
        assert Job(store.rows()[0].config, 0).config_key == jobs[0].config_key
