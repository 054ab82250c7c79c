"""``immunav bench``: a batch, its resumption after ``kill -9``, replay, summaries, and every kind of bad input."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from immunav.framework.batch import ResultStore
from immunav.framework.cli import main

FAST = ["--motion", "kinematic", "--time-limit", "40", "--no-progress"]


def _bench(*args: str) -> int:
    return main(["bench", *args])


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def db(tmp_path_factory) -> Path:
    """A small finished batch: 2 arbiters × 3 seeds."""
    path = tmp_path_factory.mktemp("bench") / "r.sqlite"
    assert _bench("--arbiters", "idiotypic,random", "--seeds", "3", "--workers", "1", "--db", str(path), *FAST) == 0
    return path


def test_batch_stores_every_episode_with_its_provenance(db, capsys):
    with ResultStore(db, readonly=True) as st:
        rows = st.rows()
    assert sorted((r.arbiter, r.seed) for r in rows) == [
        (a, s) for a in ("idiotypic-v1", "random-v0") for s in range(3)
    ]
    r = rows[0]
    assert r.config["sim"]["world"]["motion"] == "kinematic" and r.config["sim"]["protocol"]["time_limit"] == 40.0
    assert {"python", "immunav", "pybullet", "numpy"} <= set(r.versions) and r.backend == "process"
    assert r.git_commit is None or len(r.git_commit) >= 40


def test_same_command_again_runs_nothing(db, capsys):
    before = _digest(db)
    assert _bench("--arbiters", "idiotypic,random", "--seeds", "3", "--db", str(db), *FAST) == 0
    assert "6 already in" in capsys.readouterr().err
    with ResultStore(db, readonly=True) as st:
        assert st.count() == 6
    assert _digest(db) == before  # not a byte of the file changed


def test_summary_only_json_csv_and_plots(db, tmp_path, capsys):
    capsys.readouterr()
    assert (
        _bench(
            "--summary-only",
            "--db",
            str(db),
            "--json",
            "--csv",
            str(tmp_path / "s.csv"),
            "--plots",
            str(tmp_path / "figs"),
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    by_arb = {g["arbiter"]: g for g in out["summary"]}
    assert by_arb["idiotypic-v1"]["runs"] == 3 and by_arb["idiotypic-v1"]["passes"] == 3
    assert [t["measure"] for t in out["pairwise"]] == ["time", "fitness"]
    assert (tmp_path / "s.csv").read_text().startswith("arbiter,scenario,settings,runs,cycles,passes")
    assert (tmp_path / "s_pairwise.csv").exists()
    for stem in ("times", "success", "collisions"):
        for ext in ("png", "svg"):
            assert (tmp_path / "figs" / f"{stem}.{ext}").stat().st_size > 1000
    assert _bench("--summary-only", "--db", str(db)) == 0
    text = capsys.readouterr().out
    assert "| one-door-v0 " in text and "95 % CI" in text and "Mann–Whitney" in text


def test_immunav_run_summarises_as_bench_does(db, capsys):
    """One summary function: the same seeds give the same figures, mean_time_s counting failures at the limit."""
    capsys.readouterr()
    assert _bench("--summary-only", "--db", str(db), "--json") == 0
    bench = next(g for g in json.loads(capsys.readouterr().out)["summary"] if g["arbiter"] == "random-v0")
    fast = [a for a in FAST if a != "--no-progress"]
    assert main(["run", "--arbiter", "random", "--episodes", "3", "--json", *fast]) == 0
    run = json.loads(capsys.readouterr().out.strip().splitlines()[-1])["summary"]
    assert bench["passes"] < bench["cycles"]  # some failed at the 40 s limit: the two means differ
    assert bench["mean_time_s"] > (bench["mean_pass_time_s"] or 0)
    same = ["runs", "cycles", "passes", "success_rate", "mean_time_s", "median_time_s", "mean_pass_time_s"]
    same.append("mean_fitness")
    assert {k: run[k] for k in same} == pytest.approx({k: bench[k] for k in same})


def test_replay_gives_the_stored_metrics(db, capsys):
    capsys.readouterr()
    for row in (1, 6):
        assert _bench("--replay", str(row), "--db", str(db), "--json") == 0
        out = json.loads(capsys.readouterr().out)
        assert out["identical"] and out["replayed"] == out["stored"]


def test_summary_only_reads_a_read_only_file(db, tmp_path, capsys):
    ro = tmp_path / "ro.sqlite"
    ro.write_bytes(db.read_bytes())
    ro.chmod(0o444)
    assert _bench("--summary-only", "--db", str(ro)) == 0
    assert _bench("--arbiters", "random", "--seeds", "4", "--db", str(ro), *FAST) == 2
    assert "is read-only" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------------- bad input
def _one_error_line(capsys, match: str) -> None:
    err = [
        line for line in capsys.readouterr().err.splitlines() if not line.startswith(("pybullet build", "bench: "))
    ]  # progress notes
    assert len(err) == 1 and err[0].startswith("immunav bench: error: ") and match in err[0], err


@pytest.mark.parametrize(
    "args, match",
    [
        (["--arbiters", "nope"], "unknown arbiter 'nope'"),
        (["--scenarios", "nowhere-v0"], "unknown scenario 'nowhere-v0'"),
        (["--arbiters", "random:warp=9"], "unknown option(s) warp"),
        (["--seeds", "0"], "--seeds: must be between 1 and 100000, got '0'"),
        (["--workers", "0"], "--workers: must be between 1 and 256"),
    ],
    ids=["arbiter", "scenario", "option", "zero-seeds", "zero-workers"],
)
def test_bad_request_is_one_line_exit_2_and_touches_nothing(tmp_path, capsys, db, args, match):
    fresh = tmp_path / "new.sqlite"
    assert _bench(*args, "--db", str(fresh), *FAST) == 2
    _one_error_line(capsys, match)
    assert not fresh.exists()
    before = _digest(db)  # an existing database is left as it was
    assert _bench(*args, "--db", str(db), *FAST) == 2
    capsys.readouterr()
    assert _digest(db) == before


def _corrupt(p: Path) -> None:
    p.write_bytes(b"not a database at all " * 200)


def _foreign(p: Path) -> None:
    con = sqlite3.connect(p)
    con.execute("CREATE TABLE runs (x)")
    con.commit()
    con.close()


def _other_schema(p: Path) -> None:
    with ResultStore(p):
        pass
    con = sqlite3.connect(p)
    con.execute("PRAGMA user_version = 7")
    con.close()


@pytest.mark.parametrize(
    "make, match",
    [
        (_corrupt, "is not a usable SQLite database"),
        (_foreign, "is not an immunav results database"),
        (_other_schema, "has schema version 7"),
    ],
    ids=["corrupt", "foreign", "schema"],
)
def test_unusable_database_is_one_line_exit_2_and_left_untouched(tmp_path, capsys, make, match):
    path = tmp_path / "x.sqlite"
    make(path)
    before = _digest(path)
    for args in (["--arbiters", "random", "--seeds", "1", *FAST], ["--summary-only"], ["--replay", "1"]):
        assert _bench(*args, "--db", str(path)) == 2
        _one_error_line(capsys, match)
        assert _digest(path) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.sqlite"]  # no journal left behind either


def test_replay_of_a_missing_row(db, capsys):
    assert _bench("--replay", "99", "--db", str(db)) == 2
    _one_error_line(capsys, "has no row 99 (6 rows; ids from 1)")


def test_full_disk_stops_with_one_line_and_keeps_what_was_stored(db, tmp_path, capsys, monkeypatch):
    """The disk fills up mid-batch (simulated with SQLite's max_page_count): exit 2, earlier rows intact."""
    path = tmp_path / "full.sqlite"
    path.write_bytes(db.read_bytes())
    with ResultStore(path, readonly=True) as st:
        kept = [(r.id, r.metrics, r.config) for r in st.rows()]
    real_init = ResultStore.__init__

    def tiny_disk(self, *a, **kw):
        real_init(self, *a, **kw)
        if not self.readonly:
            pages = self._con.execute("PRAGMA page_count").fetchone()[0]
            self._con.execute(f"PRAGMA max_page_count = {pages}")

    monkeypatch.setattr(ResultStore, "__init__", tiny_disk)
    rc = _bench("--arbiters", "idiotypic,random", "--seeds", "8", "--workers", "1", "--db", str(path), *FAST)
    assert rc == 2
    _one_error_line(capsys, "database or disk is full")
    monkeypatch.undo()
    with ResultStore(path, readonly=True) as st:
        rows = st.rows()
    assert [(r.id, r.metrics, r.config) for r in rows][: len(kept)] == kept


# ---------------------------------------------------------------------------------------------- kill -9
@pytest.mark.slow
def test_kill_9_mid_batch_then_the_same_command_runs_only_what_is_missing(tmp_path):
    path = tmp_path / "k.sqlite"
    cli = "import sys; from immunav.framework.cli import main; sys.exit(main())"  # the `immunav` script
    cmd = [
        sys.executable,
        "-c",
        cli,
        "bench",
        "--arbiters",
        "random",
        "--seeds",
        "12",
        "--workers",
        "1",
        "--db",
        str(path),
        "--motion",
        "kinematic",
        "--time-limit",
        "60",
        "--no-progress",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        n = 0
        while time.monotonic() < deadline and proc.poll() is None:
            if path.exists():
                try:
                    with ResultStore(path, readonly=True) as st:
                        n = st.count()
                except Exception:  # the file is being created
                    n = 0
                if n >= 3:
                    break
            time.sleep(0.05)
        assert proc.poll() is None, "the batch finished before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)  # the batch's own process, as `kill -9 PID` would
        proc.wait(10)
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # its orphaned worker, if any (it stores nothing)
        except ProcessLookupError:
            pass
    with ResultStore(path, readonly=True) as st:
        killed_at = st.count()
    assert 3 <= killed_at < 12
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert f"{killed_at} already in" in done.stderr and f"{12 - killed_at} to run" in done.stderr
    with ResultStore(path, readonly=True) as st:
        rows = st.rows()
    assert sorted(r.seed for r in rows) == list(range(12))  # none lost, none twice


def test_a_row_is_a_run_of_cycles_and_the_protocol_is_in_its_key(tmp_path, capsys):
    path = tmp_path / "runs.sqlite"
    common = ["--arbiters", "idiotypic:learn=true", "--seeds", "2", "--workers", "1", "--db", str(path), *FAST]
    assert _bench(*common, "--cycles", "3") == 0
    assert _bench(*common) == 0  # one cycle: another configuration, run anew
    capsys.readouterr()
    with ResultStore(path, readonly=True) as st:
        rows = st.rows()
    runs = [r for r in rows if r.config["sim"]["protocol"]["cycles"] == 3]
    single = [r for r in rows if r.config["sim"]["protocol"]["cycles"] is None]  # the default: one cycle
    assert len(runs) == len(single) == 2 and {r.job.config_key for r in runs}.isdisjoint(
        r.job.config_key for r in single
    )
    assert all(len(r.metrics["per_cycle"]) == 3 and r.metrics["passes"] == 3 for r in runs)
    assert all(r.metrics["arbiter_stats"]["door_rewards"] >= 3 for r in runs)  # learning went on across cycles
    assert "cycles=3" in runs[0].settings and "behaviour_set" not in runs[0].settings  # primitive: the default
    assert _bench("--summary-only", "--db", str(path), "--json") == 0
    groups = {g["settings"]: g for g in json.loads(capsys.readouterr().out)["summary"]}
    assert sorted((g["runs"], g["cycles"], g["passes"]) for g in groups.values()) == [(2, 2, 2), (2, 6, 6)]
    assert _bench("--replay", str(runs[0].id), "--db", str(path)) == 0  # a run replays identically
